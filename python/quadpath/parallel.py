"""Running many independent tasks: serially, on any ``concurrent.futures.Executor``, on Dask, or in forked worker
processes that may die (``run_isolated``).

One place for what ``quadpath.sweep``, ``quadpath.analysis.analyze_logs`` and ``quadpath-analyze --jobs`` share:
results come back in input order whatever the order they finish in, a progress callback counts finished tasks
across every worker (``ProgressBar`` draws one on a terminal), and Dask is imported only when asked for
(``pip install "quadpath[dask]"``). Tasks must be picklable top-level functions taking plain arguments: nothing
unpicklable crosses a process.

A Dask cluster runs code as the cluster decides: use only your own cluster (``dask_client`` says what each kind
of address trusts; a local cluster is closed to other processes by TLS credentials made for the run).
"""
from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import time
from typing import Any, Callable, Iterable, Optional, Sequence

__all__ = ["DASK_EXTRA_HINT", "DASK_TRUST", "require_dask", "dask_client", "load_security", "map_ordered",
           "is_dask_client", "add_dask_arguments", "dask_argument_error", "ProgressBar", "run_isolated"]

#: How to get Dask, named in every error about its absence.
DASK_EXTRA_HINT = 'pip install "quadpath[dask]"  (dask + distributed)'

Progress = Optional[Callable[[int, int], None]]  # (done, total)


def require_dask():
    """The ``distributed`` module, or ImportError naming the extra that provides it."""
    try:
        import dask  # noqa: F401
        import distributed
    except ImportError as e:
        raise ImportError(f"Dask needs the {e.name or 'dask'} package: pip install 'quadpath[dask]'",
                          name=e.name) from None
    return distributed


def is_dask_client(executor: Any) -> bool:
    """True for a ``distributed.Client`` (checked without importing Dask)."""
    return type(executor).__module__.split(".")[0] == "distributed" and hasattr(executor, "gather")


#: What a Dask address trusts, said in every --dask help text and docstring: Dask pickles both ways.
DASK_TRUST = ("a Dask cluster runs code as the cluster decides: use only your own cluster (Dask pickles both ways: "
              "whoever runs or can reach its scheduler can run code in this process and on its workers)")

def add_dask_arguments(parser, dask_help: str) -> None:
    """A CLI's ``--dask ADDRESS`` (its ``dask_help``, then what a cluster trusts and how to install Dask) and
    ``--dask-security FILE`` (the same for every CLI) on an ``argparse`` parser; ``dask_argument_error`` checks
    them."""
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help=f"{dask_help}. A Dask cluster runs code as the cluster decides: use only your own "
                             'cluster (Dask pickles both ways). Needs pip install "quadpath[dask]"')
    parser.add_argument("--dask-security", default=None, metavar="FILE",
                        help="with --dask tls://HOST:PORT: a file of NAME = PATH lines naming the CA (ca), this "
                             "client's certificate (cert) and its key (key), paths relative to the file")


def dask_argument_error(args) -> Optional[str]:
    """What is wrong with the parsed ``add_dask_arguments`` (None: nothing)."""
    if args.dask_security and not args.dask:
        return "--dask-security goes with --dask tls://HOST:PORT"
    return None


#: The longest --dask-security file read [bytes].
SECURITY_FILE_BYTES = 64 * 1024

_SECURITY_KEYS = {"ca": "tls_ca_file", "cert": "tls_client_cert", "key": "tls_client_key"}


