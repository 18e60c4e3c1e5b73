"""MCAP, read linearly by quadpath's own bounded record parser (the format: mcap.dev/spec).

Why not ``mcap``'s StreamReader: it inflates a chunk to whatever size the chunk declares and gives up at
the first bad record. Here
- a chunk over ``limits.chunk_bytes`` (declared, or found while inflating: zstd / lz4 are streamed) is
  skipped with a warning; every chunk's CRC is checked and a chunk that fails it is skipped;
- after damage (a record running past the end, a broken chunk header) reading resumes at the next chunk
  the summary's chunk index knows, or, without a summary, at the next plausible chunk record;
- channels whose Channel record sat in a lost chunk are taken from the summary (writers repeat them there).
Messages come in file order; their data is copied only for the channels routed to the caller.
"""
from __future__ import annotations

import bisect
import struct
import zlib

import numpy as np

from ..errors import LimitExceeded, UnreadableLogError
from .base import RUN_MIN, RUN_PROBE, Channel, LogReader, period_rows, register_reader, run_period
from .files import open_regular
from .limits import decompress

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_CHUNK_INDEX, OP_STATISTICS, OP_DATA_END = 0x08, 0x0B, 0x0F
_COMPRESSIONS = ("", "zstd", "lz4")
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
#: Bytes read ahead when looking for the next chunk after damage (at most; the first look reads
#: _SCAN_FIRST and each further one twice as much, so damage every few bytes costs no more than its size).
_SCAN_WINDOW = 1 << 20
_SCAN_FIRST = 1024
#: Warnings listed per kind of damage (bad chunks, CRC mismatches, unknown channel ids, corrupt records);
#: further ones are only counted, and one line per kind closes the read with the totals.
MAX_DAMAGE_WARNINGS = 20
#: Statistics record: the offset of message_start_time (after message_count u64, schema_count u16,
#: channel_count u32, attachment_count u32, metadata_count u32, chunk_count u32).
_STATS_START = 8 + 2 + 4 + 4 + 4 + 4


class _Corrupt(Exception):
    pass


def _bytes32(buf, p: int, end: int) -> tuple[bytes, int]:
    """A u32-length-prefixed field inside [p, end)."""
    if p + 4 > end:
        raise _Corrupt("length past the end of its record")
    (n,) = _U32.unpack_from(buf, p)
    p += 4
    if n > end - p:
        raise _Corrupt(f"field of {n} bytes runs past the end of its record")
    return bytes(buf[p:p + n]), p + n


def _string(buf, p: int, end: int) -> tuple[str, int]:
    raw, p = _bytes32(buf, p, end)
    return raw.decode("utf-8", "replace"), p


def _schema(buf, p: int, end: int):
    if p + 2 > end:
        raise _Corrupt("schema record too short")
    (sid,) = _U16.unpack_from(buf, p)
    name, p = _string(buf, p + 2, end)
    enc, p = _string(buf, p, end)
    data, p = _bytes32(buf, p, end)
    return sid, name, enc, data


def _channel(buf, p: int, end: int):
    if p + 4 > end:
        raise _Corrupt("channel record too short")
    cid, sid = struct.unpack_from("<HH", buf, p)
    topic, p = _string(buf, p + 4, end)
    enc, p = _string(buf, p, end)
    if p + 4 > end:
        raise _Corrupt("channel metadata past the end of its record")
    (mlen,) = _U32.unpack_from(buf, p)
    p += 4
    mend = p + mlen
    if mend > end:
        raise _Corrupt("channel metadata runs past the end of its record")
    meta = {}
    while p < mend:
        k, p = _string(buf, p, mend)
        v, p = _string(buf, p, mend)
        meta[k] = v
    return cid, sid, topic, enc, meta


