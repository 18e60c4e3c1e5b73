"""Hostile input (issue 8): files crafted to hurt never run code, never crash, never exhaust the machine.

Every case of the generated corpus (hostile_corpus.py) is analysed by quadpath-analyze in a child process
with a 1 GB address-space limit and a time limit. Each run must end by itself (no signal, no timeout), with
no traceback, an exit code from the documented ones, its inputs unchanged (hashed before and after), and no
marker file that crafted content would create if it ever ran; most cases also check what was recovered
and that the warning names the limit or the damage.
"""
from __future__ import annotations

import hashlib
import json
import os
import resource
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _analyze_helpers import kinematic_flight, record_metrics
from hostile_corpus import (
    GiB,
    Case,
    bz2_zeros,
    hostile_lcm_source,
    mcap_channel,
    mcap_chunk,
    mcap_file,
    mcap_message,
    mcap_schema,
    ros1_bag,
    ros1_chunk,
    ros1_conn,
    zstd_frames,
)

#: The child's address-space limit [bytes] and time limit [s].
MEMORY_LIMIT = 1 << 30
TIME_LIMIT = 120.0


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def analyze_limited(args: list, cwd: Path) -> tuple[int, str, str]:
    """quadpath-analyze ARGS --format json in a child process under the memory and time limits."""
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-m", "quadpath.analysis.cli", *map(str, args), "--format", "json"],
                       cwd=cwd, env=env, capture_output=True, text=True, timeout=TIME_LIMIT,
                       preexec_fn=_limit_memory, stdin=subprocess.DEVNULL)
    return r.returncode, r.stdout, r.stderr


def _hash(p: Path) -> str:
    if p.is_dir():
        return "".join(_hash(c) for c in sorted(p.iterdir()))
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "special"


def run_case(case: Case, cwd: Path) -> dict:
    before = {p: _hash(p) for p in case.inputs}
    code, out, err = analyze_limited(case.args, cwd)
    assert code >= 0, f"{case.name}: killed by signal {-code}\n{err[-2000:]}"
    assert code in case.codes, f"{case.name}: exit {code}\n{out[-2000:]}\n{err[-2000:]}"
    assert "Traceback" not in err and "Traceback" not in out, f"{case.name}: {err[-3000:]}"
    for p in case.inputs:
        assert _hash(p) == before[p], f"{case.name}: input {p} changed"
    if case.marker is not None:
        assert not case.marker.exists(), f"{case.name}: crafted content ran code (marker {case.marker} exists)"
    text = out + err
    for s in case.expect:
        assert s in text, f"{case.name}: {s!r} not in the output\n{text[-3000:]}"
    for s in case.forbid:
        assert s not in text, f"{case.name}: {s!r} in the output"
    data = json.loads(out) if out.strip().startswith("[") else []
    return data[0] if data else {}


# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flight_files(tmp_path_factory):
    """Clean flights written by the real writers, to damage."""
    from quadpath.io.writers import write_log

    d = tmp_path_factory.mktemp("clean")
    path, rec = kinematic_flight("ellipse", 1.5)
    return {fmt: write_log(rec, d / f"clean.{fmt}", fmt) for fmt in ("mcap-ros2", "mcap-lcm", "lcm", "ros1")}, rec


def _messages(result: dict) -> int:
    return result.get("summary", {}).get("messages", 0)


# ---- decompression bombs ----
def test_mcap_zstd_bomb_declaring_4_gib_is_skipped_and_the_rest_read(tmp_path):
    good = mcap_message(1, 10**18, b"{}")
    f = tmp_path / "zstd_bomb.mcap"
    f.write_bytes(mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"),
                            mcap_chunk(zstd_frames(64 << 20, 64), "zstd", declared=4 * GiB), good))
    r = run_case(Case("zstd bomb (declared)", [f], [f], expect=["chunk_bytes"]), tmp_path)
    assert _messages(r) == 1  # the message after the bomb was read


def test_mcap_zstd_bomb_lying_about_its_size_stops_while_inflating(tmp_path):
    f = tmp_path / "zstd_liar.mcap"
    f.write_bytes(mcap_file(mcap_chunk(zstd_frames(64 << 20, 64), "zstd", declared=1 << 20)))
    run_case(Case("zstd bomb (lying)", [f], [f], expect=["more than the 1048576 bytes declared"]), tmp_path)


