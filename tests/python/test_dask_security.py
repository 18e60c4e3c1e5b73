"""Dask with its trust stated (issue 21 item 2): `--dask local:N` is closed to other local processes (mutual TLS with
credentials made for the run, everything on 127.0.0.1, no dashboard), `tls://HOST:PORT` works with a --dask-security
file, and the help says that a Dask cluster runs code as the cluster decides.

The attack is a real second process (dask_intruder.py) that tries every way in without the cluster's credentials at
the scheduler, each worker and each nanny, to run code that creates a marker file; the same intruder runs code on an
open (tcp://) cluster, so a refusal is the cluster's doing, not the intruder's failure."""
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from _analyze_helpers import kinematic_flight
from quadpath import parallel
from quadpath.analysis.cli import main as analyze_main
from quadpath.io.writers import write_log
from quadpath.sim.experiments import main as experiments_main

pytest.importorskip("distributed")
pytest.importorskip("cryptography")

INTRUDER = Path(__file__).with_name("dask_intruder.py")


def _listening(pid: int) -> set[tuple[str, int, str]]:
    """The listening TCP sockets of process ``pid`` as (host, port, inode), read from /proc (not from Dask)."""
    inodes = set()
    fd_dir = f"/proc/{pid}/fd"
    for fd in os.listdir(fd_dir):
        try:
            link = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    found = set()
    for table, v6 in (("tcp", False), ("tcp6", True)):
        try:
            lines = Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            parts = line.split()
            local, state, inode = parts[1], parts[3], parts[9]
            if state != "0A" or inode not in inodes:  # 0A = LISTEN
                continue
            addr_hex, port_hex = local.split(":")
            raw = bytes.fromhex(addr_hex)
            if v6:
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                host = socket.inet_ntop(socket.AF_INET6, raw)
            else:
                host = socket.inet_ntop(socket.AF_INET, raw[::-1])
            found.add((host, int(port_hex, 16), inode))
    return found


@pytest.fixture(scope="module")
def secured():
    """quadpath's own --dask local:2 cluster, and the listening sockets this process had before it."""
    before = _listening(os.getpid())
    client = parallel.dask_client("local:2")
    try:
        yield client, before
    finally:
        client.close()


def _addresses(client) -> list[str]:
    """The scheduler's address first, then every worker's and nanny's."""
    info = client.scheduler_info()
    return [client.scheduler.address] + [a for w, d in sorted(info["workers"].items()) for a in (w, d["nanny"])]


def _intrude(addresses: list[str], marker: Path) -> list[dict]:
    out = subprocess.run([sys.executable, str(INTRUDER), str(marker)] + addresses, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout)


def test_another_local_process_cannot_run_code_on_a_local_cluster(secured, tmp_path):
    client, _ = secured
    assert client.submit(pow, 2, 10).result() == 1024  # quadpath's own client runs code there
    assert len(client.run(os.getpid)) == 2
    addresses = _addresses(client)
    assert len(addresses) == 5 and all(a.startswith("tls://127.0.0.1:") for a in addresses)
    marker = tmp_path / "intruder-ran-code"
    attempts = _intrude(addresses, marker)
    assert len(attempts) == 3 * len(addresses)
    ran = [a for a in attempts if not a["outcome"].startswith("refused")]
    assert not ran, ran
    assert not marker.exists()
    assert client.submit(pow, 3, 3).result() == 27  # still serving its own client after the attempts


def test_the_intruder_does_run_code_on_an_open_cluster(tmp_path):
    """The control: the cluster quadpath-analyze used to start (tcp://, no credentials) lets the same intruder run
    code, at the scheduler and at the worker."""
    import distributed

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        worker = next(iter(cluster.scheduler_info["workers"]))
        marker = tmp_path / "intruder-ran-code"
        attempts = _intrude([cluster.scheduler_address, worker], marker)
    ran = {(a["address"], a["way"]) for a in attempts if a["outcome"] == "ran"}
    assert (cluster.scheduler_address, "as given") in ran and (worker, "as given") in ran
    assert marker.exists()


def test_the_local_cluster_listens_on_loopback_only_and_serves_no_dashboard(secured):
    client, before = secured
    mine = _listening(os.getpid()) - before  # the scheduler and the nannies live in this process
    workers = set().union(*(_listening(pid) for pid in client.run(os.getpid).values()))
    sockets = mine | workers
    assert len(sockets) >= 8  # scheduler + its HTTP server, 2 nannies, 2 workers + their HTTP servers
    assert {host for host, _, _ in sockets} == {"127.0.0.1"}, sorted(sockets)
    # Dask's HTTP servers cannot be switched off: they answer, on loopback, with nothing (no dashboard, no cluster
    # state, no proxy).
    http = client.cluster.scheduler.http_server
    assert (http.address, http.port) in {(h, p) for h, p, _ in mine}
    for route in ("/status", "/info/main/workers.html", "/json/counts.json", "/metrics", "/health", "/proxy/1/x"):
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{http.port}{route}", timeout=10)
        assert e.value.code == 404, route


def _temporary_credentials(folder: Path) -> dict[str, Path]:
    """A CA, certificate and key (Security.temporary()'s self-signed pair) written as PEM files."""
    from distributed import Security

    sec = Security.temporary()
    files = {"ca": folder / "ca.pem", "cert": folder / "cert.pem", "key": folder / "key.pem"}
    files["ca"].write_text(sec.tls_ca_file)
    files["cert"].write_text(sec.tls_client_cert)
    files["key"].write_text(sec.tls_client_key)
    files["key"].chmod(0o600)
    return files