@register_reader
class McapReader(LogReader):
    """An MCAP file (any profile: ros2, ros1, json, protobuf, quadpath's LCM-in-MCAP).

    Its zero (:attr:`start_ns`) is in log time, as mcap's own summary gives it: the Statistics record's
    ``message_start_time`` when the summary holds one, else the earliest log time of the messages read
    (what a Statistics record would say). The analyzer may time a message by its own stamp (a ROS
    ``header.stamp``, an LCM ``utime``) instead: the writers of those (rosbag2, quadpath-record) put the
    same Unix-epoch clock in both, so the zero is in that clock too; a log whose stamps are in another
    clock (e.g. seconds since boot) has a zero far from them, and the analyzer must notice that.
    """

    format = "mcap"
    extensions = (".mcap",)

    magic = MAGIC[:5]

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self._schemas: dict[int, tuple] = {}
        self._summary_channels: dict[int, tuple] = {}
        self._chunk_offsets: list[int] = []
        self._unknown_ids: set[int] = set()
        self._over_limit: set[int] = set()  #: channel ids over the limit ``channels`` (at most 65,536)
        self._stop = False  #: a file-wide limit was reached
        #: damage found, by kind: bad chunks, CRC mismatches, corrupt records, unknown-channel messages
        self.damage: dict[str, int] = {}
        self._stats_start: int | None = None
        self._summary_read = False
        with open_regular(self.path, "log") as f:
            if f.read(8)[:5] == MAGIC[:5]:
                self._read_summary(f)
        if self._stats_start is not None:
            self.start_ns = self._stats_start
            self.start_label = "the MCAP Statistics record's message_start_time (log time)"

    def _damaged(self, kind: str, text) -> None:
        """Counts one piece of damage of ``kind``; the first MAX_DAMAGE_WARNINGS of a kind are listed
        (``text``: the warning, or a callable that makes it, called only for those)."""
        n = self.damage.get(kind, 0) + 1
        self.damage[kind] = n
        if n <= MAX_DAMAGE_WARNINGS:
            self.warn(text() if callable(text) else text)

    def _close_damage(self) -> None:
        for kind, n in self.damage.items():
            if n > MAX_DAMAGE_WARNINGS:
                self.warn(f"{n} {kind} in all (the first {MAX_DAMAGE_WARNINGS} are listed)", summary=True)
        if self.start_ns is None:
            firsts = [ch.first_ns for ch in self.channels.values() if ch.first_ns is not None]
            if firsts:
                self.start_ns = min(firsts)
                self.start_label = "the earliest log time of the MCAP's messages (no Statistics record)"

    # ---- records that describe channels ----
    def _add_schema(self, rec) -> None:
        if rec[0] in self._schemas:  # ids are unique in a file: the first definition stands
            return
        self.budget.keep_schema(len(rec[3]), f"schema {rec[1][:100]!r}")
        self._schemas[rec[0]] = rec

    def _add_channel_record(self, rec) -> Channel:
        cid, sid, topic, enc, meta = rec
        s = self._schemas.get(sid)
        ch = Channel(topic=topic, type_name=s[1] if s else "", encoding=enc,
                     schema_encoding=s[2] if s else "", schema_data=s[3] if s else b"")
        fp = meta.get("lcm_fingerprint")
        if s is None and enc == "lcm" and fp:
            # quadpath-record's channel of a type it did not know: only the fingerprint
            try:
                ch.schema_encoding, ch.schema_data = "lcm-fingerprint", bytes.fromhex(fp)
            except ValueError:
                pass
        ch = self.add_channel(cid, ch)
        if cid not in self.channels:
            self._over_limit.add(cid)
        return ch

    def _channel_for(self, cid: int) -> Channel | None:
        ch = self.channels.get(cid)
        if ch is not None:
            return ch
        if cid in self._over_limit:  # its Channel record was over the limit `channels`: skipped (the base counts)
            return None
        rec = self._summary_channels.get(cid)
        if rec is not None:  # its Channel record was in a chunk that was lost: the summary repeats it
            return self._add_channel_record(rec)
        self.damage["messages on undefined channel ids"] = self.damage.get("messages on undefined channel ids", 0) + 1
        if cid not in self._unknown_ids:
            self._unknown_ids.add(cid)
            self._damaged("undefined channel ids", f"messages on channel id {cid}, which no Channel record defines, "
                          "skipped")
        return None

    # ---- the summary (footer -> summary section): chunk offsets, repeated schemas and channels ----
    def _read_summary(self, f) -> None:
        if self._summary_read:
            return
        self._summary_read = True
        size = self.size
        if size < 8 + 9 + 20 + 8:
            return
        f.seek(size - 8 - 29)
        tail = f.read(29 + 8)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER:
            return
        summary_start, _offsets, _crc = struct.unpack_from("<QQI", tail, 9)
        end = size - 8 - 29
        if not (8 <= summary_start < end) or end - summary_start > self.limits.message_bytes:
            return
        f.seek(summary_start)
        buf = f.read(end - summary_start)
        p = 0
        schemas = {}
        try:
            while p + 9 <= len(buf):
                op, ln = _REC.unpack_from(buf, p)
                q = p + 9 + ln
                if q > len(buf):
                    break
                if op == OP_SCHEMA:
                    rec = _schema(buf, p + 9, q)
                    schemas.setdefault(rec[0], rec)
                elif op == OP_CHANNEL and len(self._summary_channels) < self.limits.channels:
                    rec = _channel(buf, p + 9, q)
                    self._summary_channels[rec[0]] = rec
                elif op == OP_CHUNK_INDEX and ln >= 32:
                    (off,) = _U64.unpack_from(buf, p + 9 + 16)
                    if 8 <= off < size:
                        self._chunk_offsets.append(off)
                elif op == OP_STATISTICS and ln >= _STATS_START + 16:
                    (n_msgs,) = _U64.unpack_from(buf, p + 9)
                    (t0,) = _U64.unpack_from(buf, p + 9 + _STATS_START)
                    if n_msgs:  # an empty file's statistics say 0: no zero there
                        self._stats_start = t0
                p = q
        except _Corrupt:
            pass
        for rec in schemas.values():
            try:
                self._add_schema(rec)
            except LimitExceeded as e:
                self.warn(f"summary: {e}")
                break
        self._chunk_offsets = sorted(set(self._chunk_offsets))

    def _next_chunk(self, f, pos: int) -> int | None:
        """Offset of the next chunk record after ``pos``: from the chunk index (a binary search), else by
        scanning in windows that grow from _SCAN_FIRST to _SCAN_WINDOW bytes."""
        if self._chunk_offsets:
            k = bisect.bisect_right(self._chunk_offsets, pos)
            return self._chunk_offsets[k] if k < len(self._chunk_offsets) else None
        size = self.size
        start = pos + 1
        window = _SCAN_FIRST
        while start < size:
            f.seek(start)
            win = f.read(window + 64)
            if not win:
                return None
            k = win.find(b"\x06")
            while 0 <= k < window:
                if self._plausible_chunk(win, k, start + k):
                    return start + k
                k = win.find(b"\x06", k + 1)
            start += window
            window = min(2 * window, _SCAN_WINDOW)
        return None

    def _plausible_chunk(self, win: bytes, k: int, offset: int) -> bool:
        if k + 9 + 28 + 4 > len(win):
            return False
        op, ln = _REC.unpack_from(win, k)
        if offset + 9 + ln > self.size or ln < 28 + 4 + 8:
            return False
        t0, t1, usize, _crc = _CHUNK_HEAD.unpack_from(win, k + 9)
        (clen,) = _U32.unpack_from(win, k + 9 + 28)
        if t0 > t1 or clen > 8 or k + 9 + 32 + clen + 8 > len(win):
            return False
        comp = win[k + 9 + 32:k + 9 + 32 + clen]
        if comp.decode("latin-1") not in _COMPRESSIONS:
            return False
        (rlen,) = _U64.unpack_from(win, k + 9 + 32 + clen)
        return rlen == ln - (32 + clen + 8) and (comp or rlen == usize)

    # ---- the data section ----
    def _messages(self):
        try:
            yield from self._records()
        finally:
            self._close_damage()

    def _records(self):
        size = self.size
        with open_regular(self.path, "log") as f:
            magic = f.read(8)
            if magic[:5] != MAGIC[:5]:
                raise UnreadableLogError(f"{self.path}: not an MCAP file")
            self._read_summary(f)
            pos = 8
            f.seek(pos)
            while pos < size:
                self.bytes_read = pos
                head = f.read(9)
                if len(head) < 9:
                    self.warn(f"file truncated: {size - pos} bytes at byte {pos} are no whole record")
                    break
                op, ln = _REC.unpack_from(head)
                end = pos + 9 + ln
                self.budget.records += 1
                if self.budget.records > self.limits.records:
                    self.warn(f"stopped after {self.limits.records} records: limit records={self.limits.records} "
                              "(raise it with --limit records=N)")
                    break
                if end > size or op == 0:
                    def why(op=op, ln=ln, past=end > size):
                        return (f"a record (opcode 0x{op:02x}) of {ln} bytes runs past the end of the file"
                                if past else "opcode 0x00 is not a record")
                    nxt = self._next_chunk(f, pos)
                    if nxt is None:
                        self.warn(f"file truncated or corrupt at byte {pos} of {size}: {why()}; "
                                  "no later chunk found, the rest is not read")
                        break
                    self._damaged("corrupt records skipped to the next chunk", lambda pos=pos, nxt=nxt, why=why:
                                  f"corrupt record at byte {pos} ({why()}): skipped to the next chunk at byte {nxt}")
                    pos = nxt
                    f.seek(pos)
                    continue
                if op == OP_CHUNK:
                    buf = self._open_chunk(f, pos, ln)
                    if buf is not None:
                        yield from self._chunk_records(buf, pos)
                        del buf
                    if self._stop:
                        break
                elif op == OP_MESSAGE:
                    if ln > self.limits.message_bytes or ln < 22:
                        if ln >= 22:
                            self.warn(str(LimitExceeded("message_bytes", ln, self.limits.message_bytes,
                                                        f"message at byte {pos} skipped")))
                        f.seek(end)
                    else:
                        body = f.read(ln)
                        cid, _seq, t, _pt = _MSG.unpack_from(body)
                        ch = self._channel_for(cid)
                        if ch is not None:
                            yield ch, t, body[22:] if ch.wanted else None
                elif op in (OP_SCHEMA, OP_CHANNEL, OP_HEADER):
                    if ln > self.limits.schema_bytes:
                        self.warn(str(LimitExceeded("schema_bytes", ln, self.limits.schema_bytes,
                                                    f"record at byte {pos} skipped")))
                        f.seek(end)
                    else:
                        body = f.read(ln)
                        try:
                            self._meta_record(op, body, 0, ln)
                        except (_Corrupt, LimitExceeded) as e:
                            self.warn(f"record at byte {pos} skipped: {e}")
                elif op in (OP_DATA_END, OP_FOOTER):
                    break
                else:  # indexes, attachments, metadata, statistics, unknown: not needed here
                    f.seek(end)
                pos = end  # every branch above has read or sought to the end of its record

    def _meta_record(self, op: int, buf, p: int, end: int) -> None:
        if op == OP_SCHEMA:
            self._add_schema(_schema(buf, p, end))
        elif op == OP_CHANNEL:
            rec = _channel(buf, p, end)
            if rec[0] not in self.channels:
                self._add_channel_record(rec)
        elif op == OP_HEADER:
            self.profile, _ = _string(buf, p, end)

    def _open_chunk(self, f, pos: int, ln: int):
        """The records of the chunk record at ``pos`` (inflated, CRC checked), or None when it is skipped
        (counted by kind). No exception on the common damage: a file of bad chunks costs little per chunk."""
        lim = self.limits
        if ln > lim.chunk_bytes + 64:
            f.seek(pos + 9 + ln)
            return self._bad_chunk("chunks over a limit skipped", lambda: str(LimitExceeded(
                "chunk_bytes", ln, lim.chunk_bytes, f"chunk at byte {pos} skipped: it holds")))
        body = f.read(ln)
        if ln < 28 + 4 + 8:
            return self._bad_chunk("damaged chunks skipped", lambda: f"chunk at byte {pos} skipped: chunk header too short")
        _t0, _t1, usize, crc = _CHUNK_HEAD.unpack_from(body)
        (clen,) = _U32.unpack_from(body, 28)
        p = 32 + clen
        if p + 8 > ln:
            return self._bad_chunk("damaged chunks skipped", lambda: f"chunk at byte {pos} skipped: chunk header too short")
        comp = bytes(body[32:p]).decode("utf-8", "replace")
        (rlen,) = _U64.unpack_from(body, p)
        p += 8
        if rlen != ln - p:
            return self._bad_chunk("damaged chunks skipped", lambda: f"chunk at byte {pos} skipped: records length "
                                   f"{rlen} disagrees with the chunk's {ln - p} bytes")
        if comp not in _COMPRESSIONS:
            return self._bad_chunk("damaged chunks skipped",
                                   lambda: f"chunk at byte {pos} skipped: unknown compression {comp!r}")
        try:
            if comp:
                buf = decompress(comp, memoryview(body)[p:], usize, self.budget, "the chunk")
                del body
            elif usize != rlen:
                raise UnreadableLogError(f"the chunk: {rlen} bytes where {usize} are declared")
            else:
                buf = memoryview(body)[p:]
        except LimitExceeded as e:
            self._damaged("chunks over a limit skipped", lambda: f"chunk at byte {pos} skipped: {e}")
            if e.limit == "total_bytes":
                self.warn("the limit total_bytes stops the read here")
                self._stop = True
            return None
        except UnreadableLogError as e:
            return self._bad_chunk("damaged chunks skipped", lambda: f"chunk at byte {pos} skipped: {e}")
        if crc and zlib.crc32(buf) != crc:
            return self._bad_chunk("chunks skipped for a CRC mismatch",
                                   lambda: f"chunk at byte {pos} skipped: CRC mismatch (the chunk's data is damaged)")
        return buf

    def _bad_chunk(self, kind: str, text) -> None:
        self._damaged(kind, text)
        return None

    def _chunk_records(self, buf, pos: int):
        """Yields the messages of an inflated chunk (from the chunk record at ``pos``): one by one, and
        as blocks (see :meth:`LogReader.iter_messages`) where the chunk's records repeat a pattern."""
        lim = self.limits
        where = f"chunk at byte {pos}"
        # the records of the chunk; the data of a message is copied only for a routed channel
        mv = memoryview(buf)
        n = len(buf)
        q = 0
        chans = self.channels
        unpack_rec, unpack_msg = _REC.unpack_from, _MSG.unpack_from
        msg_limit = lim.message_bytes
        budget = self.budget
        left = lim.records - budget.records
        count = 0
        # blocks only when every wanted channel takes them (else the file order across channels must hold)
        runs = any(ch.blocks and ch.wanted for ch in chans.values())
        hist: list = []  # (offset, record length, channel) of the messages walked since the last run
        try:
            while q + 9 <= n:
                if runs and len(hist) >= RUN_PROBE:
                    got = self._run(buf, hist, q, n, left - count)
                    hist = []
                    if got is not None:
                        q2, k, blocks = got
                        count += k
                        yield from blocks
                        q = q2
                        continue
                op, rl = unpack_rec(buf, q)
                e = q + 9 + rl
                if e > n:
                    raise _Corrupt(f"a record of {rl} bytes runs past the end of the chunk")
                if op == 0:
                    raise _Corrupt("opcode 0x00 is not a record")
                count += 1
                if count > left:
                    budget.records += count
                    self.warn(f"stopped after {lim.records} records: limit records={lim.records} "
                              "(raise it with --limit records=N)")
                    self._stop = True
                    return
                if op == OP_MESSAGE:
                    if rl < 22:
                        raise _Corrupt("message record too short")
                    cid, _seq, t, _pt = unpack_msg(buf, q + 9)
                    ch = chans.get(cid)
                    if ch is None:
                        ch = self._channel_for(cid)
                    if ch is not None:
                        if rl > msg_limit:
                            hist = []
                            self.warn(str(LimitExceeded("message_bytes", rl, msg_limit,
                                                        f"message in the {where} skipped")))
                        else:
                            if runs:
                                hist.append((q, rl, ch))
                            yield ch, t, bytes(mv[q + 31:e]) if ch.wanted else None
                    else:
                        hist = []
                else:
                    hist = []
                    if op in (OP_SCHEMA, OP_CHANNEL):
                        if rl > lim.schema_bytes:
                            self.warn(str(LimitExceeded("schema_bytes", rl, lim.schema_bytes,
                                                        f"record in the {where} skipped")))
                        else:
                            try:
                                self._meta_record(op, buf, q + 9, e)
                            except LimitExceeded as exc:
                                self.warn(f"record in the {where} skipped: {exc}")
                            runs = any(ch.blocks and ch.wanted for ch in chans.values())  # a new channel
                q = e
            if q != n:
                raise _Corrupt(f"{n - q} stray bytes at its end")
        except (_Corrupt, LimitExceeded) as exc:
            self._damaged("chunks cut short by a damaged record", f"{where}: the rest of it skipped: {exc}")
        budget.records += count

    @staticmethod
    def _run(buf, hist: list, q: int, n: int, left: int):
        """The messages from ``q`` on as blocks, when the last messages walked (``hist``, all messages of
        known channels within the limits) repeat with a period of P records and the records from ``q`` on
        continue it: (end offset, records, [(channel, log times, rows)]), else None.

        Exact, not a guess: a record at a predicted offset whose opcode, length and channel id are the
        period's leads the walk to the next predicted offset, so every record accepted is the one the walk
        would read there; the first that differs ends the run and the walk goes on from it."""
        P = run_period(hist)
        if P is None:
            return None
        period = hist[len(hist) - P:]
        if any(ch.wanted and not ch.blocks for _, _, ch in period):
            return None  # such a channel's messages must come one by one, in file order
        S = sum(9 + rl for _, rl, _ in period)  # bytes of one period
        J = min((n - q) // S, left // P)
        if J < RUN_MIN:
            return None
        u8 = np.frombuffer(buf, dtype=np.uint8)
        ok = np.ones(J, dtype=bool)
        pre = 0
        heads = []
        for _, rl, ch in period:  # opcode, record length and channel id of each record of the period
            h = np.ascontiguousarray(period_rows(u8, q + pre, J, 11, S))
            ok &= h[:, 0] == OP_MESSAGE
            ok &= h[:, 1:9].view("<u8")[:, 0] == rl
            ok &= h[:, 9:11].view("<u2")[:, 0] == ch.key
            heads.append(pre)
            pre += 9 + rl
        J = int(np.argmin(ok)) if not ok.all() else J  # whole periods up to the first that differs
        if J < RUN_MIN:
            return None
        blocks = []
        for pre, (_, rl, ch) in zip(heads, period):
            base = q + pre
            raw = period_rows(u8, base + 15, J, 8, S)
            times = np.ascontiguousarray(raw).view("<u8").ravel()
            rows = None
            if ch.wanted:
                rows = period_rows(u8, base + 31, J, rl - 22, S)
            blocks.append((ch, times, rows))
        return q + J * S, J * P, blocks
