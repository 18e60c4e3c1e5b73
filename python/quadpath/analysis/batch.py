"""Many logs at once: ``analyze_logs(paths, ...)`` -> a pandas DataFrame, serially or in parallel.

Each file is analysed by :func:`quadpath.analysis.analyze.analyze_file` (which never raises for a bad file); the
rows are those of ``quadpath-analyze --format csv`` (:func:`quadpath.analysis.output.rows_for`: ``file``, ``error``
and the metric columns) plus ``exit_code`` (0, or the exit code of the file's error, see
:mod:`quadpath.analysis.cli`), in the order of ``paths``.

Parallel runs: ``executor`` is any ``concurrent.futures.Executor`` or a Dask ``distributed.Client``
(``quadpath.parallel.dask_client("local:2")`` / ``"tcp://HOST:PORT"`` / ``"tls://HOST:PORT"``; ``pip install
"quadpath[dask]"``). A Dask cluster runs code as the cluster decides: use only your own cluster (Dask pickles both
ways; ``dask_client`` says what each address trusts). A
task is a chunk of paths and the plain options (AnalyzeOptions pickles) and returns the plain result dicts; the
files are read by the workers (shared storage is the user's). On a worker the files are analysed in a forked
child process, as ``quadpath-analyze --jobs`` does (``isolate``), so a file that crashes the decoder costs that file
only: it gets an internal-error row, and a new child takes the rest of its chunk. A task that fails anyway (a worker lost, a pool broken) also becomes its file's
error row, never a lost result.
"""
from __future__ import annotations

import copy
import multiprocessing
from typing import Any, Callable, Iterable, Optional

from ..parallel import ProgressBar, map_ordered, run_isolated
from .analyze import EXIT_INTERNAL, EXIT_OK, AnalyzeOptions, analyze_file
from .output import rows_for

__all__ = ["analyze_logs", "analyze_results", "analyze_dask", "analyze_isolated", "died_result"]


def analyze_isolated(files: list[str], options: AnalyzeOptions, jobs: int) -> list[dict]:
    """The result dicts of analyze_file for ``files`` (in their order), analysed in ``jobs`` forked worker
    processes (``quadpath.parallel.run_isolated``; ``quadpath-analyze --jobs``): a file that kills its worker gets
    an internal-error result naming how it died, and costs no other file. The readers' libraries are loaded
    first (``quadpath.io.preload``), so that no worker loads them again."""
    from ..io import preload

    preload()

    def one(path: str) -> dict:  # reaches the workers through the fork: nothing is pickled
        return analyze_file(path, options)

    return run_isolated(one, files, jobs, died=died_result)


def died_result(file: str, how: str) -> dict:
    """The result of a file whose analysis process died (``how``: the signal or the exit code, as
    ``quadpath.parallel.run_isolated`` names it)."""
    return {"file": file, "warnings": [], "notes": [], "exit_code": EXIT_INTERNAL,
            "error": f"internal error: the analysis process died ({how}); the other files are not affected; "
                     "please report it"}


def _can_fork_children() -> bool:
    # multiprocessing refuses children to a daemonic process (a Dask worker unless configured otherwise).
    return not multiprocessing.current_process().daemon


def _analyze_chunk(task: tuple) -> list[dict]:
    """Some files (a picklable top-level function): (paths, options, isolate) -> their plain result dicts. With
    ``isolate`` they are analysed in one forked worker of ``analyze_isolated``, one at a time, so a file that kills it
    costs that file only (a new worker takes the rest) while the fork is paid once per chunk, not per file."""
    paths, opt, isolate = task
    if isolate and _can_fork_children():
        return analyze_isolated(list(paths), opt, 1)
    return [analyze_file(p, opt) for p in paths]


def _chunk_failed(task: tuple, exc: BaseException) -> list[dict]:
    return [_task_failed(p, exc) for p in task[0]]


