"""ROS 1 bags (format 2.0), read by quadpath's own bounded reader (the format: wiki.ros.org/Bags/Format/2.0).

With the bag's index (connection and chunk-info records after ``index_pos``) only the chunks that hold a
routed connection are read and decompressed ("decompress only what is decoded"); the others are counted
from the index. Chunks are read in start-time order and each chunk's messages in time order, so an
out-of-order bag comes out in time. Without a usable index (a recording cut short) the file is scanned
record by record up to the first unreadable byte. Every length is checked against the file and the
limits; bz2 and lz4 chunks are inflated as a stream that stops at the smaller of the chunk's declared
size and ``limits.chunk_bytes``.
"""
from __future__ import annotations

import struct

from ..errors import LimitExceeded, UnreadableLogError
from .base import Channel, LogReader, register_reader
from .files import open_regular
from .limits import decompress
from .rosmsg import normalize_ros_type

MAGIC = b"#ROSBAG V2.0\n"
OP_MSG, OP_BAG_HEADER, OP_INDEX, OP_CHUNK, OP_CHUNK_INFO, OP_CONNECTION = 2, 3, 4, 5, 6, 7
_U32 = struct.Struct("<I")
#: Limits that end the read of the file (the others skip one part of it).
FILE_WIDE = ("total_bytes", "records")
#: Lost chunks listed one by one; further ones are only counted.
MAX_DAMAGE_WARNINGS = 20


class _Corrupt(Exception):
    pass


def header_fields(buf, start: int = 0, end: int | None = None) -> dict[str, bytes]:
    """The ``name=value`` fields of a ROS 1 record header (or connection header)."""
    end = len(buf) if end is None else end
    fields, pos = {}, start
    while pos + 4 <= end:
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
        if n > end - pos:
            raise _Corrupt("header field longer than its header")
        name, _, value = bytes(buf[pos:pos + n]).partition(b"=")
        fields[name.decode("latin-1")] = value
        pos += n
    if pos != end:
        raise _Corrupt("stray bytes at the end of a header")
    return fields


def _u32(fields: dict, name: str) -> int:
    v = fields.get(name, b"")
    if len(v) != 4:
        raise _Corrupt(f"header field {name!r} missing or not 4 bytes")
    return _U32.unpack(v)[0]


def _u64(fields: dict, name: str) -> int:
    v = fields.get(name, b"")
    if len(v) != 8:
        raise _Corrupt(f"header field {name!r} missing or not 8 bytes")
    return struct.unpack("<Q", v)[0]


def _time(fields: dict) -> int:
    v = fields.get("time", b"")
    if len(v) != 8:
        raise _Corrupt("message time missing")
    sec, nsec = struct.unpack("<II", v)
    return sec * 1_000_000_000 + nsec


