"""A hostile corpus, generated: files crafted to hurt a log reader (issue 8).

Each maker writes its file(s) into a folder and returns a Case: the command-line arguments of
quadpath-analyze, what the run must show, and the inputs whose bytes must not change. Valid parts are
written by the real writers (mcap, lcm.EventLog, rosbags via quadpath.io.writers); the damage is done
byte by byte here. MCAP and ROS 1 records that no writer would make are assembled from the formats'
specifications (mcap.dev/spec, wiki.ros.org/Bags/Format/2.0).
"""
from __future__ import annotations

import bz2
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"
GiB = 1 << 30


@dataclass
class Case:
    name: str
    args: list  #: quadpath-analyze arguments (files first)
    inputs: list  #: paths whose content must stay unchanged
    codes: tuple = (0, 3, 4, 5)  #: allowed exit codes
    expect: list = field(default_factory=list)  #: substrings of the JSON output / stderr that must appear
    forbid: list = field(default_factory=list)  #: substrings that must not appear
    marker: Path | None = None  #: a file crafted content would create if it ran


# ---- MCAP records from the spec ----
def _rec(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _s(x: str) -> bytes:
    b = x.encode()
    return struct.pack("<I", len(b)) + b


def mcap_schema(sid: int, name: str, enc: str, data: bytes) -> bytes:
    return _rec(3, struct.pack("<H", sid) + _s(name) + _s(enc) + struct.pack("<I", len(data)) + data)


def mcap_channel(cid: int, sid: int, topic: str, enc: str) -> bytes:
    return _rec(4, struct.pack("<HH", cid, sid) + _s(topic) + _s(enc) + struct.pack("<I", 0))


def mcap_message(cid: int, t: int, data: bytes) -> bytes:
    return _rec(5, struct.pack("<HIQQ", cid, 0, t, t) + data)


def mcap_chunk(payload: bytes, compression: str = "", declared: int | None = None, crc: int | None = None,
               records_crc_of: bytes | None = None) -> bytes:
    crc = zlib.crc32(records_crc_of) if crc is None and records_crc_of is not None else (crc or 0)
    body = (struct.pack("<QQQI", 0, 0, len(payload) if declared is None else declared, crc) + _s(compression)
            + struct.pack("<Q", len(payload)) + payload)
    return _rec(6, body)


def mcap_file(*records: bytes) -> bytes:
    head = _rec(1, _s("") + _s("hostile"))
    return MCAP_MAGIC + head + b"".join(records) + _rec(15, struct.pack("<I", 0)) \
        + _rec(2, struct.pack("<QQI", 0, 0, 0)) + MCAP_MAGIC


def zstd_frames(zero_bytes: int, copies: int) -> bytes:
    """``copies`` zstd frames each inflating to ``zero_bytes`` zero bytes (few KB in all)."""
    import zstandard

    frame = zstandard.ZstdCompressor(level=3).compress(b"\0" * zero_bytes)
    return frame * copies


# ---- ROS 1 records from the spec ----
def ros1_record(fields: dict, data: bytes) -> bytes:
    hdr = b"".join(struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v for k, v in fields.items())
    return struct.pack("<I", len(hdr)) + hdr + struct.pack("<I", len(data)) + data


def ros1_bag(*records: bytes) -> bytes:
    """An unindexed bag (index_pos 0: a recording never closed), so it is scanned record by record."""
    header = ros1_record({"op": b"\x03", "index_pos": struct.pack("<Q", 0), "conn_count": struct.pack("<I", 1),
                          "chunk_count": struct.pack("<I", 1)}, b" " * 16)
    return b"#ROSBAG V2.0\n" + header + b"".join(records)


def ros1_conn(cid: int = 0, topic: str = "/odom", msgtype: str = "std_msgs/Float64",
              msgdef: str = "float64 data\n") -> bytes:
    info = {"topic": topic.encode(), "type": msgtype.encode(), "md5sum": b"0" * 32,
            "message_definition": msgdef.encode()}
    data = b"".join(struct.pack("<I", len(k) + 1 + len(v)) + k.encode() + b"=" + v for k, v in info.items())
    return ros1_record({"op": b"\x07", "conn": struct.pack("<I", cid), "topic": topic.encode()}, data)


def ros1_chunk(compression: str, payload: bytes, declared: int) -> bytes:
    return ros1_record({"op": b"\x05", "compression": compression.encode(), "size": struct.pack("<I", declared)},
                       payload)


# ---- the LCM schema with code in its comments ----
def hostile_lcm_source(marker: Path, real_source: str) -> str:
    """quadpath's vehicle_state_t with doc comments that close lcm-gen's docstring and run code."""
    payload = (f'/// """\n/// import pathlib; pathlib.Path({str(marker)!r}).write_text("code ran")\n'
               f'/// """\n/** "*/ /* """; __import__("pathlib").Path({str(marker)!r}).touch() # */\n')
    return real_source.replace("struct vehicle_state_t", payload + "struct vehicle_state_t", 1)


def bz2_zeros(n: int) -> bytes:
    return bz2.compress(b"\0" * n, 9)


# ---- PX4 ULog records from the format's documentation (docs.px4.io, "ULog File Format") ----
ULOG_HEADER = b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0)


