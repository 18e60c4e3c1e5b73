"""Hostile containers, round two (issue 21): small MCAP, ROS and LCM files whose cost once grew faster than
their size. Each shape is generated here, analysed by ``quadpath.analysis.analyze_file`` in a child process
(plain, with ``info=True`` and with ``fast=False``), and must finish within TIME_LIMIT seconds of CPU time and
MEMORY_LIMIT_MB of peak memory; doubling the hostile count may at most double the time (SCALING_SLACK).

Shapes: MCAP with many bad chunks, with many chunks failing their CRC, with many corrupt records between
chunks (each a scan for the next chunk), with messages on many channel ids
that no Channel record defines; a rosbag2 folder whose metadata.yaml names 70k missing files, and one
whose metadata.yaml is a YAML alias bomb; an LCM type whose fingerprint fans out (each struct using the
next ten times), in an LCM eventlog read with ``--lcm-types`` and as the schema of an MCAP; a ROS 1
definition whose sequences of empty messages make the layout walk quadratic (one 23 KB message),
2000 messages of a million empty elements each, and 2000 channels sharing one schema of 500 definitions
(parsed once per channel, it took 38 s of CPU at 200 channels), as ROS 1 and as LCM-in-MCAP. Valid parts come from the formats' specifications
(mcap.dev/spec, the LCM type specification, wiki.ros.org/msg) assembled byte by byte, as hostile_corpus.py.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from hostile_corpus import mcap_channel, mcap_chunk, mcap_file, mcap_message, mcap_schema

#: CPU time [s] and peak resident memory [MB] one analysis of a hostile file may take. CPU time (the child's
#: own, user + system), not wall time: the tests share a machine, and other work there only slows the wall clock.
TIME_LIMIT = 10.0
MEMORY_LIMIT_MB = 500
#: Doubling the hostile count may multiply the time by at most this (2x, and slack for a shared machine).
SCALING_SLACK = 2.5

_CHILD = r"""
import json, resource, sys, time
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.analysis.signals import parse_mapping
a = json.loads(sys.argv[1])
opt = AnalyzeOptions(info=a["info"], fast=a["fast"], mapping=[parse_mapping(s) for s in a["signals"]],
                     lcm_types=a["lcm_types"])
times, walls = [], []
for _ in range(a["repeat"]):
    t0, w0 = time.process_time(), time.perf_counter()
    res = analyze_file(a["path"], opt)
    times.append(time.process_time() - t0)
    walls.append(time.perf_counter() - w0)
print(json.dumps({"times": times, "walls": walls, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "exit_code": res["exit_code"], "error": res.get("error", ""),
                  "warnings": res.get("warnings", []), "notes": res.get("notes", []),
                  "messages": res.get("summary", {}).get("messages", 0)}))