@register_reader
class Ros1Reader(LogReader):
    """A ROS 1 ``.bag``. One topic may span several connections (one per publisher): grouped by topic.

    Its zero (:attr:`start_ns`) is the bag's start as ``rosbag info`` and rosbags' ``Reader.start_time``
    give it: the earliest ``start_time`` of the index's chunk-info records, in the bag's record time (the
    time each message was recorded). Without a usable index (a bag never closed, which rosbags refuses),
    the earliest record time of the messages read. The analyzer may time a message by its
    ``header.stamp``: a live recording puts the same ROS (Unix-epoch) clock in both, a simulated one
    (``/use_sim_time``) puts the sim clock in both, so the zero is in the stamps' clock too.
    """

    format = "ros1"
    extensions = (".bag",)

    magic = MAGIC[:12]

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self._conns: dict[int, Channel] = {}
        self._chunks: list[tuple[int, int, int, dict]] = []  # (start time, end time, offset, {conn: count})
        self._indexed = False
        self.chunks_skipped = 0  #: chunks lost to damage or a limit (counted; the first few are listed)
        self.connections_skipped = 0  #: connections over the limit ``channels`` (skipped, counted)
        self._skipped_conns: set[int] = set()
        with open_regular(self.path, "log") as f:
            try:
                self._read_index(f)
            except (_Corrupt, LimitExceeded, struct.error) as e:
                self._conns.clear()
                self._chunks.clear()
                self.channels.clear()
                self.warn(f"index unreadable ({e}); scanned record by record instead (index missing or damaged)")

    # ---- records ----
    def _record(self, f, pos: int, data_limit: int, limit_name: str, partial_chunk: bool = False):
        """(header fields, data, end offset) of the record at ``pos``; _Corrupt when it does not fit (with
        ``partial_chunk``, an uncompressed chunk cut short by the end of the file is returned as far as it
        goes, with end offset None)."""
        f.seek(pos)
        raw = f.read(4)
        if len(raw) < 4:
            raise EOFError
        (hl,) = _U32.unpack(raw)
        if hl > self.limits.schema_bytes or pos + 4 + hl + 4 > self.size:
            raise _Corrupt(f"record header at byte {pos} of {hl} bytes does not fit")
        hdr = f.read(hl)
        fields = header_fields(hdr)
        (dl,) = _U32.unpack(f.read(4))
        end = pos + 8 + hl + dl
        if end > self.size:
            if partial_chunk and fields.get("op") == bytes([OP_CHUNK]) and fields.get("compression") == b"none":
                return fields, f.read(min(dl, data_limit)), None
            raise _Corrupt(f"record at byte {pos} runs past the end of the file")
        if dl > data_limit:
            f.seek(end)
            raise LimitExceeded(limit_name, dl, data_limit, f"record at byte {pos} skipped: it holds")
        return fields, f.read(dl), end

    def _connection(self, fields: dict, data) -> None:
        cid = _u32(fields, "conn")
        if cid in self._conns:
            return
        if len(self._conns) >= self.limits.channels:  # over the limit: skipped and counted, the rest reads on
            if cid in self._skipped_conns:
                return
            self._skipped_conns.add(cid)
            self.connections_skipped += 1
            self.warn(f"connections over the limit channels={self.limits.channels} skipped, their messages not "
                      "read (raise it with --limit channels=N)")
            return
        info = header_fields(data)
        topic = fields.get("topic", info.get("topic", b"")).decode("utf-8", "replace")
        type_name = normalize_ros_type(info.get("type", b"").decode("utf-8", "replace"), msg=True)
        ch = self.channels.get(topic)
        if ch is None:
            msgdef = info.get("message_definition", b"")
            self.budget.keep_schema(len(msgdef), f"connection {topic[:100]!r}")
            ch = self.add_channel(topic, Channel(topic=topic, type_name=type_name, encoding="ros1",
                                                 schema_encoding="ros1msg", schema_data=msgdef))
        self._conns[cid] = ch

    def _read_index(self, f) -> None:
        fields, _, end = self._record(f, len(MAGIC), self.limits.schema_bytes, "schema_bytes")
        if fields.get("op") != bytes([OP_BAG_HEADER]):
            raise _Corrupt("no bag header record")
        index_pos = _u64(fields, "index_pos")
        if index_pos == 0:
            raise _Corrupt("the bag was not closed (index_pos 0)")
        if not end <= index_pos < self.size:
            raise _Corrupt(f"index_pos {index_pos} outside the file")
        n_chunks = _u32(fields, "chunk_count")
        pos = index_pos
        while pos < self.size:
            fields, data, pos = self._record(f, pos, self.limits.schema_bytes, "schema_bytes")
            self.budget.records += 1
            if self.budget.records > self.limits.records:
                raise LimitExceeded("records", self.budget.records, self.limits.records, "index records")
            op = fields.get("op", b"\0")[0]
            if op == OP_CONNECTION:
                self._connection(fields, data)
            elif op == OP_CHUNK_INFO:
                count = _u32(fields, "count")
                if len(data) != 8 * count:
                    raise _Corrupt("chunk info counts do not fit")
                per = dict(struct.iter_unpack("<II", data))
                self._chunks.append((_time_u64(fields, "start_time"), _time_u64(fields, "end_time"),
                                     _u64(fields, "chunk_pos"), per))
        if len(self._chunks) > self.limits.records:
            raise LimitExceeded("records", len(self._chunks), self.limits.records, "chunks in the index")
        if len(self._chunks) != n_chunks:
            raise _Corrupt(f"the index lists {len(self._chunks)} chunks, the bag header {n_chunks}")
        for _t0, _t1, off, _per in self._chunks:
            if not len(MAGIC) <= off < index_pos:
                raise _Corrupt(f"chunk offset {off} outside the data section")
        self._chunks = sorted({c[2]: c for c in self._chunks}.values(), key=lambda c: (c[0], c[2]))  # each once
        self._indexed = True
        if self._chunks:  # rosbags: min(chunk_info.start_time); an empty bag has none (it says 2^63-1)
            self.start_ns = self._chunks[0][0]
            self.start_label = "the bag's start (rosbag info: the index's earliest chunk start, record time)"

    # ---- messages ----
    def _chunk_messages(self, fields: dict, payload, where: str, partial: bool = False):
        comp = fields.get("compression", b"none").decode("latin-1")
        size = None if partial else _u32(fields, "size")
        inner = decompress("none" if comp == "none" else comp, payload, size, self.budget, "the chunk")
        out = []
        pos, n = 0, len(inner)
        mv = memoryview(inner)
        msg_limit = self.limits.message_bytes
        while pos + 4 <= n:
            (hl,) = _U32.unpack_from(inner, pos)
            if pos + 8 + hl > n or pos + 8 + hl + _U32.unpack_from(inner, pos + 4 + hl)[0] > n:
                if partial:
                    self.warn(f"the {where} is cut short: {len(out)} messages read from it")
                    break
                raise _Corrupt(f"a record in the {where} runs past its end")
            h = header_fields(inner, pos + 4, pos + 4 + hl)
            (dl,) = _U32.unpack_from(inner, pos + 4 + hl)
            start = pos + 8 + hl
            op = h.get("op", b"\0")[0]
            self.budget.records += 1
            if self.budget.records > self.limits.records:
                raise LimitExceeded("records", self.budget.records, self.limits.records, "records read")
            if op == OP_MSG:
                ch = self._conns.get(_u32(h, "conn"))
                if ch is not None:
                    if dl > msg_limit:
                        self.warn(str(LimitExceeded("message_bytes", dl, msg_limit, f"message in the {where} skipped")))
                    else:
                        out.append((_time(h), ch, bytes(mv[start:start + dl]) if ch.wanted else None))
            elif op == OP_CONNECTION:
                self._connection(h, mv[start:start + dl])
            pos = start + dl
        return out

    def _messages(self):
        try:
            with open_regular(self.path, "log") as f:
                if self._indexed:
                    yield from self._indexed_messages(f)
                else:
                    yield from self._scan(f)
        finally:
            if self.connections_skipped:
                self.warn(f"{self.connections_skipped} connections over the limit channels={self.limits.channels} "
                          "skipped in all")
            if self.chunks_skipped > MAX_DAMAGE_WARNINGS:
                self.warn(f"{self.chunks_skipped} chunks skipped in all (the first {MAX_DAMAGE_WARNINGS} are listed)",
                          summary=True)
            if self.start_ns is None:
                firsts = [ch.first_ns for ch in self.channels.values() if ch.first_ns is not None]
                if firsts:
                    self.start_ns = min(firsts)
                    self.start_label = "the earliest record time of the bag's messages (no usable index)"

    def _chunk_lost(self, text: str) -> None:
        self.chunks_skipped += 1
        if self.chunks_skipped <= MAX_DAMAGE_WARNINGS:
            self.warn(text)

    def _indexed_messages(self, f):
        lim = self.limits
        for t0, t1, off, per in self._chunks:
            self.bytes_read = off
            chans = [self._conns[c] for c in per if c in self._conns]
            if not any(ch.wanted for ch in chans):  # nothing routed here: counted from the index, not inflated
                for cid, k in per.items():
                    ch = self._conns.get(cid)
                    if ch is not None:
                        ch.seen(t0, k)
                        ch.seen(t1, 0)
                continue
            where = f"chunk at byte {off}"
            try:
                fields, payload, _ = self._record(f, off, lim.chunk_bytes, "chunk_bytes")
                if fields.get("op") != bytes([OP_CHUNK]):
                    raise _Corrupt("the index points at no chunk record")
                msgs = self._chunk_messages(fields, payload, where)
            except LimitExceeded as e:
                if e.limit in FILE_WIDE:
                    self.warn(f"{where} skipped: {e}")
                    return
                self._chunk_lost(f"{where} skipped: {e}")
                continue
            except (_Corrupt, UnreadableLogError, struct.error, EOFError) as e:
                self._chunk_lost(f"{where} skipped: {e}")
                continue
            msgs.sort(key=lambda m: m[0])
            for t, ch, data in msgs:
                yield ch, t, data

    def _scan(self, f):
        lim = self.limits
        pos = len(MAGIC)
        n = 0
        while pos < self.size:
            self.bytes_read = pos
            try:
                fields, payload, end = self._record(f, pos, lim.chunk_bytes, "chunk_bytes", partial_chunk=True)
                self.budget.records += 1
                if self.budget.records > lim.records:
                    raise LimitExceeded("records", self.budget.records, lim.records, "records read")
                op = fields.get("op", b"\0")[0]
                if op == OP_CHUNK:
                    try:
                        msgs = self._chunk_messages(fields, payload, f"chunk at byte {pos}", partial=end is None)
                    except (_Corrupt, UnreadableLogError, LimitExceeded) as e:  # the record is whole: go on
                        if end is None or getattr(e, "limit", "") in FILE_WIDE:
                            raise
                        self._chunk_lost(f"chunk at byte {pos} skipped: {e}")
                        msgs = []
                elif op == OP_CONNECTION:
                    self._connection(fields, payload)
                    msgs = []
                elif op == OP_MSG:
                    ch = self._conns.get(_u32(fields, "conn"))
                    msgs = [(_time(fields), ch, payload)] if ch is not None else []
                else:
                    msgs = []
            except EOFError:
                break
            except LimitExceeded as e:
                self.warn(f"record at byte {pos} skipped: {e}")
                if e.limit in FILE_WIDE:
                    return
                pos = f.tell()  # _record has moved past the record
                continue
            except (_Corrupt, UnreadableLogError, struct.error) as e:
                self.warn(f"file truncated or corrupt after {n} messages (near byte {pos} of {self.size}): {e}")
                return
            for t, ch, data in msgs:
                n += 1
                yield ch, t, data
            if end is None:
                return
            pos = end


def _time_u64(fields: dict, name: str) -> int:
    v = fields.get(name, b"")
    if len(v) != 8:
        raise _Corrupt(f"header field {name!r} missing")
    sec, nsec = struct.unpack("<II", v)
    return sec * 1_000_000_000 + nsec