def ulog_rec(typ: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), typ[0]) + body


def ulog_format(text: str) -> bytes:
    return ulog_rec(b"F", text.encode())


def ulog_add(msg_id: int, name: str, multi: int = 0) -> bytes:
    return ulog_rec(b"A", struct.pack("<BH", multi, msg_id) + name.encode())


def ulog_data(msg_id: int, payload: bytes) -> bytes:
    return ulog_rec(b"D", struct.pack("<H", msg_id) + payload)


def ulog_hostile_formats() -> bytes:
    """A type that contains itself, two that contain each other, an array of 2^31 floats, an array of a
    nested type multiplying past 64 KiB, and a good topic after them."""
    good = ulog_format("good:uint64_t timestamp;float x;")
    return (ULOG_HEADER + ulog_format("loop:uint64_t timestamp;loop inner;") + ulog_add(0, "loop")
            + ulog_format("a:uint64_t timestamp;b inner;") + ulog_format("b:a inner;") + ulog_add(1, "a")
            + ulog_format("huge:uint64_t timestamp;float[2147483647] x;") + ulog_add(2, "huge")
            + ulog_format("cell:float[1000] v;") + ulog_format("grid:uint64_t timestamp;cell[1000] c;")
            + ulog_add(3, "grid") + good + ulog_add(4, "good")
            + b"".join(ulog_data(4, struct.pack("<Qf", 1000 * i, float(i))) for i in range(100)))


def ulog_garbage_between_records() -> bytes:
    """Good data, 64 KiB of random bytes (no sync record), good data again, then a record cut short."""
    import random

    rnd = random.Random(3)
    junk = bytes(rnd.getrandbits(8) for _ in range(1 << 16))
    good = ulog_format("good:uint64_t timestamp;float x;") + ulog_add(0, "good")
    first = b"".join(ulog_data(0, struct.pack("<Qf", 1000 * i, float(i))) for i in range(200))
    second = b"".join(ulog_data(0, struct.pack("<Qf", 1000 * i, float(i))) for i in range(200, 400))
    return ULOG_HEADER + good + first + junk + second + struct.pack("<HB", 60000, ord("D")) + b"\0" * 100


# ---- ArduPilot DataFlash ----
def dataflash_damage_train(n: int = 200_000) -> bytes:
    """A valid FMT then n bytes that are message headers of an unknown type: pymavlink steps over damage by
    recursing once per bad message."""
    fmt = b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", 128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")
    return fmt + b"\xa3\x95\x81" * (n // 3)


def csv_with_a_huge_line(rows: int = 100) -> bytes:
    head = b"time,x,y,z\n" + b"".join(f"{i * 0.1:.1f},{i * 0.1:.1f},0,1\n".encode() for i in range(rows))
    return head + b"1," + b"9" * (8 << 20) + b",0,1\n" + f"{rows * 0.1:.1f},0,0,1\n".encode()