"""


def analyze_child(path, info=False, fast=True, signals=(), lcm_types=(), repeat=1) -> dict:
    """analyze_file in a fresh interpreter: its result, the analyses' CPU times and wall times [s], and the
    peak memory [MB]."""
    arg = json.dumps({"path": str(path), "info": info, "fast": fast, "signals": list(signals),
                      "lcm_types": [str(p) for p in lcm_types], "repeat": repeat})
    import quadpath

    env = dict(os.environ)
    src = str(Path(quadpath.__file__).resolve().parents[1])  # the quadpath this test imports (installed or not)
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-c", _CHILD, arg], capture_output=True, text=True, env=env,
                       timeout=30 * TIME_LIMIT * repeat, stdin=subprocess.DEVNULL)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


# ---- the shapes ----
def mcap_bad_chunks(n: int) -> bytes:
    """n chunks whose records length disagrees with the chunk, then a good message."""
    bad = mcap_chunk(b"\0" * 16)
    bad = bad[:9 + 28 + 4] + struct.pack("<Q", 99) + bad[9 + 28 + 4 + 8:]
    return mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"), bad * n,
                     mcap_message(1, 10**18, b"{}"))


def mcap_bad_crcs(n: int) -> bytes:
    """n uncompressed chunks of one message each, every CRC wrong, then a good chunk."""
    rec = mcap_message(1, 10**18, b"{}")
    bad = mcap_chunk(rec, crc=zlib.crc32(rec) ^ 1)
    return mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"), bad * n,
                     mcap_chunk(rec, records_crc_of=rec))


def mcap_corrupt_records(n: int) -> bytes:
    """n times a corrupt record (opcode 0x00) followed by a good one-message chunk, no summary: each damage
    is a scan for the next plausible chunk."""
    rec = mcap_message(1, 10**18, b"{}")
    unit = b"\0" * 9 + mcap_chunk(rec, records_crc_of=rec)
    return mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"), unit * n)


def mcap_unknown_channel_ids(n: int) -> bytes:
    """Messages on n channel ids (up to 65,535) that no Channel record defines, in chunks, then a good one."""
    recs = [mcap_message(1 + i % 65535, 10**18 + i, b"{}") for i in range(n)]
    chunks = [b"".join(recs[k:k + 1000]) for k in range(0, n, 1000)]
    good = mcap_message(0, 10**18, b"{}")
    return mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(0, 1, "/j", "json"),
                     *[mcap_chunk(c, records_crc_of=c) for c in chunks], good)


def ros2_missing_files(folder: Path, n: int, storage: bytes) -> Path:
    """A rosbag2 folder whose metadata.yaml names n files that are not there, and one that is."""
    folder.mkdir()
    (folder / "real.mcap").write_bytes(storage)
    names = "".join(f"  - m{i}.db3\n" for i in range(n))
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 4\n  storage_identifier: mcap\n"
                                          "  relative_file_paths:\n" + names + "  - real.mcap\n")
    return folder


def ros2_alias_bomb(folder: Path, levels: int = 9) -> Path:
    """metadata.yaml whose file list is a billion-laughs alias bomb (10^levels strings from < 1 KB)."""
    folder.mkdir()
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]")
    lines.append("rosbag2_bagfile_information:\n  relative_file_paths: [*a%d]" % (levels - 1))
    (folder / "metadata.yaml").write_text("\n".join(lines) + "\n")
    return folder


def lcm_fanout_source(levels: int = 8, width: int = 10) -> str:
    """LCM types t0..t{levels}: each holds ``width`` members of the next; the last only an empty array,
    so a message of it is its 8-byte fingerprint. Unmemoised, the fingerprint takes width^levels steps."""
    out = ["package fan;"]
    for k in range(levels):
        out.append(f"struct t{k} {{ " + " ".join(f"t{k + 1} m{i};" for i in range(width)) + " }")
    out.append(f"struct t{levels} {{ int8_t x[0]; }}")
    return "\n".join(out) + "\n"


def lcm_fingerprint(source: str, name: str) -> bytes:
    from quadpath.io.lcmtypes import LcmTypeRegistry

    reg = LcmTypeRegistry()
    reg.add_source(source)
    return next(t.fingerprint for t in reg.types() if t.name == name)


def lcm_fanout_eventlog(path: Path, source: str, n: int = 200) -> Path:
    import lcm

    fp = lcm_fingerprint(source, "fan.t0")
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i in range(n):
        log.write_event(1_700_000_000_000_000 + i * 10_000, "FAN", fp)
    log.close()
    return path


def lcm_fanout_mcap(source: str, n: int = 200) -> bytes:
    fp = lcm_fingerprint(source, "fan.t0")
    return mcap_file(mcap_schema(1, "fan.t0", "lcm", source.encode()), mcap_channel(1, 1, "FAN", "lcm"),
                     *[mcap_message(1, 10**18 + i * 10**7, fp) for i in range(n)])


#: A ROS 1 definition whose layout walk was quadratic: a sequence of items, each a sequence of empty
#: messages (its length one u32 per item), under a type name the fast decoders recognise.
ROS1_WALK_DEF = ("hostile/Item[] items\nstd_msgs/Header header\n"
                 "================================================================================\n"
                 "MSG: hostile/Item\nhostile/Empty[] empties\n"
                 "================================================================================\n"
                 "MSG: hostile/Empty\n# no fields\n")


def ros1_walk_mcap(items: int = 5500, empties: int | None = None, messages: int = 1) -> bytes:
    """``messages`` ROS 1 messages of ``items`` items with ``empties`` empty elements each (default: as many
    as the message has bytes, the most the old walk let through)."""
    size = 4 + 4 * items + 16
    m = size if empties is None else empties
    body = struct.pack("<I", items) + struct.pack("<I", m) * items + struct.pack("<III", 0, 1, 0) + struct.pack("<I", 0)
    recs = [mcap_schema(1, "nav_msgs/Odometry", "ros1msg", ROS1_WALK_DEF.encode()), mcap_channel(1, 1, "/walk", "ros1")]
    recs += [mcap_message(1, 10**18 + i * 10**7, body) for i in range(messages)]
    return mcap_file(*recs)


def mcap_many_channels_one_big_schema(channels: int = 2000, blocks: int = 500) -> bytes:
    """``channels`` channels of a recognised type name sharing one schema of ``blocks`` definitions: each
    channel's decoder needs the schema parsed, once per file, not once per channel."""
    sep = "=" * 80 + "\n"
    text = "std_msgs/Header header\nhostile/B0 b\n" + "".join(
        f"{sep}MSG: hostile/B{k}\nfloat64 x\n" + (f"hostile/B{k + 1} next\n" if k + 1 < min(blocks, 30) else "")
        for k in range(blocks))
    recs = [mcap_schema(1, "nav_msgs/Odometry", "ros1msg", text.encode())]
    recs += [mcap_channel(i, 1, f"/odom{i}", "ros1") for i in range(channels)]
    recs += [mcap_message(i, 10**18 + i, struct.pack("<III", i, 1, 0) + struct.pack("<I", 0) + b"\0" * 8 * 30)
             for i in range(channels)]
    return mcap_file(*recs)