def test_mcap_zstd_bomb_under_the_chunk_limit_stops_at_the_total(tmp_path):
    f = tmp_path / "zstd_total.mcap"
    chunks = [mcap_chunk(zstd_frames(64 << 20, 2), "zstd", declared=128 << 20) for _ in range(3)]
    f.write_bytes(mcap_file(*chunks))
    run_case(Case("zstd bombs (total)", [f, "--limit", "total_bytes=200M"], [f], expect=["total_bytes"]), tmp_path)


def test_mcap_lz4_bomb_is_skipped(tmp_path):
    import lz4.frame

    f = tmp_path / "lz4_bomb.mcap"
    f.write_bytes(mcap_file(mcap_chunk(lz4.frame.compress(b"\0" * (64 << 20)), "lz4", declared=1 << 20),
                            mcap_chunk(b"", "lz4", declared=3 * GiB)))
    run_case(Case("lz4 bomb", [f], [f], expect=["chunk_bytes", "more than the 1048576 bytes declared"]), tmp_path)


@pytest.mark.parametrize("comp", ["bz2", "lz4"])
def test_ros1_chunk_bombs_are_skipped(tmp_path, comp):
    import lz4.frame

    zeros = (lambda n: bz2_zeros(n)) if comp == "bz2" else (lambda n: lz4.frame.compress(b"\0" * n))
    f = tmp_path / f"{comp}_bomb.bag"
    f.write_bytes(ros1_bag(ros1_conn(), ros1_chunk(comp, zeros(8 << 20), declared=1 << 20),
                           ros1_chunk(comp, zeros(1 << 20), declared=(4 * GiB) - 1)))
    run_case(Case(f"ROS 1 {comp} bomb", [f], [f], expect=["more than the 1048576 bytes declared", "chunk_bytes"]),
             tmp_path)


