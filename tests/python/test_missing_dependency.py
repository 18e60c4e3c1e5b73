"""A missing dependency is one line naming the package and how to install it, with the tool's usage exit code:
never a traceback, never a silent "the log holds no messages" (issue 24, item 1).

Each test runs a console script's ``main`` in a fresh interpreter whose ``sys.meta_path`` starts with a finder
that refuses the named top-level packages (``ModuleNotFoundError``, as if they were not installed); the input
files are written here, in this process, where the packages are present.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import quadpath
from _analyze_helpers import SAMPLES, kinematic_flight
from quadpath.analysis.reading import EXIT_OK, EXIT_USAGE

ULOG = SAMPLES / "px4" / "motor_failure.ulg"

#: Runs ENTRY ("module:function") as its console script does, with the packages in BLOCKED not importable.
PRELUDE = """
import importlib, sys
BLOCKED = set(sys.argv[1].split(","))
class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Blocker())
module, _, function = sys.argv[2].partition(":")
sys.argv = [sys.argv[2]] + sys.argv[3:]
sys.exit(getattr(importlib.import_module(module), function)())
"""



def run_blocked(blocked: str, entry: str, *args, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    root = str(Path(quadpath.__file__).resolve().parents[1])  # the quadpath imported here, source tree or not
    env["PYTHONPATH"] = os.pathsep.join([root] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("LCM_DEFAULT_URL", None)
    return subprocess.run([sys.executable, "-c", PRELUDE, blocked, entry, *map(str, args)], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=240)


def assert_one_line(p: subprocess.CompletedProcess, line: str, code: int = EXIT_USAGE) -> None:
    """``line`` is said once, on a line of its own (after the tool's or the file's prefix), with ``code``,
    and no traceback."""
    out = p.stdout + p.stderr
    assert "Traceback" not in out, out
    assert "internal error" not in out, out
    hits = [ln for ln in out.splitlines() if ln.endswith(line)]
    assert len(hits) == 1, out
    assert p.returncode == code, out


@pytest.fixture(scope="module")
def flight():
    """A short flight record (the core's controller, perfect velocity tracking) to write in each format."""
    return kinematic_flight(steps=300)[1]


# ---- default dependencies (pip install quadpath installs them; a user's environment may lack one) ----
@pytest.mark.parametrize("fmt", ["ros1", "ros2-sqlite3"])
def test_rosbags(tmp_path, flight, fmt):
    from quadpath.io.writers import write_log

    log = write_log(flight, tmp_path / f"flight_{fmt}", fmt)
    p = run_blocked("rosbags", "quadpath.analysis.cli:main", log)
    assert "holds no messages" not in p.stdout + p.stderr
    assert_one_line(p, "decoding ROS messages needs the rosbags package: pip install rosbags")


def test_pymavlink_tlog(tmp_path, flight):
    from quadpath.io.tlog_writer import record_to_tlog

    log = record_to_tlog(flight, tmp_path / "flight.tlog")
    p = run_blocked("pymavlink", "quadpath.analysis.cli:main", log)
    assert_one_line(p, "reading a tlog needs the pymavlink package: pip install pymavlink")


def test_pymavlink_dataflash(tmp_path, flight):
    from quadpath.io.autopilot_writers import record_to_dataflash

    log = record_to_dataflash(flight, tmp_path / "flight.bin")
    p = run_blocked("pymavlink", "quadpath.analysis.cli:main", log)
    assert_one_line(p, "reading a DataFlash log needs the pymavlink package: pip install pymavlink")


@pytest.mark.parametrize("package, compression", [("zstandard", "zstd"), ("lz4", "lz4")])
def test_compressed_chunks(tmp_path, package, compression):
    """An MCAP's compressed chunks: the reader skips each with a warning that names the package (the file is
    read on; what the other chunks hold is still used)."""
    from mcap.writer import CompressionType, Writer

    log = tmp_path / f"{compression}.mcap"
    with open(log, "wb") as f:
        w = Writer(f, compression=getattr(CompressionType, compression.upper()))
        w.start()
        schema = w.register_schema("pose", "jsonschema", b"{}")
        channel = w.register_channel("/pose", "json", schema)
        for k in range(20):
            w.add_message(channel, log_time=k * 10**8, publish_time=k * 10**8, data=b'{"x": 1.0, "y": 2.0}')
        w.finish()
    p = run_blocked(package, "quadpath.analysis.cli:main", log)
    out = p.stdout + p.stderr
    assert "Traceback" not in out and "internal error" not in out, out
    assert f"{compression} chunks need the {package} package: pip install {package}" in out, out
    assert "corrupt" not in out, out  # not mistaken for damaged data


def test_matplotlib_plot(tmp_path):
    p = run_blocked("matplotlib", "quadpath.analysis.cli:main", ULOG, "--plot", tmp_path / "plots")
    assert_one_line(p, "--plot needs the matplotlib package: pip install matplotlib")


def test_matplotlib_experiments(tmp_path):
    p = run_blocked("matplotlib", "quadpath.sim.experiments:main", "--out", tmp_path / "exp")
    assert_one_line(p, "the figures need the matplotlib package: pip install matplotlib (or use --no-plots)")
    assert not (tmp_path / "exp").exists() or not any((tmp_path / "exp").iterdir())  # refused before flying


def test_bokeh_report(tmp_path):
    p = run_blocked("bokeh", "quadpath.analysis.cli:main", ULOG, "--report", tmp_path / "r.html")
    assert_one_line(p, "--report needs the bokeh package: pip install bokeh")
    assert not (tmp_path / "r.html").exists()


@pytest.mark.parametrize("package, line", [("lcm", "quadpath-record needs the lcm package: pip install lcm"),
                                           ("mcap", "writing MCAP needs the mcap package: pip install mcap")])
def test_record(tmp_path, package, line):
    p = run_blocked(package, "quadpath.onboard.record:main", tmp_path / "out.mcap", "--duration", "0.1")
    assert_one_line(p, line, code=2)


# ---- extras: pip install 'quadpath[dask]' ----
@pytest.mark.parametrize("package", ["dask", "distributed"])
def test_dask(package):
    p = run_blocked(package, "quadpath.analysis.cli:main", ULOG, "--dask", "local:1")
    assert_one_line(p, f"Dask needs the {package} package: pip install 'quadpath[dask]'")


def test_dask_experiments():
    p = run_blocked("distributed", "quadpath.sim.experiments:main", "--dask", "local:1", "--no-plots")
    assert_one_line(p, "Dask needs the distributed package: pip install 'quadpath[dask]'")


def test_cryptography():
    p = run_blocked("cryptography", "quadpath.analysis.cli:main", ULOG, "--dask", "local:1")
    assert_one_line(p, "a local Dask cluster (TLS) needs the cryptography package: pip install 'quadpath[dask]'")


# ---- test-only packages: nothing a command runs imports them ----
def test_test_only_packages_not_needed():
    """pyulog, mavsdk, playwright and rotorpy are only the tests' and benchmarks' references: a ULog is read and
    analysed without them."""
    p = run_blocked("pyulog,mavsdk,playwright,rotorpy", "quadpath.analysis.cli:main", ULOG)
    assert p.returncode == EXIT_OK, p.stdout + p.stderr
    assert "motor_failure.ulg" in p.stdout
