"""Log readers chosen by file content: MCAP, ROS 1 bag, ROS 2 bag (folder, .db3, .mcap), LCM eventlog.

Every reader has the same shape (like ``mcap``'s): :func:`open_log` picks it from the file's first
bytes (or a folder's structure), ``messages()`` yields ``(channel, log_time_ns, data)`` lazily in file
order, ``channels`` describes what was seen, ``warnings`` collects what went wrong without aborting.
A truncated or corrupt file is read as far as it is readable; the rest is a warning, not an error.
Decoding is separate (:mod:`quadpath.analysis.decoders`), per channel, so one bad schema never
stops the others.
"""
from __future__ import annotations

import os
import struct
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UnknownFormatError, UnreadableLogError

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
LCM_SYNC = struct.pack(">I", 0xEDA1DA01)

FORMATS = ("mcap", "ros1", "ros2-folder", "ros2-db3", "lcm")


@dataclass
class Channel:
    """One stream of messages of one type (an MCAP channel, a bag topic, an LCM channel)."""

    topic: str
    type_name: str = ""  #: message type as the log names it ("" when unknown, e.g. LCM without types)
    encoding: str = ""  #: message encoding: cdr, ros1, json, protobuf, lcm, ...
    schema_encoding: str = ""
    schema_data: bytes = b""
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    key: object = None  #: reader-specific identity
    source: object = None  #: the LogFile that read it (decoders may need its reader)

    def seen(self, t_ns: int) -> None:
        self.count += 1
        if self.first_ns is None or t_ns < self.first_ns:
            self.first_ns = t_ns
        if self.last_ns is None or t_ns > self.last_ns:
            self.last_ns = t_ns

    @property
    def rate_hz(self) -> float:
        if self.count < 2 or self.first_ns is None or self.last_ns == self.first_ns:
            return 0.0
        return (self.count - 1) / ((self.last_ns - self.first_ns) * 1e-9)


@dataclass
class LogFile:
    """Base of the readers. Iterate ``messages()`` once; ``channels`` fills in as it goes."""

    path: Path
    format: str = ""
    profile: str = ""
    channels: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    bytes_read: int = 0  #: progress for the progress bar
    size: int = 0
    #: channel key -> [times, datas, collector, batch]: messages of these channels are appended there by
    #: the reader itself instead of being yielded (the vectorised decoders' hot path); collector.flush()
    #: is called when a batch is full.
    sinks: dict = field(default_factory=dict)
    message_total: int = 0  #: every message read, sunk or yielded
    progress: object = None  #: callable(bytes_read, size), called every 1024 messages

    def messages(self) -> Iterator[tuple[Channel, int, bytes]]:  # pragma: no cover - abstract
        raise NotImplementedError

    def warn(self, text: str) -> None:
        self.warnings.append(text)


def detect_format(path: str | os.PathLike) -> str:
    """The log format of ``path`` from its content: one of :data:`FORMATS`.

    Raises UnreadableLogError (missing, empty, unreadable) or UnknownFormatError (not a log).
    """
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").is_file() or any(p.glob("*.db3")) or any(p.glob("*.mcap")):
            return "ros2-folder"
        raise UnknownFormatError(f"{p}: a folder without metadata.yaml, .db3 or .mcap files is not a ROS 2 bag")
    if not p.exists():
        raise UnreadableLogError(f"{p}: no such file")
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise UnreadableLogError(f"{p}: cannot read: {e.strerror or e}") from e
    if not head:
        raise UnreadableLogError(f"{p}: empty file (0 bytes), nothing to analyze")
    if head.startswith(MCAP_MAGIC[:5]):
        return "mcap"
    if head.startswith(ROSBAG1_MAGIC[:12]):
        return "ros1"
    if head.startswith(SQLITE_MAGIC):
        return "ros2-db3"
    if head.startswith(LCM_SYNC):
        return "lcm"
    raise UnknownFormatError(
        f"{p}: not a log this tool reads (first bytes {head[:8]!r}); expected MCAP, ROS 1 bag, "
        "ROS 2 bag (.db3 / folder) or LCM eventlog")