def mcap_lcm_channels_one_big_schema(channels: int = 2000, pads: int = 900) -> bytes:
    """``channels`` LCM-in-MCAP channels of quadpath's vehicle_state_t sharing one schema, its source with
    ``pads`` further structs: registered and laid out once, not once per channel."""
    from quadpath.onboard import msgs

    big = msgs.type_source(msgs.vehicle_state_t) + "\n" + "\n".join(f"struct pad{k} {{ double x; }}"
                                                                    for k in range(pads))
    d = msgs.vehicle_state_t()
    d.position, d.velocity_body = [1.0, 2.0, 1.0], [0.5, 0.0, 0.0]
    return mcap_file(mcap_schema(1, "quadpath_msgs.vehicle_state_t", "lcm", big.encode()),
                     *[mcap_channel(i, 1, f"S{i}", "lcm") for i in range(channels)],
                     *[mcap_message(i, 10**18 + i * 10**6, d.encode()) for i in range(channels)])


def ros1_empty_sequences_mcap(messages: int = 2000, n: int = 1_000_000) -> bytes:
    """``messages`` messages each holding a sequence of ``n`` empty messages (4 bytes on the wire)."""
    text = "Empty[] empties\nfloat64 x\n================================================================================\nMSG: hostile/Empty\n# no fields\n"
    recs = [mcap_schema(1, "hostile/Seq", "ros1msg", text.encode()), mcap_channel(1, 1, "/seq", "ros1")]
    recs += [mcap_message(1, 10**18 + i * 10**7, struct.pack("<Id", n, float(i))) for i in range(messages)]
    return mcap_file(*recs)


