"""MAVLink telemetry logs (``.tlog``, as QGroundControl, Mission Planner and ``quadpath-fly --mavlink`` write
them), read by a bounded framing loop of quadpath's own; pymavlink decodes each frame.

The file: records of ``[8-byte big-endian time: us since the Unix epoch][one MAVLink frame]`` and nothing
else, where a frame is MAVLink 1 (``0xFE len seq sys comp msgid payload crc16``, 8 + len bytes) or MAVLink 2
(``0xFD len incompat compat seq sys comp msgid[3] payload crc16 [signature 13]``, 12 + len [+ 13] bytes). The
8-byte time is the recorder's clock when the frame arrived. Detection is by content: the first records must have
a plausible prefix (a time between 2000 and 2100) followed by a frame magic, and chain into each other.

Bounded like every reader: the file is read in blocks, every frame's length is checked against what is left;
a frame is at most 288 bytes with its prefix, so ``message_bytes`` cannot be crossed and ``records`` and
``channels`` are the base's. A frame whose CRC (with its message's CRC_EXTRA) fails, or whose message id this
dialect does not know, is skipped and counted (one warning each, with the count); a record that does not
start with a plausible prefix and magic is damage: the reader looks for the next offset where a plausible
prefix, a magic and a frame with a good CRC start, and reads on from there (one warning with the bytes skipped).
A record cut short at the end of the file is warned about. Frames are decoded by pymavlink's ``MAVLink``
parser (the ``ardupilotmega`` MAVLink 2 dialect, a superset of ``common``; it reads MAVLink 1 frames too);
signed frames are read, their signature not checked.

The vehicle: the first system/component whose HEARTBEAT names an autopilot (not MAV_AUTOPILOT_INVALID, not
a GCS nor an onboard computer), found in a bounded first pass; without one, the first source of a vehicle-state
message (ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, SYS_STATUS). Channels are one per message name and
source: the vehicle's are named ``LOCAL_POSITION_NED`` (a second battery: ``BATTERY_STATUS[1]``, by its id), and
listed first; another source's are ``NAME[sysS]`` (component 1) or ``NAME[sysS:C]``, with type
``mavlink-other/NAME``: they are counted and listed, but only the vehicle's (type ``mavlink/NAME``) map to
signals, so that a ground station's heartbeat or a second vehicle never stands in for the vehicle's own.

Time: the vehicle's own stamps on the autopilot's boot clock. Its clock messages (:data:`CLOCK_MESSAGES`: ATTITUDE,
LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ...) are at their ``time_boot_ms``, and they keep the offset between the
tlog's times and that clock (the smallest prefix - stamp over the last :data:`OFFSET_WINDOW_US`: the least-delayed
frames). Its other stamped messages are at their own ``time_boot_ms`` / ``time_usec`` when that is within
:data:`STAMP_TOLERANCE_US` of the clock (else the stamp is on another clock, a GPS or sensor time, and a note names
the messages), and every other message (HEARTBEAT, SYS_STATUS, BATTERY_STATUS, ..., other sources') is at its tlog
time mapped onto the clock. A clock message going back more than :data:`REBOOT_BACK_US` is a reboot (warned): the
clock restarts there. A log in which the vehicle sends no clock message in its first :data:`PREPASS_BYTES` is timed
by the tlog's times alone (said in ``time_label``). ``start_ns`` is the first record's time on that clock: where
the recording began.

What the analyzer needs beyond the frame (as the DataFlash reader gives POS its origin): LOCAL_POSITION_NED
gets ``_yaw``, the vehicle's last ATTITUDE yaw [rad, NED] (NaN before the first), and GLOBAL_POSITION_INT the log's
first fix ``_lat0``, ``_lon0`` [deg]. STATUSTEXT goes to the log's messages (MAVLink 2 chunks joined by id),
PARAM_VALUE to its parameters (PX4's integer parameters are sent bytewise in the float, ArduPilot's cast). The
data stay in MAVLink's units and frames (NED, mm, cA, ...): quadpath.analysis.autopilot maps them to signals.
"""
from __future__ import annotations

import math
import struct