_EXPECTED_EXT = {".mcap": "mcap", ".bag": "ros1", ".db3": "ros2-db3", ".lcmlog": "lcm", ".lcm": "lcm"}


def open_log(path: str | os.PathLike) -> LogFile:
    """Open a log, choosing the reader by content. Notes an extension that disagrees with the content."""
    p = Path(path)
    fmt = detect_format(p)
    ext = p.suffix.lower()
    if not p.is_dir() and ext in _EXPECTED_EXT and _EXPECTED_EXT[ext] != fmt:
        note = f"extension {ext} but the content is {fmt}: read as {fmt}"
    else:
        note = None
    if fmt == "mcap":
        log: LogFile = McapLog(p)
    elif fmt == "ros1":
        log = RosbagsLog(p, "ros1")
    elif fmt == "ros2-db3":
        log = RosbagsLog(p, "ros2-db3")
    elif fmt == "ros2-folder":
        log = Ros2FolderLog(p)
    else:
        log = LcmLog(p)
    if note:
        log.notes.append(note)
    return log


# ---------------------------------------------------------------------------------------------
class McapLog(LogFile):
    """MCAP read linearly with ``mcap``'s StreamReader: streams chunk by chunk, survives truncation."""

    def __init__(self, path: Path):
        super().__init__(path=path, format="mcap", size=path.stat().st_size)

    def messages(self):
        from mcap.records import Channel as McapChannel
        from mcap.records import Header, Message, Schema
        from mcap.stream_reader import StreamReader

        schemas: dict[int, Schema] = {}
        channels = self.channels
        sinks = self.sinks
        n = 0
        with open(self.path, "rb") as f:
            reader = StreamReader(f, skip_magic=False, validate_crcs=True,
                                  record_size_limit=max(self.size, 1024))
            try:
                for record in reader.records:
                    if type(record) is Message:
                        ch = channels.get(record.channel_id)
                        if ch is None:
                            self.warn(f"message on unknown channel id {record.channel_id} skipped")
                            continue
                        t = record.log_time
                        ch.count += 1
                        if ch.first_ns is None or t < ch.first_ns:
                            ch.first_ns = t
                        if ch.last_ns is None or t > ch.last_ns:
                            ch.last_ns = t
                        n += 1
                        if n & 1023 == 0:
                            self.bytes_read = f.tell()
                            self.message_total = n
                            if self.progress is not None:
                                self.progress(self.bytes_read, self.size)
                        sink = sinks.get(ch.key)
                        if sink is not None:
                            sink[0].append(t)
                            sink[1].append(record.data)
                            if len(sink[1]) >= sink[3]:
                                sink[2].flush()
                            continue
                        yield ch, t, record.data
                    elif isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, McapChannel):
                        if record.id not in self.channels:
                            s = schemas.get(record.schema_id)
                            ch = Channel(topic=record.topic, type_name=s.name if s else "",
                                         encoding=record.message_encoding,
                                         schema_encoding=s.encoding if s else "",
                                         schema_data=bytes(s.data) if s else b"", key=record.id)
                            fp = (record.metadata or {}).get("lcm_fingerprint")
                            if s is None and record.message_encoding == "lcm" and fp:
                                # quadpath-record's channel of a type it did not know: only the fingerprint
                                try:
                                    ch.schema_encoding, ch.schema_data = "lcm-fingerprint", bytes.fromhex(fp)
                                except ValueError:
                                    pass
                            self.channels[record.id] = ch
                    elif isinstance(record, Header):
                        self.profile = record.profile
            except Exception as e:  # truncated or corrupt: keep what was read
                self.warn(f"file truncated or corrupt after {n} messages "
                          f"(near byte {f.tell()} of {self.size}): {type(e).__name__}: {e}")
            self.bytes_read = self.size
            self.message_total = n


