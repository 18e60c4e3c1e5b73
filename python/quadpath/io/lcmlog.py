"""LCM eventlogs (the format of ``lcm-logger``), read by quadpath's own bounded reader.

An event on disk: sync word 0xEDA1DA01, event number (int64), timestamp (int64, us), channel length
(int32), data length (int32), channel name, data; all big-endian. liblcm's reader trusts the lengths (an
event whose data length is near 2^31 crashes it); this one checks every length against what is left of the
file and against ``limits.message_bytes``, and after damage (a bad sync word, a length that does not fit,
garbage in the middle of the file) it resynchronises on the next sync word that starts a plausible event,
with a warning saying which bytes were skipped.
Channels are keyed by (channel name, 8-byte fingerprint): one channel name may carry several types.
"""
from __future__ import annotations

import struct

import numpy as np

from .base import RUN_MIN, RUN_PROBE, Channel, LogReader, period_rows, register_reader, run_period
from .files import open_regular
from .limits import LimitExceeded

SYNC = 0xEDA1DA01
SYNC_BYTES = struct.pack(">I", SYNC)
_HEAD = struct.Struct(">Iqqii")
HEAD_SIZE = _HEAD.size  # 28
#: Longest channel name accepted [bytes] (liblcm's own maximum is 63).
MAX_CHANNEL_NAME = 255
#: Bytes read per block.
BLOCK = 1 << 20
#: Damaged regions reported one by one; further ones are only counted.
MAX_DAMAGE_WARNINGS = 20


#: |utime| [us] whose nanoseconds fit int64.
_MAX_UTIME = ((1 << 63) - 1) // 1000


def _run(buf: bytes, hist: list, p: int, blen: int):
    """The events from ``p`` on as blocks (see :meth:`LogReader.iter_messages`), when the last events
    walked (``hist``: clean events of known channels) repeat with a period of P events and the bytes from
    ``p`` on continue it: (end offset, [(channel, times [ns], rows)]), else None.

    Exact: an event at a predicted offset with the period's sync word, lengths, channel name and
    fingerprint is the event the walk would read there, and leads it to the next predicted offset; the
    first that differs (or whose utime would overflow in nanoseconds) ends the run."""
    P = run_period(hist)
    if P is None:
        return None
    period = hist[len(hist) - P:]
    if any(hit[2].wanted and not hit[2].blocks for _, _, _, hit in period):
        return None  # such a channel's events must come one by one, in file order
    S = sum(HEAD_SIZE + clen + dlen for _, clen, dlen, _ in period)
    J = (blen - p) // S
    if J < RUN_MIN:
        return None
    u8 = np.frombuffer(buf, dtype=np.uint8)
    ok = np.ones(J, dtype=bool)
    pre = 0
    heads = []
    for _, clen, dlen, (name, fp, _ch) in period:
        w = HEAD_SIZE + clen + 8
        h = np.ascontiguousarray(period_rows(u8, p + pre, J, w, S))
        want = np.frombuffer(SYNC_BYTES + b"\0" * 16 + struct.pack(">ii", clen, dlen) + name + fp, np.uint8)
        keep = np.ones(w, dtype=bool)
        keep[4:20] = False  # the event number and the utime may be anything (utime checked below)
        ok &= np.all(h[:, keep] == want[keep], axis=1)
        utime = h[:, 12:20].copy().view(">i8")[:, 0]
        ok &= np.abs(utime) <= _MAX_UTIME
        heads.append((pre, utime))
        pre += HEAD_SIZE + clen + dlen
    if not ok.all():
        J = int(np.argmin(ok))
    if J < RUN_MIN:
        return None
    blocks = []
    for (pre, utime), (_, clen, dlen, (_n, _f, ch)) in zip(heads, period):
        times = utime[:J].astype(np.int64) * 1000
        rows = None
        if ch.wanted:
            rows = period_rows(u8, p + pre + HEAD_SIZE + clen, J, dlen, S)
        blocks.append((ch, times, rows))
    return p + J * S, blocks