def load_security(filename: str | os.PathLike):
    """A ``distributed.Security`` (mutual TLS required) from a ``--dask-security`` file: one ``NAME = PATH`` per
    line, ``#`` comments, blank lines ignored, paths relative to the file's folder::

        ca = ca.pem          # the CA that signed the scheduler's and the workers' certificates
        cert = client.pem    # this client's certificate (may hold its private key too)
        key = client.key     # the private key (optional when cert holds it)

    ``ca`` and ``cert`` are required. ValueError naming the line or the file on anything else: an unknown name, a
    repeated one, a path that is not a regular file."""
    from .errors import QuadpathError
    from .io.files import open_regular, read_limited

    distributed = require_dask()
    name = os.fspath(filename)
    try:
        text = read_limited(name, SECURITY_FILE_BYTES, "--dask-security file").decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"--dask-security {name}: not UTF-8 text") from None
    except QuadpathError as e:
        raise ValueError(f"--dask-security {e}") from None
    base = os.path.dirname(os.path.abspath(name))
    found: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, eq, value = (part.strip() for part in line.partition("="))
        where = f"--dask-security {name}:{number}"
        if not eq or not value:
            raise ValueError(f"{where}: expected NAME = PATH (NAME one of {', '.join(_SECURITY_KEYS)})")
        if key not in _SECURITY_KEYS:
            raise ValueError(f"{where}: unknown name {key[:40]!r} (expected one of {', '.join(_SECURITY_KEYS)})")
        if key in found:
            raise ValueError(f"{where}: {key} given twice")
        path = os.path.join(base, os.path.expanduser(value))
        try:
            open_regular(path, f"--dask-security {key}").close()
        except QuadpathError as e:
            raise ValueError(f"{where}: {key}: {e}") from None
        found[key] = path
    missing = [k for k in ("ca", "cert") if k not in found]
    if missing:
        raise ValueError(f"--dask-security {name}: {' and '.join(missing)} missing (NAME = PATH lines: ca, cert, "
                         "key)")
    return distributed.Security(require_encryption=True, **{_SECURITY_KEYS[k]: v for k, v in found.items()})


def dask_client(address: str, *, n_workers: Optional[int] = None, security: Any = None):
    """A ``distributed.Client`` for ``address``. Close it with ``client.close()`` (a local cluster is closed with
    it). ImportError names the extra when Dask is missing; ValueError on a malformed address or security file.

    Trust: a Dask cluster runs code as the cluster decides: use only your own cluster. Dask pickles both ways:
    the scheduler and the workers run the functions a client sends, and the client unpickles what comes back, so
    whoever runs the scheduler, or can connect to it, can run code in this process and on every worker.

    - ``"local"`` / ``"local:N"``: a ``LocalCluster`` of N worker processes (one thread each; default 2, or
      ``n_workers``) on this machine. Its scheduler, nannies and workers listen on 127.0.0.1 only, over mutual
      TLS with credentials made for this run (``Security.temporary()``, in memory only): a process without them,
      another user's or this user's, cannot connect. The dashboards are off.
    - ``"tcp://HOST:PORT"``: a running scheduler (your own cluster), unauthenticated and unencrypted: anyone
      who can reach that address can run code there, and through it here.
    - ``"tls://HOST:PORT"``: a running scheduler over mutual TLS; ``security`` is a ``--dask-security`` file
      (:func:`load_security`: the CA, this client's certificate and key) or a ``distributed.Security``; without
      it, the ``distributed.comm.tls`` settings of Dask's own configuration are used when they name a CA."""
    distributed = require_dask()
    address = address.strip()
    if isinstance(security, (str, os.PathLike)):
        security = load_security(security)
    if address == "local" or address.startswith("local:"):
        if security is not None:
            raise ValueError(f"--dask {address!r}: a local cluster makes its own credentials; --dask-security is "
                             "for a tls:// scheduler")
        n = n_workers if n_workers is not None else 2
        if address.startswith("local:"):
            text = address.split(":", 1)[1]
            try:
                n = int(text)
            except ValueError:
                raise ValueError(f"--dask {address!r}: expected local:N with N a whole number of workers") from None
        if n < 1:
            raise ValueError(f"--dask {address!r}: a local cluster needs >= 1 worker, got {n}")
        return _local_client(distributed, n)
    if "://" not in address:
        raise ValueError(f"--dask {address!r}: expected local, local:N or a scheduler address such as "
                         "tcp://HOST:PORT or tls://HOST:PORT")
    scheme = address.split("://", 1)[0].lower()
    if scheme == "tls":
        if security is None:
            import dask

            if not dask.config.get("distributed.comm.tls.ca-file", None):
                raise ValueError(f"--dask {address!r}: a tls:// scheduler needs --dask-security FILE (the CA, this "
                                 "client's certificate and key)")
        return distributed.Client(address, security=security)
    if security is not None:
        raise ValueError(f"--dask {address!r}: --dask-security goes with a tls:// scheduler address")
    return distributed.Client(address)