def _task_failed(path: str, exc: BaseException) -> dict:
    return {"file": str(path), "warnings": [], "notes": [], "exit_code": EXIT_INTERNAL,
            "error": f"internal error: the task analysing this file failed ({type(exc).__name__}: {exc}); "
                     "the other files are not affected"}


def analyze_results(paths: Iterable[str], options: Optional[AnalyzeOptions] = None, *, executor: Any = None,
                    isolate: Optional[bool] = None, progress: Optional[Callable[[int, int], None]] = None,
                    chunksize: Optional[int] = None) -> list[dict]:
    """The result dicts of analyze_file for every path, in input order (see the module docstring).
    ``isolate`` (default: True on an executor, False serially) analyses the files in a child process.
    On an executor the files go in tasks of ``chunksize`` files (default: about 32 tasks in all, as
    ``quadpath.sweep``), so that a task's overhead is shared. ``progress(done, total)`` counts finished files
    across every worker."""
    paths = [str(p) for p in paths]
    opt = copy.copy(options) if options is not None else AnalyzeOptions()
    opt.progress = None  # a callable of this process: never shipped to a worker
    if isolate is None:
        isolate = executor is not None
    if chunksize is None:
        chunksize = 1 if executor is None else max(1, -(-len(paths) // 32))
    if chunksize < 1:
        raise ValueError(f"chunksize: expected >= 1, got {chunksize}")
    tasks = [(tuple(paths[i:i + chunksize]), opt, bool(isolate)) for i in range(0, len(paths), chunksize)]
    chunks = map_ordered(_analyze_chunk, tasks, executor=executor, progress=progress,
                         on_error=_chunk_failed, sizes=[len(t[0]) for t in tasks])
    return [r for chunk in chunks for r in chunk]


def analyze_logs(paths: Iterable[str], options: Optional[AnalyzeOptions] = None, *, executor: Any = None,
                 isolate: Optional[bool] = None, progress: Optional[Callable[[int, int], None]] = None,
                 chunksize: Optional[int] = None):
    """Analyses every log of ``paths`` and returns a pandas DataFrame: one row per file, the columns of
    ``quadpath-analyze --format csv`` plus ``exit_code``; a file that failed is a row with its ``error`` and
    exit code. Serial by default; parallel on a ``concurrent.futures.Executor`` or a Dask ``distributed.Client``
    (module docstring). ``options``: an AnalyzeOptions (path spec, signal mapping, battery, limits, ...)."""
    import pandas as pd

    results = analyze_results(paths, options, executor=executor, isolate=isolate, progress=progress,
                              chunksize=chunksize)
    rows = rows_for(results)
    for row, res in zip(rows, results):
        row["exit_code"] = int(res.get("exit_code", EXIT_OK))
    frame = pd.DataFrame(rows)
    if "error" not in frame:
        frame["error"] = None
    return frame


def analyze_dask(paths: list[str], options: AnalyzeOptions, address: str, progress: str = "auto",
                 stream=None, security: Optional[str] = None) -> Optional[list[dict]]:
    """``quadpath-analyze --dask ADDRESS [--dask-security FILE]``: the results on a Dask cluster (local[:N], or a
    tcp:// / tls:// scheduler address: quadpath.parallel.dask_client), with a bar counting files across the workers
    on ``stream`` (progress "on", or "auto" on a terminal). None when the cluster cannot be had (the reason written
    to ``stream``). A Dask cluster runs code as the cluster decides: use only your own cluster."""
    import sys

    from ..parallel import dask_client

    stream = stream if stream is not None else sys.stderr
    try:
        client = dask_client(address, security=security)
    except (ImportError, ValueError, OSError, TimeoutError) as e:
        stream.write(f"quadpath-analyze: error: --dask {address}: {e}\n")
        return None
    try:
        bar = None
        if progress == "on" or (progress == "auto" and stream.isatty()):
            bar = ProgressBar(f"{len(paths)} files", stream)
        return analyze_results(paths, options, executor=client, progress=bar)
    finally:
        client.close()