from .base import Channel, LogReader, register_reader
from .files import open_regular

MAGIC_V1, MAGIC_V2 = 0xFE, 0xFD
PREFIX_BYTES = 8
#: A record at most: prefix + MAVLink 2 header (10) + payload (255) + CRC (2) + signature (13) [bytes].
MAX_RECORD = PREFIX_BYTES + 10 + 255 + 2 + 13
#: The prefix of a plausible record: us since the epoch between 2000-01-01 and 2100-01-01.
MIN_PREFIX_US, MAX_PREFIX_US = 946_684_800 * 10**6, 4_102_444_800 * 10**6
#: Records checked for detection (fewer if the file holds fewer).
DETECT_RECORDS = 3
#: Bytes read for detection.
DETECT_BYTES = DETECT_RECORDS * MAX_RECORD
#: Bytes read per block.
BLOCK = 1 << 20
#: The first pass (which source is the vehicle, where its clock is) reads at most this much [bytes].
PREPASS_BYTES = 8 << 20
#: A ``time_usec`` at or above this is not a time since boot (GPS or Unix time) [us] (2^46 us: 2.2 years).
MAX_BOOT_US = 1 << 46
#: The prefix - stamp offset is the minimum over windows of this length of the vehicle's stamps [us].
OFFSET_WINDOW_US = 10_000_000
#: A vehicle stamp this far behind the last one is a reboot (its clock restarted) [us].
REBOOT_BACK_US = 1_000_000
#: Damaged stretches reported one by one; further ones are only counted.
MAX_DAMAGE_WARNINGS = 20

