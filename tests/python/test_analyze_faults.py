"""Corrupt inputs never crash the analyzer: truncated at random offsets, flipped bytes, zeroed ranges,
empty files, wrong extensions. A property test over seeds; raise the case count with
QUADPATH_FAULT_CASES=500 (default 40 per base file)."""
import hashlib
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from _analyze_helpers import SAMPLES, kinematic_flight
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.analysis.cli import main
from quadpath.io.writers import write_log

CASES = int(os.environ.get("QUADPATH_FAULT_CASES", "40"))
#: never 1 (internal error) or an exception; 6: the damage made a figure no multirotor can have, refused as such
ALLOWED = {0, 3, 4, 5, 6}
BASES = ["mcap-ros2", "mcap-lcm", "ros1", "ros2-sqlite3", "lcm"]
#: The vehicles' own formats (issue 11), written by quadpath.io.autopilot_writers and checked by their libraries.
VEHICLE_BASES = ["ulog", "dataflash-bin", "dataflash-log", "csv"]


@pytest.fixture(scope="module")
def base_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bases")
    path, rec = kinematic_flight("ellipse", 1.5, 0.05, 400)
    out = {}
    for fmt in BASES:
        p = write_log(rec, d / f"base.{fmt}", fmt)
        if p.is_dir():  # a rosbag2 folder: corrupt its storage file
            p = next(p.glob("*.db3"))
        out[fmt] = p
    from quadpath.io.autopilot_writers import record_to_dataflash, record_to_ulog

    out["ulog"] = Path(record_to_ulog(rec, d / "base.ulg"))
    out["dataflash-bin"] = Path(record_to_dataflash(rec, d / "base.bin"))
    out["dataflash-log"] = Path(record_to_dataflash(rec, d / "base.log", text=True))
    csv = d / "base.csv"
    with open(csv, "w") as fh:
        fh.write("time,x,y,z,voltage,current\n")
        for k in range(len(rec.t)):
            fh.write(f"{rec.t[k]:.4f},{rec.position[k, 0]:.4f},{rec.position[k, 1]:.4f},{rec.position[k, 2]:.4f},"
                     f"{rec.voltage[k]:.3f},{rec.current[k]:.3f}\n")
    out["csv"] = csv
    return out


def _mutate(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    kind = rng.integers(0, 4)
    n = len(data)
    if kind == 0:
        cut = int(rng.integers(0, n))
        return data[:cut], f"truncated at {cut}"
    b = bytearray(data)
    if kind == 1:
        k = int(rng.integers(1, 16))
        for pos in rng.integers(0, n, k):
            b[pos] ^= int(rng.integers(1, 256))
        return bytes(b), f"{k} flipped bytes"
    if kind == 2:
        start = int(rng.integers(0, n))
        length = int(rng.integers(1, 4096))
        b[start:start + length] = bytes(min(length, n - start))
        return bytes(b), f"zeroed {length} bytes at {start}"
    start = int(rng.integers(0, n))
    return data[:start] + data[start + int(rng.integers(1, 64)):], f"bytes deleted at {start}"


@pytest.mark.parametrize("fmt", BASES + VEHICLE_BASES)
def test_corrupt_files_are_read_as_far_as_possible_without_crashing(tmp_path, base_files, fmt):
    data = base_files[fmt].read_bytes()
    ext = base_files[fmt].suffix or ".log"
    codes = {}
    for seed in range(CASES):
        rng = np.random.default_rng(seed)
        bad, what = _mutate(data, rng)
        f = tmp_path / f"case{seed}{ext}"
        f.write_bytes(bad)
        r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse"))
        assert r["exit_code"] in ALLOWED, f"seed {seed} ({what}): {r.get('error')}"
        if r["exit_code"] != 0 or r["warnings"]:
            assert r.get("error") or r.get("implausible") or r["warnings"] or r["notes"], \
                f"seed {seed} ({what}): silent failure"
        codes[r["exit_code"]] = codes.get(r["exit_code"], 0) + 1
        f.unlink()
    assert codes  # for the record: pytest -s shows the spread
    print(fmt, codes)


def test_truncated_mcap_keeps_the_messages_before_the_cut(tmp_path, base_files):
    data = base_files["mcap-ros2"].read_bytes()
    full = analyze_file(str(base_files["mcap-ros2"]))
    f = tmp_path / "half.mcap"
    f.write_bytes(data[: int(len(data) * 0.6)])
    r = analyze_file(str(f))
    assert r["exit_code"] == 0
    assert r["warnings"] and "truncated" in r["warnings"][0]
    assert 0 < r["metrics"]["airborne_s"] < full["metrics"]["airborne_s"]


def test_truncated_lcm_log_warns_and_keeps_the_events_before(tmp_path, base_files):
    data = base_files["lcm"].read_bytes()
    f = tmp_path / "half.lcmlog"
    f.write_bytes(data[: len(data) // 2 + 7])
    r = analyze_file(str(f))
    assert r["exit_code"] == 0
    assert r["warnings"]
    assert r["metrics"]["airborne_s"] > 0


def test_empty_file_and_wrong_extension(tmp_path, base_files, capsys):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    r = analyze_file(str(empty))
    assert r["exit_code"] == 5 and "empty file" in r["error"]
    text = tmp_path / "notes.bag"
    text.write_text("hello, not a bag\n")
    r = analyze_file(str(text))
    assert r["exit_code"] == 5 and "not a log" in r["error"]
    # an LCM log named .mcap and a ROS 1 bag named .db3: read by content, with a note
    for fmt, name in (("lcm", "really_lcm.mcap"), ("ros1", "really_ros1.db3"), ("mcap-ros2", "really_mcap.bag")):
        g = tmp_path / name
        shutil.copy(base_files[fmt], g)
        r = analyze_file(str(g), AnalyzeOptions(path_spec="ellipse"))
        assert r["exit_code"] == 0, r.get("error")
        assert any("extension" in n for n in r["notes"])
    assert main([str(empty), str(text)]) == 5
    assert "Traceback" not in capsys.readouterr().err


def test_inputs_are_never_modified(tmp_path, base_files):
    files = list(base_files.values())
    if SAMPLES.is_dir():
        files += [p for p in SAMPLES.rglob("*") if p.is_file()]
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in files}
    mtimes = {p: p.stat().st_mtime_ns for p in files}
    assert main([str(p) for p in files] + ["--path", "ellipse", "--format", "json"]) in (0, 4, 5)
    for p in files:
        assert hashlib.sha256(p.read_bytes()).hexdigest() == before[p], p
        assert p.stat().st_mtime_ns == mtimes[p], p


def test_truncated_ros1_bag_is_scanned_without_its_index(tmp_path, base_files):
    data = base_files["ros1"].read_bytes()
    full = analyze_file(str(base_files["ros1"]))
    f = tmp_path / "cut.bag"
    f.write_bytes(data[: int(len(data) * 0.6)])
    r = analyze_file(str(f))
    assert r["exit_code"] == 0, r.get("error")
    assert any("record by record" in w for w in r["warnings"])
    assert 0 < r["metrics"]["airborne_s"] < full["metrics"]["airborne_s"]