def test_a_security_file_names_the_ca_cert_and_key(tmp_path):
    (tmp_path / "tls").mkdir()
    creds = _temporary_credentials(tmp_path / "tls")
    f = tmp_path / "tls" / "security.txt"
    f.write_text("# my cluster\nca = ca.pem\ncert = cert.pem   # this client\n\nkey = key.pem\n")
    sec = parallel.load_security(f)
    assert sec.require_encryption
    assert (sec.tls_ca_file, sec.tls_client_cert, sec.tls_client_key) == tuple(str(creds[k]) for k in
                                                                              ("ca", "cert", "key"))
    bad = {"ca = ca.pem\ncert = cert.pem\nuser = x\n": "unknown name 'user'",
           "ca = ca.pem\n": "cert missing",
           "ca = ca.pem\ncert = missing.pem\n": "cert: .*no such file",
           "ca = ca.pem\nca = ca.pem\ncert = cert.pem\n": "ca given twice",
           "ca ca.pem\n": "expected NAME = PATH",
           "ca = tls\ncert = cert.pem\n": "a folder"}
    for text, message in bad.items():
        g = tmp_path / "bad.txt"
        g.write_text(text.replace("ca.pem", str(creds["ca"])).replace("= cert.pem", f"= {creds['cert']}")
                     .replace("= tls", f"= {tmp_path / 'tls'}"))
        with pytest.raises(ValueError, match=message):
            parallel.load_security(g)
    with pytest.raises(ValueError, match="no such file"):
        parallel.load_security(tmp_path / "none.txt")


def test_addresses_and_security_that_do_not_go_together_are_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match="tls:// scheduler needs --dask-security"):
        parallel.dask_client("tls://127.0.0.1:1")
    creds = _temporary_credentials(tmp_path)
    f = tmp_path / "security.txt"
    f.write_text(f"ca = {creds['ca']}\ncert = {creds['cert']}\nkey = {creds['key']}\n")
    with pytest.raises(ValueError, match="goes with a tls:// scheduler"):
        parallel.dask_client("tcp://127.0.0.1:1", security=str(f))
    with pytest.raises(ValueError, match="makes its own credentials"):
        parallel.dask_client("local:2", security=str(f))
    log = tmp_path / "none.mcap"
    assert analyze_main([str(log), "--dask-security", str(f)]) == 2
    assert "--dask-security goes with --dask tls://" in capsys.readouterr().err
    assert analyze_main([str(log), "--dask", "tls://127.0.0.1:1"]) == 2
    assert "needs --dask-security FILE" in capsys.readouterr().err
    assert experiments_main(["table1", "--no-plots", "--dask-security", str(f)]) == 2
    assert "--dask-security goes with --dask" in capsys.readouterr().err


def test_help_states_what_a_dask_cluster_is_trusted_with(capsys):
    for main in (analyze_main, experiments_main):
        assert main(["--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        assert "A Dask cluster runs code as the cluster decides: use only your own cluster" in text
        assert "--dask-security FILE" in text
    for doc in (parallel.dask_client.__doc__, parallel.__doc__):
        assert "runs code as the cluster decides: use only your own cluster" in " ".join(doc.split())


def test_a_tls_scheduler_with_a_security_file_gives_the_serial_table(tmp_path, capsys):
    """--dask tls://HOST:PORT --dask-security FILE against a scheduler and a worker started with the `dask` command
    over TLS (the credentials as files): the serial table; without the file, a usage error."""
    import shutil

    creds = _temporary_credentials(tmp_path)
    sec_file = tmp_path / "security.txt"
    sec_file.write_text("ca = ca.pem\ncert = cert.pem\nkey = key.pem\n")
    flights = []
    for i, (shape, speed) in enumerate([("ellipse", 1.0), ("ellipse", 1.5)]):
        _, rec = kinematic_flight(shape, speed)
        flights.append(str(write_log(rec, tmp_path / f"f{i}.mcap", "mcap-ros2")))
    dask_cli = shutil.which("dask") or os.path.join(os.path.dirname(sys.executable), "dask")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tls://127.0.0.1:{port}"
    tls = ["--tls-ca-file", str(creds["ca"]), "--tls-cert", str(creds["cert"]), "--tls-key", str(creds["key"])]
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    logs = [open(tmp_path / n, "w") for n in ("scheduler.log", "worker.log")]
    procs = [subprocess.Popen([dask_cli, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--protocol",
                               "tls", "--no-dashboard"] + tls, stdout=logs[0], stderr=subprocess.STDOUT, env=env)]
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        procs.append(subprocess.Popen([dask_cli, "worker", address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1"] + tls,
                                      stdout=logs[1], stderr=subprocess.STDOUT, env=env))
        code = analyze_main(flights + ["--path", "ellipse"])
        serial = capsys.readouterr().out
        assert analyze_main(flights + ["--path", "ellipse", "--dask", address, "--dask-security", str(sec_file),
                                       "--progress", "off"]) == code
        assert capsys.readouterr().out == serial
        marker = tmp_path / "intruder-ran-code"
        attempts = _intrude([address], marker)
        assert all(a["outcome"].startswith("refused") for a in attempts), attempts
        assert not marker.exists()
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in logs:
            f.close()