MAV_AUTOPILOT_INVALID, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4 = 8, 3, 12
MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER = 6, 18
#: The vehicle's messages that keep its clock: their ``time_boot_ms`` [ms since boot] is the autopilot's own, always
#: (the first source to send one stands for the vehicle when no autopilot HEARTBEAT is found).
CLOCK_MESSAGES = frozenset({"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                            "SYSTEM_TIME"})
#: Another stamp of the vehicle's is its message's time when it is within this of the clock's time for the frame
#: (else it is on another clock, e.g. a sensor's or GPS time: the frame's tlog time is used) [us].
STAMP_TOLERANCE_US = 5_000_000
#: MAV_SEVERITY -> the level name (as pyulog names PX4's log levels).
SEVERITY = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING", 5: "NOTICE", 6: "INFO", 7: "DEBUG"}
#: MAV_PARAM_TYPE -> struct format of the integer sent bytewise in PARAM_VALUE's float (PX4).
PARAM_INT_FORMATS = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}
#: STATUSTEXT chunks (MAVLink 2 ``id`` != 0) of one text joined at most.
MAX_TEXT_CHUNKS = 8

_PREFIX = struct.Struct(">Q")
_F32 = struct.Struct("<f")


def _frame_size(buf, pos: int, left: int) -> int:
    """Bytes of the frame starting at ``buf[pos]`` (its magic), from its header; 0 when ``left`` bytes do not
    hold the header, -1 when it is no frame header."""
    magic = buf[pos]
    if magic == MAGIC_V1:
        return 8 + buf[pos + 1] if left >= 2 else 0
    if magic == MAGIC_V2:
        if left < 3:
            return 0
        flags = buf[pos + 2]
        if flags & ~1:
            return -1  # no incompatibility flag but signing is defined
        return 12 + buf[pos + 1] + (13 if flags & 1 else 0)
    return -1


def _plausible_prefix(buf, pos: int) -> int | None:
    """The record's prefix [us] at ``buf[pos]`` when it is plausible and a frame magic follows, else None."""
    if len(buf) - pos < PREFIX_BYTES + 1 or buf[pos + PREFIX_BYTES] not in (MAGIC_V1, MAGIC_V2):
        return None
    t = _PREFIX.unpack_from(buf, pos)[0]
    return t if MIN_PREFIX_US <= t < MAX_PREFIX_US else None


def looks_like_tlog(data: bytes, size: int) -> bool:
    """True when ``data`` (the first bytes of a file of ``size`` bytes) starts with records that chain: each a
    plausible prefix, a frame magic and a frame length that leads to the next record (or the file's end)."""
    pos = n = 0
    while n < DETECT_RECORDS and pos < size:
        if _plausible_prefix(data, pos) is None:
            return False
        fs = _frame_size(data, pos + PREFIX_BYTES, len(data) - pos - PREFIX_BYTES)
        if fs <= 0 or pos + PREFIX_BYTES + fs > size:
            return False  # no frame header, or a record that ends past the file
        pos += PREFIX_BYTES + fs
        n += 1
    return n > 0


def _dialect():
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav
    except ImportError:
        raise ImportError("reading a tlog needs the pymavlink package: pip install pymavlink",
                          name="pymavlink") from None

    return mav


class _Clock:
    """The vehicle's boot clock from the tlog's prefixes: offset = min(prefix - stamp) over recent windows."""

    __slots__ = ("cur", "prev", "window", "last", "reboots")

    def __init__(self):
        self.cur = self.prev = None
        self.window = None
        self.last = None
        self.reboots = 0

    def stamped(self, prefix_us: int, stamp_us: int) -> None:
        if self.last is not None and stamp_us < self.last - REBOOT_BACK_US:
            self.reboots += 1
            self.cur = self.prev = None  # a new boot: a new clock
        self.last = stamp_us
        d = prefix_us - stamp_us
        w = stamp_us // OFFSET_WINDOW_US
        if w != self.window:
            self.prev, self.cur, self.window = self.cur, d, w
        elif d < self.cur:
            self.cur = d

    @property
    def offset(self):
        if self.prev is None:
            return self.cur
        return self.cur if self.cur is not None and self.cur < self.prev else self.prev


@register_reader
class TlogReader(LogReader):
    """A MAVLink telemetry log (``.tlog``): see the module's doc."""

    format = "tlog"
    extensions = (".tlog",)
    time_label = "the autopilot's time_boot_ms (else the tlog time on that clock)"

    @classmethod
    def detect(cls, path, head):
        if head is None or len(head) < PREFIX_BYTES + 2 or head[PREFIX_BYTES] not in (MAGIC_V1, MAGIC_V2) \
                or _plausible_prefix(head, 0) is None:
            return False
        try:
            with open_regular(path, "log") as f:
                data = f.read(DETECT_BYTES)
                size = f.seek(0, 2)
        except OSError:
            return False
        return looks_like_tlog(data, size)

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self.vehicle = None  #: (system, component) of the vehicle's autopilot (None: not found)
        self.autopilot = None  #: its HEARTBEAT's MAV_AUTOPILOT (12 PX4, 3 ArduPilot)
        self.vehicle_type = None  #: its HEARTBEAT's MAV_TYPE
        self.origin = None  #: (lat, lon) [deg] of the vehicle's first GLOBAL_POSITION_INT fix
        self.crc_failures = 0
        self.unknown_ids = 0
        self.undecodable = 0  #: frames with a good CRC that pymavlink could not unpack
        self.damaged_bytes = 0
        self._chunks: dict = {}
        self._param_last: dict = {}

    # ---- what the analyzer's decoders use ----
    def decoder_for(self, channel: Channel):
        return lambda data: data  # already a dict of the message's fields

    def batch_decoder_for(self, channel: Channel):
        """A batch of messages (dicts) -> one numpy structured array (float fields; arrays as sub-arrays)."""
        import numpy as np

        def decode(batch):
            first = batch[0]
            names = [k for k, v in first.items() if not isinstance(v, (bytes, str))]
            dtype = [(k, "f8", (len(first[k]),)) if isinstance(first[k], (list, tuple)) else (k, "f8") for k in names]
            return np.array([tuple(d[k] for k in names) for d in batch], dtype=dtype)
        return decode

    def fields_of(self, channel: Channel) -> list[tuple[str, str]]:
        cls = self._class_named(channel.type_name.partition("/")[2])
        if cls is None:
            return []
        out = []
        for name, typ in zip(cls.fieldnames, cls.fieldtypes):
            n = cls.array_lengths[cls.ordered_fieldnames.index(name)] if name in cls.ordered_fieldnames else 0
            out.append((f"{name}[{n}]" if n and typ != "char" else name, f"{typ}[{n}]" if n else typ))
        return out

    def _class_named(self, name: str):
        mav = _dialect()
        return getattr(mav, f"MAVLink_{name.lower()}_message", None)

    # ---- reading ----
    def _records(self, f, stop_at: int | None = None):
        """(file offset, prefix [us], frame bytes, msgid, sys, comp) of every record with a good CRC, in file
        order; damage is skipped (counted, warned) and the loop resyncs on the next good record."""
        mav = _dialect()
        crc = mav.x25crc
        known = mav.mavlink_map
        buf = b""
        base = pos = 0
        eof = False
        resync_from = None  # file offset where a damaged stretch began
        damage_reports = 0
        while True:
            left = len(buf) - pos
            if left < MAX_RECORD and not eof:
                chunk = f.read(BLOCK)
                if not chunk:
                    eof = True
                buf = buf[pos:] + chunk
                base += pos
                pos = 0
                left = len(buf)
                self.bytes_read = base
                if stop_at is not None and base >= stop_at:
                    return
            if left <= 0:
                break
            good = False
            prefix = _plausible_prefix(buf, pos)
            if prefix is not None:
                fs = _frame_size(buf, pos + PREFIX_BYTES, left - PREFIX_BYTES)
                if fs > 0 and PREFIX_BYTES + fs > left:
                    if eof:
                        self.warn(f"the last record (at byte {base + pos}) is cut short: {left} of "
                                  f"{PREFIX_BYTES + fs} bytes (a truncated file)")
                        self.damaged_bytes += left
                        break
                    continue  # more to read (cannot happen: a block holds a record)
                if fs > 0:
                    s = pos + PREFIX_BYTES
                    frame = buf[s:s + fs]
                    v2 = frame[0] == MAGIC_V2
                    msgid = (frame[7] | frame[8] << 8 | frame[9] << 16) if v2 else frame[5]
                    sysid, compid = (frame[5], frame[6]) if v2 else (frame[3], frame[4])
                    cls = known.get(msgid)
                    end = s + 10 + frame[1] if v2 else s + 6 + frame[1]
                    if cls is not None and crc(buf[s + 1:end] + bytes((cls.crc_extra,))).crc == \
                            (buf[end] | buf[end + 1] << 8):
                        good = True
                    elif resync_from is None:
                        # a bad frame in a good stretch: when a record follows where this one ends, only this one
                        # is skipped (a CRC failure, or a message this dialect lacks: no CRC_EXTRA to check it by)
                        nxt = pos + PREFIX_BYTES + fs
                        if nxt >= len(buf) and eof or _plausible_prefix(buf, nxt) is not None or \
                                len(buf) - nxt < PREFIX_BYTES + 1 and not eof:
                            if cls is None:
                                self.unknown_ids += 1
                            else:
                                self.crc_failures += 1
                            pos = nxt
                            continue
            if good:
                if resync_from is not None:
                    skipped = base + pos - resync_from
                    self.damaged_bytes += skipped
                    damage_reports += 1
                    if damage_reports <= MAX_DAMAGE_WARNINGS:
                        self.warn(f"damaged data: {skipped} bytes from byte {resync_from} skipped "
                                  "(read on at the next good record)")
                    resync_from = None
                yield base + pos, prefix, frame, msgid, sysid, compid, cls
                pos += PREFIX_BYTES + fs
                continue
            # damage: look for the next offset where a plausible prefix and a frame magic start
            if resync_from is None:
                resync_from = base + pos
            pos += 1
            while True:
                limit = len(buf) - PREFIX_BYTES
                if pos >= limit:
                    if eof:
                        pos = len(buf)
                    break  # (not at the end: the next block is read, from pos on)
                cands = [x for x in (buf.find(b"\xfd", pos + PREFIX_BYTES), buf.find(b"\xfe", pos + PREFIX_BYTES))
                         if x >= 0]
                if not cands:
                    pos = limit
                    continue
                p = min(cands) - PREFIX_BYTES
                if _plausible_prefix(buf, p) is not None:
                    pos = p
                    break
                pos = p + 1
        if resync_from is not None:
            skipped = base + len(buf) - resync_from
            self.damaged_bytes += skipped
            damage_reports += 1
            if damage_reports <= MAX_DAMAGE_WARNINGS:
                self.warn(f"damaged data: the last {skipped} bytes (from byte {resync_from}) hold no good record")
        if damage_reports > MAX_DAMAGE_WARNINGS:
            self.warn(f"{damage_reports - MAX_DAMAGE_WARNINGS} further damaged stretches not listed")
        self.bytes_read = self.size

    def _first_pass(self, f) -> tuple:
        """Which source is the vehicle, and the first offset of its clock (prefix - its first clock message's
        time_boot_ms), from the file's first :data:`PREPASS_BYTES` (stops as soon as both are known)."""
        mav = _dialect()
        parser = mav.MAVLink(None)
        fallback = None
        clocks: dict = {}  # source -> the offset of its first clock message
        first_prefix = None
        hb_cls = mav.MAVLink_heartbeat_message
        saved = (self.crc_failures, self.unknown_ids, self.damaged_bytes, list(self.warnings), set(self._warned))
        for _, prefix, frame, msgid, sysid, compid, cls in self._records(f, stop_at=PREPASS_BYTES):
            if first_prefix is None:
                first_prefix = prefix
            src = (sysid, compid)
            if self.vehicle is None and cls is hb_cls:
                m = self._decode(parser, frame)
                if m is not None and m.autopilot != MAV_AUTOPILOT_INVALID and \
                        m.type not in (MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER):
                    self.vehicle, self.autopilot, self.vehicle_type = src, m.autopilot, m.type
            elif cls.msgname in CLOCK_MESSAGES and src not in clocks and len(clocks) < 256:
                if fallback is None:
                    fallback = src
                m = self._decode(parser, frame)
                st = _stamp_us(m) if m is not None else None
                if st is not None:
                    clocks[src] = prefix - st
            if self.vehicle is not None and self.vehicle in clocks:
                break
        self.crc_failures, self.unknown_ids, self.damaged_bytes, self.warnings, self._warned = saved
        if self.vehicle is None and fallback is not None:
            self.vehicle = fallback
            self.notes.append(f"no autopilot HEARTBEAT in the first {PREPASS_BYTES >> 20} MiB: system "
                              f"{fallback[0]} component {fallback[1]} (the first to send the vehicle's state) "
                              "taken as the vehicle")
        return first_prefix, clocks.get(self.vehicle)

    @staticmethod
    def _decode(parser, frame):
        try:
            return parser.decode(bytearray(frame))
        except Exception:
            return None

    def _messages(self):
        mav = _dialect()
        parser = mav.MAVLink(None)
        with open_regular(self.path, "log") as f:
            first_prefix, offset0 = self._first_pass(f)
            f.seek(0)
            vehicle = self.vehicle
            clock = _Clock()
            boot = offset0 is not None
            if boot:
                self.start_ns = (first_prefix - offset0) * 1000
                self.start_label = ("the tlog's first record (where the recording began), on the autopilot's "
                                    "boot clock")
            else:
                self.time_label = "the tlog's receive times (the autopilot sends no stamped message)"
                if first_prefix is not None:
                    self.start_ns = first_prefix * 1000
                    self.start_label = "the tlog's first record (where the recording began)"
                if vehicle is not None:
                    self.notes.append("the autopilot sends no time_boot_ms / time_usec stamp in the first "
                                      f"{PREPASS_BYTES >> 20} MiB: every message is timed by the tlog's receive time")
            self.profile = "MAVLink telemetry log"
            yaw = math.nan
            foreign: set = set()  # the vehicle's message types whose stamps are on another clock
            last_seq = None
            seq_gaps = 0
            last_offset = offset0
            v1 = v2 = 0
            try:
                for _, prefix, frame, msgid, sysid, compid, cls in self._records(f):
                    if frame[0] == MAGIC_V2:
                        v2 += 1
                        hdr = 10
                    else:
                        v1 += 1
                        hdr = 6
                    own = (sysid, compid) == vehicle
                    if own:  # the vehicle's sequence numbers: a gap is frames it sent that the log lacks
                        seq = frame[4] if hdr == 10 else frame[2]
                        d = 1 if last_seq is None else (seq - last_seq) & 0xFF
                        if 0 < d < 128:
                            seq_gaps += d - 1
                            last_seq = seq
                        elif d >= 128 and seq_gaps:  # a frame that arrived late: it was counted missing
                            seq_gaps -= 1
                    name = cls.msgname
                    inst = 0
                    if own and cls.instance_field is not None and cls.instance_offset is not None:
                        # a multi-instance message (BATTERY_STATUS's id): its instance byte, read from the payload
                        # (MAVLink 2 trims trailing zeros)
                        k = hdr + cls.instance_offset
                        inst = frame[k] if k < hdr + frame[1] else 0
                    key = (name, sysid, compid, inst)
                    ch = self.channels.get(key)
                    if ch is None:
                        ch = self._channel(key, name, sysid, compid, own, inst)
                    m = None
                    keeps_clock = own and boot and name in CLOCK_MESSAGES
                    if ch.wanted or keeps_clock or name == "STATUSTEXT" or own and name == "PARAM_VALUE":
                        m = self._decode(parser, frame)
                        if m is None:
                            self.undecodable += 1
                            continue
                    # the time: the vehicle's own stamp, else the tlog time on the vehicle's clock
                    st = _stamp_us(m) if (m is not None and own and boot) else None
                    if st is not None and keeps_clock:
                        clock.stamped(prefix, st)
                        last_offset = clock.offset
                        t_us = st
                    elif boot:
                        t_us = prefix - last_offset
                        if st is not None:
                            if abs(st - t_us) <= STAMP_TOLERANCE_US:
                                t_us = st
                            else:
                                foreign.add(name)
                    else:
                        t_us = prefix
                    t_ns = t_us * 1000
                    if m is not None:
                        if own and name == "ATTITUDE":
                            yaw = float(m.yaw)
                        elif own and name == "PARAM_VALUE":
                            self._param(m, t_ns)
                        elif name == "STATUSTEXT":
                            self._statustext(m, t_ns, own, sysid, compid)
                    data = None
                    if ch.wanted and m is not None:
                        data = {k: getattr(m, k) for k in cls.fieldnames}
                        if name == "LOCAL_POSITION_NED":
                            data["_yaw"] = yaw
                        elif name == "GLOBAL_POSITION_INT" and own:
                            self._local(data)
                    yield ch, t_ns, data
            finally:
                self._flush_text()
                self._order_channels()
                self._report(v1, v2, clock)
                if seq_gaps:
                    plural = "s" if seq_gaps > 1 else ""
                    self.notes.append(f"the vehicle's sequence numbers skip {seq_gaps} frame{plural}: sent but not "
                                      "in the log (a lossy link, or damage to the file)")
                if foreign:
                    names = sorted(foreign)
                    self.notes.append(f"stamps not on the autopilot's boot clock ({', '.join(names[:8])}"
                                      f"{', ...' if len(names) > 8 else ''}): those messages timed by the tlog")

    def _channel(self, key, name, sysid, compid, own, inst=0):
        if own:
            topic = name if not inst else f"{name}[{inst}]"
            typ = f"mavlink/{name}"
        else:
            topic = f"{name}[sys{sysid}]" if compid == 1 else f"{name}[sys{sysid}:{compid}]"
            typ = f"mavlink-other/{name}"
        return self.add_channel(key, Channel(topic=topic, type_name=typ, encoding="mavlink",
                                             schema_encoding="mavlink", schema_data=name.encode()))

    def _order_channels(self) -> None:
        """The vehicle's channels first (then the others, each in the order first seen)."""
        if self.vehicle is None:
            return
        own = {k: c for k, c in self.channels.items() if c.type_name.startswith("mavlink/")}
        self.channels = {**own, **{k: c for k, c in self.channels.items() if k not in own}}

    def _report(self, v1: int, v2: int, clock: _Clock) -> None:
        if self.crc_failures:
            self.warn(f"{self.crc_failures} frames failed their CRC check: skipped")
        if self.undecodable:
            self.warn(f"{self.undecodable} frames pymavlink could not unpack: skipped")
        if self.unknown_ids:
            self.warn(f"{self.unknown_ids} frames of message ids the MAVLink dialect (ardupilotmega) does not "
                      "know: skipped")
        if clock.reboots:
            self.warn(f"the autopilot's boot clock went back {clock.reboots} time(s) (a reboot): times restart there")
        if self.vehicle is None:
            self.notes.append("no vehicle found (no autopilot HEARTBEAT, no vehicle state): no channel maps to "
                              "signals")
        else:
            ap = {MAV_AUTOPILOT_PX4: "PX4", MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot"}.get(self.autopilot,
                                                                                       f"autopilot {self.autopilot}")
            self.notes.append(f"tlog: the vehicle is system {self.vehicle[0]} component {self.vehicle[1]} ({ap}); "
                              f"{v2} MAVLink 2 and {v1} MAVLink 1 frames")

    def _local(self, d: dict) -> None:
        lat, lon = d.get("lat", 0) * 1e-7, d.get("lon", 0) * 1e-7
        if self.origin is None and (d.get("lat"), d.get("lon")) != (0, 0) and abs(lat) <= 90 and abs(lon) <= 180:
            self.origin = (lat, lon)
            self.notes.append(f"GLOBAL_POSITION_INT: positions about the first fix ({lat:.7f}, {lon:.7f}) of the log")
        d["_lat0"], d["_lon0"] = self.origin or (math.nan, math.nan)

    def _param(self, m, t_ns: int) -> None:
        name = m.param_id.decode("utf-8", "replace") if isinstance(m.param_id, bytes) else str(m.param_id)
        name = name.split("\0", 1)[0]
        if not name:
            return
        value = float(m.param_value)
        fmt = PARAM_INT_FORMATS.get(int(m.param_type))
        if fmt is not None:
            if self.autopilot == MAV_AUTOPILOT_PX4:  # bytewise: the integer's bytes in the float's
                value = struct.unpack(fmt, _F32.pack(value)[:struct.calcsize(fmt)])[0]
            elif math.isfinite(value):
                value = int(value)
        last = self._param_last.get(name)
        if last is None:
            self.set_param(name, value)
        elif last != value and not (last != last and value != value):
            self.set_param(name, value, t_ns)
        self._param_last[name] = value

    def _statustext(self, m, t_ns: int, own: bool, sysid: int, compid: int) -> None:
        text = m.text.decode("utf-8", "replace") if isinstance(m.text, bytes) else str(m.text)
        level = SEVERITY.get(int(m.severity), f"severity {int(m.severity)}")
        if not own:
            text = f"[sys{sysid}:{compid}] {text}"
        tid = int(getattr(m, "id", 0) or 0)
        if tid:  # MAVLink 2: a long text in chunks of one id; the last chunk is shorter than 50 characters
            key = (sysid, compid, tid)
            parts = self._chunks.setdefault(key, [t_ns, level, []])
            parts[2].append(text)
            if len(text) >= 50 and len(parts[2]) < MAX_TEXT_CHUNKS:
                return
            del self._chunks[key]
            self.add_log_message(parts[0], parts[1], "".join(parts[2]))
            return
        self.add_log_message(t_ns, level, text)

    def _flush_text(self) -> None:
        for t_ns, level, parts in self._chunks.values():
            self.add_log_message(t_ns, level, "".join(parts))
        self._chunks.clear()


def _stamp_us(m) -> int | None:
    """A message's own time since boot [us]: ``time_boot_ms``, or ``time_usec`` when it is one (0 there: not set)."""
    v = getattr(m, "time_boot_ms", None)
    if isinstance(v, int) and v >= 0:
        return v * 1000
    v = getattr(m, "time_usec", None)
    if isinstance(v, int) and 0 < v < MAX_BOOT_US:
        return v
    return None