def _local_client(distributed, n: int):
    """The Client of a new LocalCluster of ``n`` workers secured as dask_client says; closing it closes them."""
    import dask

    try:
        import cryptography  # noqa: F401 (what Security.temporary() makes the credentials with)
    except ImportError:
        raise ImportError("a local Dask cluster (TLS) needs the cryptography package: pip install 'quadpath[dask]'",
                          name="cryptography") from None
    # Workers not daemonic, so a task may start child processes (quadpath.analysis isolates each file in one).
    # Dask's HTTP servers (the scheduler's and each worker's) cannot be switched off: bound to 127.0.0.1 on a free
    # port, with no dashboard and no routes (no cluster state, no proxy), they serve nothing but "not found".
    config = {"distributed.worker.daemon": False, "distributed.scheduler.http.routes": [],
              "distributed.worker.http.routes": []}
    with dask.config.set(config):
        # A Client given cluster keywords starts its own LocalCluster and closes it with itself; security=True
        # makes credentials for this run only (Security.temporary(): a new key and self-signed certificate, in
        # memory, handed to the workers through their spawn pipe, never written to disk), which the client, the
        # scheduler, the nannies and the workers all require of every connection (mutual TLS).
        return distributed.Client(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  protocol="tls://", security=True, dashboard_address="127.0.0.1:0",
                                  scheduler_kwargs={"dashboard": False}, worker_dashboard_address=None)


def map_ordered(fn: Callable[[Any], Any], items: Sequence[Any] | Iterable[Any], executor: Any = None,
                progress: Progress = None, on_error: Optional[Callable[[Any, BaseException], Any]] = None,
                sizes: Optional[Sequence[int]] = None) -> list:
    """[fn(x) for x in items], serially (``executor=None``), on a ``concurrent.futures.Executor`` or on a
    ``distributed.Client``; results in input order. ``progress(done, total)`` is called as tasks finish,
    counting across every worker (in units of ``sizes[i]`` per task when given, e.g. the runs of a chunk). A
    task that raises (or whose worker died) gives ``on_error(item, exception)`` as its result when given;
    without it the exception propagates."""

    def result_of(item, get):
        try:
            return get()
        except Exception as e:  # noqa: BLE001 (any task failure becomes that task's result when asked)
            if on_error is None:
                raise
            return on_error(item, e)
    items = list(items)
    weights = list(sizes) if sizes is not None else [1] * len(items)
    total = sum(weights)
    done = 0

    def tick(i: int) -> None:
        nonlocal done
        done += weights[i]
        if progress is not None:
            progress(done, total)

    if executor is None:
        out = []
        for i, x in enumerate(items):
            out.append(result_of(x, lambda: fn(x)))
            tick(i)
        return out
    if is_dask_client(executor):
        distributed = require_dask()
        futures = executor.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for f in distributed.as_completed(futures):
            tick(index[f.key])
        return [result_of(x, f.result) for x, f in zip(items, futures)]
    if not isinstance(executor, cf.Executor):
        raise TypeError(f"executor: expected None, a concurrent.futures.Executor or a distributed.Client, "
                        f"got {type(executor).__name__}")
    futures = [executor.submit(fn, x) for x in items]
    index = {id(f): i for i, f in enumerate(futures)}
    for f in cf.as_completed(futures):
        tick(index[id(f)])
    return [result_of(x, f.result) for x, f in zip(items, futures)]