# ---- huge lengths ----
def test_lcm_event_with_a_data_length_near_2_31_is_skipped_and_reading_goes_on(tmp_path, flight_files):
    files, rec = flight_files
    data = files["lcm"].read_bytes()
    cut = _event_offsets(data)[len(rec) // 2]
    evil = struct.pack(">Iqqii", 0xEDA1DA01, 7, 0, 5, 2**31 - 2) + b"HUGE!"
    f = tmp_path / "huge.lcmlog"
    f.write_bytes(data[:cut] + evil + data[cut:])
    r = run_case(Case("LCM data length 2^31", [f, "--path", "ellipse"], [f], codes=(0,), expect=["corrupt"]),
                 tmp_path)
    assert _messages(r) == len(_event_offsets(data))  # every real event was read


def test_mcap_message_length_past_the_file_and_cdr_sequence_of_2_32(tmp_path):
    seq = struct.pack("<4sI", b"\0\x01\0\0", 0xFFFFFFFF)  # CDR header, then a sequence length of 2^32-1
    f = tmp_path / "lengths.mcap"
    f.write_bytes(mcap_file(mcap_schema(1, "hostile/msg/Seq", "ros2msg", b"float64[] data\n"),
                            mcap_channel(1, 1, "/seq", "cdr"), mcap_message(1, 1, seq),
                            struct.pack("<BQ", 5, 2**60)))
    run_case(Case("huge lengths", [f, "--signal", "vx=/seq:data[0]"], [f], codes=(4,)), tmp_path)


def test_cdr_schema_with_a_huge_fixed_array_is_refused_before_decoding(tmp_path):
    f = tmp_path / "big_array.mcap"
    nested = b"Big[100000] items\n================\nMSG: hostile/Big\nfloat64[100000] x\n"
    f.write_bytes(mcap_file(mcap_schema(1, "hostile/msg/Huge", "ros2msg", b"float64[1000000000] data\n"),
                            mcap_channel(1, 1, "/huge", "cdr"), mcap_message(1, 1, b"\0\x01\0\0" + b"\0" * 64),
                            mcap_schema(2, "hostile/msg/Nested", "ros2msg", nested),
                            mcap_channel(2, 2, "/nested", "cdr"), mcap_message(2, 1, b"\0\x01\0\0" + b"\0" * 64)))
    run_case(Case("huge fixed arrays", [f, "--signal", "vx=/huge:data[0]", "--signal", "vy=/nested:items[0].x[0]"],
                  [f], codes=(4,), expect=["array_length"]), tmp_path)


def test_ros1_record_header_length_near_4_gib(tmp_path):
    f = tmp_path / "header.bag"
    f.write_bytes(b"#ROSBAG V2.0\n" + struct.pack("<I", 0xFFFFFFF0) + b"op=\x03")
    run_case(Case("ROS 1 huge header", [f], [f], codes=(4, 5)), tmp_path)


# ---- schemas with code in their comments ----
def test_lcm_schema_in_an_mcap_with_code_in_its_comments_never_runs(tmp_path, flight_files):
    from quadpath.onboard import msgs

    files, _rec = flight_files
    marker = tmp_path / "MARKER"
    source = hostile_lcm_source(marker, msgs.type_source(msgs.vehicle_state_t))
    data = msgs.vehicle_state_t()
    data.position, data.velocity_body = [1.0, 2.0, 1.0], [0.5, 0.0, 0.0]
    f = tmp_path / "schema.mcap"
    f.write_bytes(mcap_file(mcap_schema(1, "quadpath_msgs.vehicle_state_t", "lcm", source.encode()),
                            mcap_channel(1, 1, "QUADPATH_STATE", "lcm"),
                            *[mcap_message(1, 10**18 + i * 10**7, data.encode()) for i in range(50)]))
    r = run_case(Case("LCM schema with code (MCAP)", [f], [f], codes=(0,), marker=marker), tmp_path)
    assert _messages(r) == 50 and r["summary"]["channels"][0]["type"] == "quadpath_msgs.vehicle_state_t"


def test_lcm_types_folder_with_code_in_its_comments_never_runs(tmp_path, flight_files):
    from quadpath.onboard import msgs

    files, _rec = flight_files
    marker = tmp_path / "MARKER"
    types = tmp_path / "types"
    types.mkdir()
    (types / "evil.lcm").write_text(hostile_lcm_source(marker, msgs.type_source(msgs.vehicle_state_t))
                                    .replace("package quadpath_msgs;", "package evil;"))
    run_case(Case("LCM types with code (--lcm-types)", [files["lcm"], "--lcm-types", types, "--path", "ellipse"],
                  [files["lcm"], types / "evil.lcm"], codes=(0,), marker=marker), tmp_path)


# ---- recovery ----
def test_a_bit_flip_in_each_mcap_chunk_loses_only_that_chunk(tmp_path, flight_files):
    files, rec = flight_files
    src = files["mcap-ros2"].read_bytes()
    chunks = _mcap_chunk_offsets(src)
    assert len(chunks) >= 3
    total = _messages(run_case(Case("clean", [files["mcap-ros2"]], [files["mcap-ros2"]]), tmp_path))
    assert total == 3 * len(rec)  # odom, battery, desired speed
    for k, (off, length) in enumerate(chunks[:3]):
        b = bytearray(src)
        b[off + length // 2] ^= 0x10  # inside the compressed records
        f = tmp_path / f"flip{k}.mcap"
        f.write_bytes(bytes(b))
        r = run_case(Case(f"bit flip in chunk {k}", [f, "--path", "ellipse"], [f], codes=(0,),
                          expect=[f"chunk at byte {off}"]), tmp_path)
        assert 0.9 * total < _messages(r) < total, k  # one chunk of 28 lost


def test_a_flipped_chunk_length_resumes_at_the_next_chunk(tmp_path, flight_files):
    files, rec = flight_files
    src = bytearray(files["mcap-ros2"].read_bytes())
    off, _ = _mcap_chunk_offsets(bytes(src))[0]
    src[off + 1 + 6] ^= 0x40  # the record length's 7th byte: now far past the end of the file
    f = tmp_path / "length.mcap"
    f.write_bytes(bytes(src))
    r = run_case(Case("chunk length flipped", [f, "--path", "ellipse"], [f], codes=(0,),
                      expect=["skipped to the next chunk"]), tmp_path)
    assert _messages(r) > 0.9 * 3 * len(rec)


def test_garbage_in_the_middle_of_an_lcm_log_is_skipped_and_the_rest_read(tmp_path, flight_files):
    files, rec = flight_files
    data = files["lcm"].read_bytes()
    offs = _event_offsets(data)
    mid = offs[len(offs) // 2] + 9  # inside an event: that one is lost
    garbage = np.random.default_rng(3).integers(0, 256, 5000, dtype=np.uint8).tobytes()
    f = tmp_path / "garbage.lcmlog"
    f.write_bytes(data[:mid] + garbage + data[mid:])
    r = run_case(Case("LCM garbage mid-file", [f, "--path", "ellipse"], [f], codes=(0,),
                      expect=["resynchronised"]), tmp_path)
    assert _messages(r) == len(offs) - 1


# ---- confident wrong answers ----
def test_a_voltage_of_1e30_is_rejected_with_a_warning_and_strict_exits_3(tmp_path):
    import dataclasses

    from quadpath.io.writers import write_log

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    v = rec.voltage.copy()
    v[100] = 1e30
    f = write_log(dataclasses.replace(rec, voltage=v), tmp_path / "volt.lcmlog", "lcm")
    r = run_case(Case("voltage 1e30", [f, "--path", "ellipse"], [f], codes=(0,), expect=["not physical"]), tmp_path)
    assert r["metrics"]["energy_wh"] == pytest.approx(truth["energy_wh"], rel=1e-2)
    code, _, _ = analyze_limited([f, "--path", "ellipse", "--strict"], tmp_path)
    assert code == 3


def test_two_percent_of_timestamps_shifted_by_years_do_not_stretch_the_flight(tmp_path):
    import dataclasses

    from quadpath.io.writers import write_log

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    rng = np.random.default_rng(5)
    t = rec.t.copy()
    bad = rng.choice(np.arange(10, len(t) - 10), size=len(t) // 50, replace=False)
    t[bad] += rng.integers(1, 30, len(bad)) * 365.25 * 86400.0  # 1-30 years later
    f = write_log(dataclasses.replace(rec, t=t), tmp_path / "stamps.lcmlog", "lcm")
    r = run_case(Case("2 % stamps shifted", [f, "--path", "ellipse"], [f], codes=(0,),
                      expect=["implausible timestamps"]), tmp_path)
    assert r["metrics"]["airborne_s"] == pytest.approx(truth["airborne_s"], rel=0.01)
    assert r["metrics"]["duration_s"] < 1.01 * truth["airborne_s"]


# ---- files ----
def test_a_fifo_as_log_or_mapping_is_refused_without_hanging(tmp_path, flight_files):
    files, _ = flight_files
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    run_case(Case("FIFO log", [fifo], [], codes=(5,), expect=["FIFO"]), tmp_path)
    code, _out, err = analyze_limited([files["lcm"], "--mapping", fifo], tmp_path)
    assert code == 2 and "FIFO" in err


def test_bag_folder_members_are_confined_to_the_folder(tmp_path, flight_files):
    files, _ = flight_files
    secret = tmp_path / "secret.db3"
    secret.write_bytes(b"SQLite format 3\x00TOPSECRET" + b"\0" * 100)
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "escape.db3").symlink_to(secret)
    (bag / "flight.mcap").write_bytes(files["mcap-ros2"].read_bytes())
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  relative_file_paths:\n"
                                       "  - ../secret.db3\n  - /etc/passwd\n  - escape.db3\n  - flight.mcap\n")
    r = run_case(Case("bag folder escape", [bag, "--path", "ellipse"], [bag, secret], codes=(0,),
                      expect=["no regular file inside the bag folder"], forbid=["TOPSECRET", "root:"]), tmp_path)
    assert _messages(r) > 0


def test_plots_never_follow_a_symlink_and_same_names_under_j_do_not_collide(tmp_path, flight_files):
    files, _ = flight_files
    out = tmp_path / "plots"
    out.mkdir()
    target = tmp_path / "victim.png"
    (out / "clean.mcap-ros2_xy.png").symlink_to(target)  # dangling: a write through it would create the victim
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for d in (a, b):
        (d / "f.mcap").write_bytes(files["mcap-ros2"].read_bytes())
    run_case(Case("plots", [files["mcap-ros2"], a / "f.mcap", b / "f.mcap", "--path", "ellipse", "--plot", out,
                            "-j", "2"], [files["mcap-ros2"]], codes=(0,)), tmp_path)
    assert not target.exists()
    pngs = [p for p in out.iterdir() if not p.is_symlink()]
    assert len(pngs) == 3 * 4 and all(p.read_bytes()[:4] == b"\x89PNG" for p in pngs)


def test_a_crashed_worker_costs_only_its_own_file(tmp_path, flight_files, monkeypatch, capsys):
    import signal as sig

    from quadpath.analysis import cli

    files, _ = flight_files
    real = cli.analyze_file

    def crashing(path, opt):
        if str(path).endswith(".lcm"):
            os.kill(os.getpid(), sig.SIGSEGV)
        return real(path, opt)

    monkeypatch.setattr(cli, "analyze_file", crashing)
    args = [str(files["mcap-ros2"]), str(files["lcm"]), str(files["ros1"]), "--path", "ellipse", "--format", "json"]
    code = cli.main(args + ["-j", "2"])
    res = json.loads(capsys.readouterr().out)
    assert code == 1
    assert [r["exit_code"] for r in res] == [0, 1, 0]
    assert "SIGSEGV" in res[1]["error"] and res[0]["metrics"]["rmse_m"] == res[2]["metrics"]["rmse_m"]


def test_the_package_never_executes_file_content():
    """No exec/eval/compile/pickle/dynamic import anywhere in quadpath's Python sources."""
    import re

    import quadpath

    root = Path(quadpath.__file__).parent
    bad = re.compile(r"\b(exec|eval|compile)\s*\(|\bpickle\b|__import__|importlib\.import_module|"
                     r"\.register\(|which\(\s*.lcm-gen")
    # the one exception: write_log's navdata export registers the definition the *caller* passes in, to
    # serialise with rosbags; it writes a log, it never reads one
    allowed = {"io/writers.py": 'ts.register(get_types_from_msg(navdata_msgdef, "ardrone_autonomy/msg/Navdata"))'}
    hits = []
    for p in root.rglob("*.py"):
        rel = str(p.relative_to(root))
        for n, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if bad.search(code) and "re.compile" not in code and allowed.get(rel) != line.strip():
                hits.append(f"{rel}:{n}: {line.strip()}")
    assert not hits, "\n".join(hits)


# ---- helpers ----
def _event_offsets(data: bytes) -> list[int]:
    offs, p = [], 0
    while p + 28 <= len(data):
        _sync, _n, _t, clen, dlen = struct.unpack_from(">Iqqii", data, p)
        offs.append(p)
        p += 28 + clen + dlen
    return offs


def _mcap_chunk_offsets(data: bytes) -> list[tuple[int, int]]:
    out, p = [], 8
    while p + 9 <= len(data):
        op, ln = struct.unpack_from("<BQ", data, p)
        if op == 6:
            out.append((p, 9 + ln))
        if op in (0x0F, 0x02):
            break
        p += 9 + ln
    return out


# ---- the vehicles' own formats (issue 11) ----
def test_ulog_formats_that_recurse_or_explode_are_refused_and_the_good_topic_read(tmp_path):
    from hostile_corpus import ulog_hostile_formats

    f = tmp_path / "formats.ulg"
    f.write_bytes(ulog_hostile_formats())
    r = run_case(Case("ULog hostile formats", [f, "--signal", "x=good:x"], [f], codes=(0, 4),
                      expect=["nested deeper than", "larger than"]), tmp_path)
    good = [c for c in r["summary"]["channels"] if c["topic"] == "good"]
    assert good and good[0]["count"] == 100


def test_ulog_garbage_mid_file_is_skipped_and_the_rest_read(tmp_path):
    from hostile_corpus import ulog_garbage_between_records

    f = tmp_path / "garbage.ulg"
    f.write_bytes(ulog_garbage_between_records())
    r = run_case(Case("ULog garbage", [f, "--signal", "x=good:x"], [f], codes=(0, 4),
                      expect=["damaged record", "truncated"]), tmp_path)
    assert [c["count"] for c in r["summary"]["channels"] if c["topic"] == "good"] == [400]


def test_a_dataflash_train_of_bad_messages_does_not_overflow_pymavlinks_stack(tmp_path):
    from hostile_corpus import dataflash_damage_train

    f = tmp_path / "train.bin"
    f.write_bytes(dataflash_damage_train())
    run_case(Case("DataFlash damage train", [f], [f], codes=(4, 5)), tmp_path)


def test_a_dataflash_log_over_the_total_limit_is_refused_before_pymavlink_maps_it(tmp_path):
    from quadpath.io.autopilot_writers import record_to_dataflash

    path, rec = kinematic_flight("ellipse", 1.5, 0.05, 400)
    f = tmp_path / "big.bin"
    record_to_dataflash(rec, f)
    run_case(Case("DataFlash over total_bytes", [f, "--limit", "total_bytes=4K"], [f], codes=(4, 5),
                  expect=["total_bytes"]), tmp_path)


def test_a_csv_line_of_8_mib_is_skipped(tmp_path):
    from hostile_corpus import csv_with_a_huge_line

    f = tmp_path / "huge_line.csv"
    f.write_bytes(csv_with_a_huge_line())
    r = run_case(Case("CSV huge line", [f], [f], codes=(0, 3), expect=["a line longer than"]), tmp_path)
    assert r["summary"]["messages"] == 101