class RosbagsLog(LogFile):
    """ROS 1 .bag or ROS 2 .db3/.mcap storage file through ``rosbags``' AnyReader."""

    def __init__(self, path: Path, fmt: str):
        super().__init__(path=path, format=fmt, size=_size(path))
        self.reader = None

    def messages(self):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        # rosbags picks its reader by extension: give a misnamed file the right one through a symlink
        # in a temporary folder (the input itself is never touched).
        want = ".bag" if self.format == "ros1" else ".db3"
        tmp = None
        target = Path(self.path)
        if target.suffix.lower() != want:
            tmp = tempfile.TemporaryDirectory(prefix="quadpath-bag-")
            target = Path(tmp.name) / ("log" + want)
            target.symlink_to(Path(self.path).resolve())
        try:
            reader = AnyReader([target], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except Exception as e:
            if tmp is not None:
                tmp.cleanup()
            if self.format == "ros1":  # no index (truncated, unfinished recording): scan the records
                self.warn(f"rosbags cannot open it ({type(e).__name__}: {_first_line(e)}); "
                          "scanned record by record instead (index missing or damaged)")
                yield from _scan_ros1(self)
                return
            raise UnreadableLogError(f"{self.path}: rosbags cannot open this {self.format} file: "
                                     f"{type(e).__name__}: {_first_line(e)}") from e
        self.reader = reader
        encoding = "ros1" if self.format == "ros1" else "cdr"
        # One ROS 1 topic may span several connections (one per publisher): group by topic.
        for c in reader.connections:
            if c.topic not in self.channels:
                self.channels[c.topic] = Channel(topic=c.topic, type_name=c.msgtype, encoding=encoding,
                                                 schema_encoding="rosbags", key=c.topic, source=self)
        n = 0
        try:
            sinks = self.sinks
            channels = self.channels
            for conn, t, raw in reader.messages():
                ch = channels[conn.topic]
                ch.count += 1
                if ch.first_ns is None or t < ch.first_ns:
                    ch.first_ns = t
                if ch.last_ns is None or t > ch.last_ns:
                    ch.last_ns = t
                n += 1
                if n & 1023 == 0:
                    self.message_total = n
                    if self.count_total:
                        self.bytes_read = int(self.size * n / self.count_total)
                    if self.progress is not None:
                        self.progress(self.bytes_read, self.size)
                sink = sinks.get(ch.key)
                if sink is not None:
                    sink[0].append(t)
                    sink[1].append(raw)
                    if len(sink[1]) >= sink[3]:
                        sink[2].flush()
                    continue
                yield ch, t, raw
        except Exception as e:
            self.warn(f"read stopped after {n} messages: {type(e).__name__}: {e}")
        finally:
            self.bytes_read = self.size
            self.message_total = n
            reader.close()
            if tmp is not None:
                tmp.cleanup()

    @property
    def count_total(self) -> int:
        return getattr(self.reader, "message_count", 0) or 0


class Ros2FolderLog(LogFile):
    """A rosbag2 folder: its storage files are read one by one (MCAP directly, .db3 via rosbags).

    Opening the folder itself with rosbags can yield nothing when metadata.yaml's QoS disagrees with
    the storage file (log-formats.md), so the storage files are the source of truth.
    """

    def __init__(self, path: Path):
        super().__init__(path=path, format="ros2-folder", size=_size(path))
        files = []
        meta = path / "metadata.yaml"
        if meta.is_file():
            try:
                info = _load_yaml(meta.read_text()).get("rosbag2_bagfile_information", {})
                files = [path / f for f in info.get("relative_file_paths", [])]
                if any(not f.exists() for f in files):
                    missing = [str(f.name) for f in files if not f.exists()]
                    self.notes.append(f"metadata.yaml lists missing storage files {missing}")
                    files = [f for f in files if f.exists()]
            except Exception as e:  # a broken metadata.yaml: fall back to the files present
                self.notes.append(f"metadata.yaml unreadable ({type(e).__name__}); using the storage files present")
        if not files:
            files = sorted(list(path.glob("*.mcap")) + list(path.glob("*.db3")))
        if not files:
            raise UnreadableLogError(f"{path}: ROS 2 bag folder without storage files (.mcap/.db3)")
        self.files = files

    def messages(self):
        for f in self.files:
            try:
                sub = open_log(f)
            except Exception as e:
                self.warn(f"{f.name}: skipped: {e}")
                continue
            sub.channels = self.channels  # merge channels across storage files by key
            sub.sinks = self.sinks
            sub.progress = self.progress
            before = self.message_total
            try:
                yield from sub.messages()
            except UnreadableLogError as e:
                self.warn(str(e))
            self.message_total = before + sub.message_total
            self.profile = sub.profile or self.profile
            self.warnings.extend(f"{f.name}: {w}" for w in sub.warnings)
            self.notes.extend(f"{f.name}: {n}" for n in sub.notes)


class LcmLog(LogFile):
    """LCM eventlog through ``lcm.EventLog``. Channels are keyed by (channel, fingerprint)."""

    def __init__(self, path: Path):
        super().__init__(path=path, format="lcm", size=_size(path))

    def messages(self):
        import lcm

        try:
            log = lcm.EventLog(str(self.path), "r")
        except Exception as e:
            raise UnreadableLogError(f"{self.path}: lcm cannot open this eventlog: {e}") from e
        n = 0
        end = 0
        read = log.c_eventlog.read_next_event  # the C reader: tuples, no Event objects
        sinks = self.sinks
        last: dict[str, tuple[bytes, Channel]] = {}  # channel name -> (fingerprint, Channel) of its last event
        try:
            while True:
                try:
                    ev = read()
                except Exception as e:
                    self.warn(f"file truncated or corrupt after {n} events: {type(e).__name__}: {e}")
                    break
                if not ev:
                    break
                _, utime, name, data = ev
                # on-disk size of an event: sync, event number, timestamp, two lengths, channel, data
                end += 28 + len(name) + len(data)
                hit = last.get(name)
                if hit is not None and data.startswith(hit[0]):
                    ch = hit[1]
                else:
                    fp = bytes(data[:8])
                    key = (name, fp)
                    ch = self.channels.get(key)
                    if ch is None:
                        ch = self.channels[key] = Channel(topic=name, encoding="lcm", key=key,
                                                          schema_encoding="lcm-fingerprint", schema_data=fp)
                    last[name] = (fp, ch)
                t = utime * 1000
                ch.count += 1
                if ch.first_ns is None or t < ch.first_ns:
                    ch.first_ns = t
                if ch.last_ns is None or t > ch.last_ns:
                    ch.last_ns = t
                n += 1
                if n & 1023 == 0:
                    self.bytes_read = end
                    self.message_total = n
                    if self.progress is not None:
                        self.progress(end, self.size)
                sink = sinks.get(ch.key)
                if sink is not None:
                    sink[0].append(t)
                    sink[1].append(data)
                    if len(sink[1]) >= sink[3]:
                        sink[2].flush()
                    continue
                yield ch, t, data
        finally:
            self.bytes_read = self.size
            self.message_total = n
            log.close()
        tail = self.size - end
        if tail > 0 and not self.warnings:
            self.warn(f"file truncated or corrupt: {tail} bytes after the last complete event "
                      f"(byte {end} of {self.size}) could not be read")


def _load_yaml(text: str) -> dict:
    try:
        import yaml

        return yaml.safe_load(text) or {}
    except ImportError:  # rosbags itself depends on ruamel.yaml
        from ruamel.yaml import YAML

        return YAML(typ="safe").load(text) or {}


def _ros1_header(buf: bytes) -> dict:
    fields, pos = {}, 0
    while pos + 4 <= len(buf):
        (n,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        if n > len(buf) - pos:
            raise ValueError("header field longer than its header")
        name, _, value = buf[pos:pos + n].partition(b"=")
        fields[name.decode("latin-1")] = value
        pos += n
    return fields


def _ros1_records(data: bytes, pos: int):
    """(header fields, payload, end offset) of consecutive ROS 1 bag records from ``pos``."""
    while pos + 4 <= len(data):
        (hl,) = struct.unpack_from("<I", data, pos)
        if pos + 4 + hl + 4 > len(data):
            raise EOFError(f"record header at byte {pos} runs past the end")
        header = _ros1_header(data[pos + 4:pos + 4 + hl])
        (dl,) = struct.unpack_from("<I", data, pos + 4 + hl)
        start = pos + 8 + hl
        if start + dl > len(data):
            if header.get("op") == b"\x05" and header.get("compression") == b"none":
                yield header, data[start:], len(data)  # an uncompressed chunk cut short: read what is there
            raise EOFError(f"record at byte {pos} runs past the end")
        yield header, data[start:start + dl], start + dl
        pos = start + dl


def _scan_ros1(log: RosbagsLog):
    """Linear scan of a ROS 1 bag (format 2.0) without its index: connection and message records,
    inside chunks (none / bz2 / lz4) or at top level, up to the first unreadable byte."""
    data = Path(log.path).read_bytes() if log.size < (1 << 31) else b""
    conns: dict[int, Channel] = {}
    n = 0
    pos = len(ROSBAG1_MAGIC)

    def handle(header, payload):
        nonlocal n
        op = header.get("op", b"\x00")[0]
        if op == 7:  # connection
            cid = struct.unpack("<I", header["conn"])[0]
            if cid not in conns:
                ch_hdr = _ros1_header(payload)
                topic = header.get("topic", b"").decode("utf-8", "replace")
                ch = log.channels.get(topic)
                if ch is None:
                    ch = log.channels[topic] = Channel(
                        topic=topic, type_name=ch_hdr.get("type", b"").decode("utf-8", "replace"),
                        encoding="ros1", schema_encoding="ros1msg",
                        schema_data=ch_hdr.get("message_definition", b""), key=topic, source=log)
                conns[cid] = ch
        elif op == 2:  # message data
            cid = struct.unpack("<I", header["conn"])[0]
            ch = conns.get(cid)
            if ch is None:
                return None
            sec, nsec = struct.unpack("<II", header["time"])
            t = sec * 1_000_000_000 + nsec
            ch.seen(t)
            n += 1
            return ch, t, payload
        return None

    try:
        for header, payload, end in _ros1_records(data, pos):
            log.bytes_read = end
            op = header.get("op", b"\x00")[0]
            if op == 5:  # chunk
                comp = header.get("compression", b"none").decode()
                if comp == "bz2":
                    import bz2

                    inner = bz2.decompress(payload)
                elif comp == "lz4":
                    import lz4.frame

                    inner = lz4.frame.decompress(payload)
                elif comp == "none":
                    inner = payload
                else:
                    raise ValueError(f"unknown chunk compression {comp!r}")
                try:
                    for h2, p2, _ in _ros1_records(inner, 0):
                        m = handle(h2, p2)
                        if m is not None:
                            yield m
                except EOFError:
                    if len(inner) == int(struct.unpack("<I", header.get("size", b"\0\0\0\0"))[0]):
                        raise
                    raise EOFError(f"chunk cut short after {n} messages") from None
            else:
                m = handle(header, payload)
                if m is not None:
                    yield m
    except Exception as e:
        log.warn(f"file truncated or corrupt after {n} messages (near byte {log.bytes_read} of {log.size}): "
                 f"{type(e).__name__}: {e}")
    log.bytes_read = log.size


def _first_line(e: Exception) -> str:
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


def _size(path: Path) -> int:
    if path.is_dir():
        return sum(f.stat().st_size for f in path.iterdir() if f.is_file())
    return path.stat().st_size