class ProgressBar:
    """A progress callback ``(done, size)`` that draws ``name [#####   ]  42.0%`` on ``stream`` (a terminal), at
    most every 0.2 s, and a newline when done."""

    def __init__(self, name: str, stream):
        self.name, self.stream, self.last = name, stream, 0.0

    def __call__(self, done: int, size: int) -> None:
        now = time.monotonic()
        if now - self.last < 0.2 and done < size:
            return
        self.last = now
        frac = min(1.0, done / size) if size else 1.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.name[-30:]:30} [{bar:<30}] {100 * frac:5.1f}%")
        if done >= size:
            self.stream.write("\n")
        self.stream.flush()


def _worker(tasks, results, fn: Callable[[Any], Any], items: list) -> None:
    """A forked worker: runs ``fn`` on the items it is sent (by index), one at a time, until it is sent None."""
    try:
        while True:
            i = tasks.recv()
            if i is None:
                return
            results.send_bytes(json.dumps(fn(items[i]), default=_plain).encode())
    except (EOFError, OSError, KeyboardInterrupt):  # the parent went away or stopped us
        return
    finally:
        results.close()


def _plain(obj):
    return obj.item() if hasattr(obj, "item") else str(obj)


def _how_it_died(code) -> str:
    return f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"


def run_isolated(fn: Callable[[Any], Any], items: Sequence[Any], jobs: int,
                 died: Callable[[Any, str], Any]) -> list:
    """[fn(x) for x in items] in ``jobs`` forked worker processes; results in the order of ``items``.

    A worker runs one item at a time and is sent the next when it has answered, so a worker that dies (a signal,
    an exit without a result) costs only the item it was on: its result is ``died(item, how)`` (``how`` names the
    signal or the exit code), and a new worker takes its place for the rest. The workers are forked once, not
    once per item (a fork and the first touch of the parent's memory cost more than a small task takes), so load
    what every task needs before calling. ``fn`` and ``items`` reach the workers through the fork (they need not
    be serialisable); the workers send back ``fn``'s results as JSON (plain data: nothing is unpickled), numpy
    scalars as numbers."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    items = list(items)
    ctx = mp.get_context("fork")
    results: list = [None] * len(items)
    pending = list(range(len(items)))
    pending.reverse()  # popped from the end: input order
    idle: list = []  # workers waiting for an item: (process, task connection, result connection)
    busy: dict = {}  # result connection -> (index, process, task connection)

    def start():
        task_recv, task_send = ctx.Pipe(duplex=False)
        res_recv, res_send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_worker, args=(task_recv, res_send, fn, items), daemon=True)
        proc.start()
        task_recv.close()
        res_send.close()
        return proc, task_send, res_recv

    def stop(worker) -> None:
        proc, task_send, res_recv = worker
        try:
            task_send.send(None)
        except OSError:
            pass
        proc.join()
        task_send.close()
        res_recv.close()

    try:
        while pending or busy:
            while pending and len(busy) < jobs:
                worker = idle.pop() if idle else start()
                i = pending.pop()
                worker[1].send(i)
                busy[worker[2]] = (i, worker[0], worker[1])
            ready = wait(list(busy) + [b[1].sentinel for b in busy.values()])
            for res_recv in list(busy):
                i, proc, task_send = busy[res_recv]
                if res_recv in ready:
                    try:
                        results[i] = json.loads(res_recv.recv_bytes())
                        del busy[res_recv]
                        idle.append((proc, task_send, res_recv))
                        continue
                    except (EOFError, OSError):  # died while (or before) answering
                        pass
                elif proc.sentinel not in ready:
                    continue
                proc.join()
                results[i] = died(items[i], _how_it_died(proc.exitcode))
                task_send.close()
                res_recv.close()
                del busy[res_recv]
    finally:
        for worker in idle:
            stop(worker)
        for res_recv, (_, proc, task_send) in busy.items():  # interrupted: the running ones are stopped
            proc.terminate()
            proc.join()
            task_send.close()
            res_recv.close()
    return results