@register_reader
class LcmLogReader(LogReader):
    """An LCM eventlog; channels keyed by (channel, fingerprint), types found by fingerprint.

    Its zero (:attr:`start_ns`) is the first event's timestamp, as ``lcm.EventLog`` reads it: the time
    lcm-logger received it (Unix epoch, us). When the file's first bytes hold no whole event, the earliest
    timestamp of the events read. The analyzer may time a message by its own ``utime`` instead: quadpath's
    types and most LCM publishers stamp it from the same Unix-epoch clock, so the zero is in that clock too.
    """

    format = "lcm"
    extensions = (".lcmlog", ".lcm")

    magic = SYNC_BYTES

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        with open_regular(self.path, "log") as f:
            head = f.read(HEAD_SIZE)
        if len(head) == HEAD_SIZE:
            sync, _num, utime, clen, dlen = _HEAD.unpack(head)
            if (sync == SYNC and 0 < clen <= MAX_CHANNEL_NAME and 0 <= dlen
                    and HEAD_SIZE + clen + dlen <= self.size):
                self.start_ns = utime * 1000
                self.start_label = "the first event's timestamp (lcm.EventLog, receive time)"

    def _channel(self, name: bytes, fp: bytes) -> Channel:
        key = (name.decode("utf-8", "replace"), bytes(fp))
        ch = self.channels.get(key)
        if ch is None:
            ch = self.add_channel(key, Channel(topic=key[0], encoding="lcm", schema_encoding="lcm-fingerprint",
                                               schema_data=key[1]))
            self._runs = any(c.blocks and c.wanted for c in self.channels.values())
        return ch

    #: Some channel read takes blocks (runs of events are then looked for).
    _runs = False

    def _messages(self):
        size = self.size
        msg_limit = self.limits.message_bytes
        unpack = _HEAD.unpack_from
        last: dict[int, tuple[bytes, bytes, Channel]] = {}  # name length -> (name, fingerprint, Channel) last seen
        self._regions = self._skipped = 0
        damage = None  # file offset where the current damaged region began
        with open_regular(self.path, "log") as f:
            buf = f.read(BLOCK)
            off = 0  # file offset of buf[0]
            p = 0
            hist: list = []  # (offset, channel length, data length, hit) of the events since the last run
            while True:
                blen = len(buf)
                # the common case: whole, plausible events inside the block, no damage pending
                while damage is None and blen - p >= HEAD_SIZE:
                    if len(hist) >= RUN_PROBE:
                        got = _run(buf, hist, p, blen) if self._runs else None
                        hist = []
                        if got is not None:
                            p, blocks = got
                            yield from blocks
                            continue
                    sync, _num, utime, clen, dlen = unpack(buf, p)
                    q = p + HEAD_SIZE + clen
                    e = q + dlen
                    if sync != SYNC or not 0 < clen <= MAX_CHANNEL_NAME or not 0 <= dlen <= msg_limit or e > blen:
                        break
                    # the channel of the last event with this name length, name and fingerprint, compared in place
                    hit = last.get(clen)
                    if (hit is not None and dlen >= 8 and buf.startswith(hit[0], p + HEAD_SIZE)
                            and buf.startswith(hit[1], q)):
                        ch = hit[2]
                        hist.append((p, clen, dlen, hit))
                    else:
                        hist = []
                        name = buf[p + HEAD_SIZE:q]
                        if b"\x00" in name:
                            break
                        fp = buf[q:min(q + 8, e)]  # the fingerprint (a shorter event: all of it)
                        ch = self._channel(name, fp)
                        if len(fp) == 8:
                            last[clen] = (name, fp, ch)
                    p = e
                    yield ch, utime * 1000, buf[q:e] if ch.wanted else None
                # everything else, one step at a time: refills, damage, events longer than a block or a limit
                self.bytes_read = off + p
                if blen - p < HEAD_SIZE:
                    if off + blen >= size:
                        break
                    buf, off, p = buf[p:] + f.read(BLOCK), off + p, 0
                    hist = []
                    continue
                hist = []
                sync, _num, utime, clen, dlen = unpack(buf, p)
                total = HEAD_SIZE + clen + dlen
                if sync != SYNC or not 0 < clen <= MAX_CHANNEL_NAME or dlen < 0 or off + p + total > size:
                    if damage is None:
                        damage = off + p
                    k = buf.find(SYNC_BYTES, p + 1)
                    if k < 0:  # not in this block: keep its last 3 bytes, a sync word may straddle
                        if off + blen >= size:
                            p = blen
                            break
                        keep = max(p + 1, blen - 3)
                        buf, off, p = buf[keep:] + f.read(BLOCK), off + keep, 0
                        continue
                    p = k
                    continue
                if (damage is not None or dlen > msg_limit) and not self._sync_at(f, buf, off, p + total):
                    if damage is None:
                        damage = off + p
                    p += 1  # resynchronising: an event must end where the next one (or the file) begins
                    continue
                if blen - p < total and dlen <= msg_limit:  # the event continues in the next block(s)
                    buf, off, p = buf[p:] + f.read(max(BLOCK, total - (blen - p))), off + p, 0
                    continue
                name = buf[p + HEAD_SIZE:p + HEAD_SIZE + clen]
                if b"\x00" in name:  # not a channel name: a false sync word inside damage
                    if damage is None:
                        damage = off + p
                    p += 1
                    continue
                if damage is not None:
                    self._damage_end(damage, off + p)
                    damage = None
                if dlen > msg_limit:
                    self.warn(str(LimitExceeded("message_bytes", dlen, msg_limit,
                                                f"event at byte {off + p} skipped: its data")))
                    f.seek(off + p + total)
                    buf, off, p = f.read(BLOCK), off + p + total, 0
                    continue
                start = p + HEAD_SIZE + clen
                p += total
                fp = buf[start:min(start + 8, p)]
                ch = self._channel(name, fp)
                if len(fp) == 8:
                    last[clen] = (name, fp, ch)
                yield ch, utime * 1000, buf[start:p] if ch.wanted else None
            end = off + p
        if damage is not None:  # damage up to the end of the file
            self.warn(f"file truncated or corrupt: {size - damage} bytes from byte {damage} "
                      f"of {size} hold no complete event")
        elif end < size:
            self.warn(f"file truncated or corrupt: {size - end} bytes after the last complete event "
                      f"(byte {end} of {size}) could not be read")
        if self._regions > MAX_DAMAGE_WARNINGS:
            self.warn(f"{self._regions} damaged regions in all, {self._skipped} bytes skipped", summary=True)
        if self.start_ns is None:
            firsts = [ch.first_ns for ch in self.channels.values() if ch.first_ns is not None]
            if firsts:
                self.start_ns = min(firsts)
                self.start_label = "the earliest event timestamp (the file's first event is damaged)"

    def _sync_at(self, f, buf, off: int, q: int) -> bool:
        """True when a sync word (or the end of the file) is at buffer index ``q``."""
        if off + q >= self.size:
            return off + q == self.size
        if q + 4 <= len(buf):
            return buf[q:q + 4] == SYNC_BYTES
        here = f.tell()
        f.seek(off + q)
        word = f.read(4)
        f.seek(here)
        return word == SYNC_BYTES or (len(word) < 4 and off + q + len(word) == self.size)

    def _damage_end(self, start: int, at: int) -> None:
        self._regions += 1
        self._skipped += at - start
        if self._regions <= MAX_DAMAGE_WARNINGS:
            self.warn(f"corrupt data at bytes {start}-{at} ({at - start} bytes) skipped: resynchronised on "
                      "the next event's sync word")