# ---- the corpus ----
@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile_containers")
    files = {}

    def put(name, data):
        files[name] = d / name
        files[name].write_bytes(data)

    put("bad_chunks.mcap", mcap_bad_chunks(100_000))
    put("bad_crcs.mcap", mcap_bad_crcs(100_000))
    put("corrupt_records.mcap", mcap_corrupt_records(50_000))
    put("unknown_ids.mcap", mcap_unknown_channel_ids(65_535))
    put("fanout.mcap", lcm_fanout_mcap(lcm_fanout_source()))
    put("ros1_walk.mcap", ros1_walk_mcap())
    put("ros1_empties.mcap", ros1_empty_sequences_mcap())
    put("shared_schema.mcap", mcap_many_channels_one_big_schema())
    put("lcm_shared_schema.mcap", mcap_lcm_channels_one_big_schema())
    types = d / "types"
    types.mkdir()
    (types / "fan.lcm").write_text(lcm_fanout_source())
    files["fanout.lcm"] = lcm_fanout_eventlog(d / "fanout.lcm", lcm_fanout_source())
    files["missing_files"] = ros2_missing_files(d / "missing_files", 70_000, mcap_file(
        mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"), mcap_message(1, 10**18, b"{}")))
    files["alias_bomb"] = ros2_alias_bomb(d / "alias_bomb")
    files["_types"] = types
    return files


#: name -> (extra options, a substring that must be in the warnings/notes/error, messages read at least)
CASES = {
    "bad_chunks.mcap": ({}, "100000 damaged chunks skipped in all", 1),
    "bad_crcs.mcap": ({}, "100000 chunks skipped for a CRC mismatch in all", 1),
    "corrupt_records.mcap": ({}, "50000 corrupt records skipped to the next chunk in all", 50_000),
    "unknown_ids.mcap": ({}, "65535 undefined channel ids in all", 1),
    "fanout.mcap": ({"signals": ["vx=FAN:m0.m0.m0.m0.m0.m0.m0.m0.x"]}, "", 200),
    "fanout.lcm": ({"lcm_types": ["_types"], "signals": ["vx=FAN:m0.m0.m0.m0.m0.m0.m0.m0.x"]}, "", 200),
    "ros1_walk.mcap": ({}, "", 1),
    "ros1_walk.mcap+signal": ({"signals": ["vx=/walk:header.seq"]}, "", 1),
    "ros1_empties.mcap": ({"signals": ["vx=/seq:x"]}, "", 2000),
    "shared_schema.mcap": ({}, "", 2000),
    "lcm_shared_schema.mcap": ({}, "", 2000),
    "missing_files": ({}, "70000 files in all that are no regular file", 1),
    "alias_bomb": ({}, "alias", 0),
}


@pytest.mark.parametrize("mode", ["plain", "info", "no-fast"])
@pytest.mark.parametrize("name", list(CASES))
def test_each_hostile_container_is_analysed_in_seconds_and_bounded_memory(corpus, name, mode):
    extra, expect, min_messages = CASES[name]
    kw = dict(extra)
    if "lcm_types" in kw:
        kw["lcm_types"] = [corpus[t] for t in kw["lcm_types"]]
    r = analyze_child(corpus[name.split("+")[0]], info=mode == "info", fast=mode != "no-fast", **kw)
    assert r["times"][0] < TIME_LIMIT, (name, mode, r["times"], r["walls"])
    assert r["rss_mb"] < MEMORY_LIMIT_MB, (name, mode, r["rss_mb"])
    assert r["exit_code"] != 1, r["error"]  # never an internal error
    text = "\n".join(r["warnings"] + r["notes"] + [r["error"]])
    assert expect in text, text[-3000:]
    assert r["messages"] >= min_messages, r
    if name.startswith("ros1_") and "signals" in extra:  # decoded, not refused: the shapes are valid messages
        assert "failed to decode" not in text, text[-3000:]
    assert len(r["warnings"]) <= 110  # listed up to a cap, the rest counted


SCALING = {
    "bad_chunks": (mcap_bad_chunks, 40_000),
    "bad_crcs": (mcap_bad_crcs, 40_000),
    "corrupt_records": (mcap_corrupt_records, 20_000),
    "unknown_ids": (mcap_unknown_channel_ids, 30_000),
}


@pytest.mark.parametrize("name", list(SCALING))
def test_doubling_the_hostile_count_at_most_doubles_the_time(tmp_path, name):
    make, n = SCALING[name]
    times = []
    for k in (n, 2 * n):
        f = tmp_path / f"{name}_{k}.mcap"
        f.write_bytes(make(k))
        r = analyze_child(f, repeat=3)
        times.append(sorted(r["times"])[1])  # the median of three
    assert times[1] <= SCALING_SLACK * times[0], (name, times)


def test_metadata_naming_missing_files_scales_linearly(tmp_path):
    storage = mcap_file(mcap_schema(1, "s", "jsonschema", b"{}"), mcap_channel(1, 1, "/j", "json"),
                        mcap_message(1, 10**18, b"{}"))
    times = []
    for n in (30_000, 60_000):
        r = analyze_child(ros2_missing_files(tmp_path / f"bag{n}", n, storage), repeat=3)
        times.append(sorted(r["times"])[1])
    assert times[1] <= SCALING_SLACK * times[0], times


def test_ros1_layout_walk_scales_with_the_message_not_its_square(tmp_path):
    times = []
    for items in (3000, 6000):
        f = tmp_path / f"walk{items}.mcap"
        f.write_bytes(ros1_walk_mcap(items, messages=20))
        r = analyze_child(f, fast=False, repeat=3)
        times.append(sorted(r["times"])[1])
    assert times[1] <= SCALING_SLACK * times[0], times


def test_fanout_fingerprint_is_lcm_gens_and_costs_one_step_per_struct():
    """The memoised hash equals a plain port of lcm-gen's _get_hash_recursive on a small fan-out and on
    recursive types, and a fan-out of 10^8 paths is computed at once."""
    import time

    from quadpath.io.lcmtypes import LcmTypeRegistry, _M64, base_hash

    def reference(reg, s, parents):  # lcm-gen's recursion, no memo
        if s.full_name in parents:
            return 0
        h = base_hash(s)
        for m in s.members:
            if not m.primitive:
                h = (h + reference(reg, reg.struct_named(m.type), parents + [s.full_name])) & _M64
        return (((h << 1) & _M64) + (h >> 63)) & _M64

    sources = [lcm_fanout_source(3, 3),
               "package r; struct a { int32_t n; b kids[n]; } struct b { int32_t n; a up[n]; c leaf; } "
               "struct c { int32_t n; a back[n]; double x; }"]
    for src in sources:
        reg = LcmTypeRegistry()
        reg.add_source(src)
        assert len(reg) == len(src.split("struct")) - 1
        for t in reg.types():
            assert t.fingerprint == struct.pack(">Q", reference(reg, t.struct, [])), t.name
    t0 = time.perf_counter()
    reg = LcmTypeRegistry()
    reg.add_source(lcm_fanout_source(8, 10))
    assert len(reg) == 9 and time.perf_counter() - t0 < 1.0
