"""PX4 ULog (``.ulg``), read by quadpath's own bounded, streaming parser of the documented format.

Why not pyulog itself: ``pyulog.ULog`` reads a whole file into memory in one call (every subscribed topic's
data in one buffer), stops at the first damage it cannot skip, and cannot be routed message by message, so
it cannot honour :class:`~quadpath.io.limits.Limits` nor feed the one streaming pass of the analyzer. This
reader follows the same specification (PX4's "ULog File Format" page, which pyulog implements) and the tests
check it against pyulog on the real logs in ``shared/samples/px4`` (same topics, same counts, same values);
``benchmarks/bench_analyze.py`` measures it against pyulog's own read.

The file: a 16-byte header (magic ``ULog\\x01\\x12\\x35``, version, start timestamp [us]), then records of
``uint16 size, uint8 type`` + payload: ``B`` flag bits (appended-data offsets), ``F`` formats
(``name:type field;...``, nested types and ``_padding`` fields), ``I``/``M`` info, ``P``/``Q`` parameters,
``A`` add a subscription (multi instance id, msg id, name), ``R`` remove, ``D`` data (msg id + the packed
struct), ``L``/``C`` logged strings, ``S`` sync, ``O`` dropout (duration [ms]). Everything is little-endian.

Each subscription is one channel; instance 0 is named after its topic (``vehicle_local_position``) and
instance ``k > 0`` is ``topic[k]`` (``battery_status[1]``). A data message's time is its own ``timestamp``
field [us since boot] (ULog has no separate log time). The data stay in PX4's frames (NED, FRD): the
conversion to REP-103 is done where the analyzer maps them to signals (:mod:`quadpath.analysis.frames`).

The log's zero (``start_ns``) is the header's start timestamp, as pyulog's ``start_timestamp``. ``P`` records
of the definitions section (before the first ``A``, ``L`` or ``C`` record, where pyulog ends it) are the
parameters' start values, later ones changes, timed by the latest data timestamp before them (pyulog's
``changed_parameters``); ``Q`` records give defaults (the system's, else the current setup's); ``L`` and
``C`` records are the log's text messages, with pyulog's level names.

Damage (an impossible record size, an unknown type, a data message for an unknown subscription or of the
wrong size, a header claiming bytes past the end) is warned about and skipped: the reader looks for the
next sync record (ULog's 8-byte sync magic) or the next plausible data record, in windows that grow from 64
bytes to vectorised searches (O(the bytes stepped over)), and reads on. Every length is checked against what is left of the
file and against ``self.limits``. Costs are bounded by the file's size, whatever its structure: each format
is laid out once (:class:`TypeCache`), with zero-size types counted as one byte so a type cannot fan out
past the record size limit; a subscription costs a look-up; every record counts against ``records``; subscriptions
over ``channels`` are skipped and counted; ``--info`` lists at most MAX_FIELD_LIST fields a topic.
"""
from __future__ import annotations

import struct

import numpy as np

from ..errors import UlogFormatError
from .base import Channel, LogReader, register_reader
from .files import open_regular

MAGIC = b"ULog\x01\x12\x35"
SYNC_MAGIC = bytes([0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12])
HEADER_SIZE = 16
#: Largest record body the format can hold (its size field is a uint16) [bytes].
MAX_RECORD = 0xFFFF
#: Bytes read per block.
BLOCK = 1 << 22
#: Depth of nested ULog types accepted (PX4's deepest is 2).
MAX_NESTING = 8
#: A timestamp past this is damage, not time [us since boot] (2^52 us: 142 years).
MAX_TIMESTAMP_US = 1 << 52
#: Damaged regions reported one by one; further ones are only counted.
MAX_DAMAGE_WARNINGS = 20

#: ULog field type -> numpy type (little-endian).
TYPES = {"int8_t": "i1", "uint8_t": "u1", "int16_t": "<i2", "uint16_t": "<u2", "int32_t": "<i4",
         "uint32_t": "<u4", "int64_t": "<i8", "uint64_t": "<u8", "float": "<f4", "double": "<f8",
         "bool": "u1", "char": "S1"}

_HDR = struct.Struct("<HB")
_U16 = struct.Struct("<H")
_U64 = struct.Struct("<Q")
_KNOWN_TYPES = frozenset(b"BFIMPQARDLCSO")
#: Fields of all the formats of one log kept (PX4's logs hold 500-1,500): each field costs a few hundred bytes
#: once parsed and laid out, so this bounds the memory formats take (about 50 MB), whatever schema_total_bytes
#: allows; formats past it are skipped with a warning.
MAX_FORMAT_FIELDS = 100_000
#: Dropouts and info keys kept (further ones are counted): each costs a record of a few bytes.
MAX_DROPOUTS = 10_000
MAX_INFO = 1000
#: Characters of one info value kept.
MAX_INFO_TEXT = 4096
#: Fields listed per topic for ``--info``.
MAX_FIELD_LIST = 1000
#: ULog logged-string levels ('0'..'7', syslog's), named as pyulog names them.
LOG_LEVELS = {ord("0"): "EMERGENCY", ord("1"): "ALERT", ord("2"): "CRITICAL", ord("3"): "ERROR",
              ord("4"): "WARNING", ord("5"): "NOTICE", ord("6"): "INFO", ord("7"): "DEBUG"}
#: Parameter value types of 'P' / 'Q' records.
PARAM_TYPES = {"int32_t": struct.Struct("<i"), "float": struct.Struct("<f")}


def parse_format(text: str) -> tuple[str, list[tuple[str, int, str]]]:
    """``"name:type field;type[n] field;..."`` -> (name, [(type, array length or 0, field)])."""
    name, sep, body = text.partition(":")
    if not sep or not name:
        raise UlogFormatError(f"format {text[:40]!r}: no 'name:' prefix")
    fields = []
    for part in body.split(";"):
        part = part.strip()
        if not part:
            continue
        typ, _, fname = part.partition(" ")
        n = 0
        if "[" in typ:
            typ, _, rest = typ.partition("[")
            try:
                n = int(rest.rstrip("]"))
            except ValueError:
                raise UlogFormatError(f"format {name[:64]}: bad array {part[:64]!r}") from None
            if n <= 0:
                raise UlogFormatError(f"format {name[:64]}: bad array length in {part[:64]!r}")
        if not fname or not typ:
            raise UlogFormatError(f"format {name[:64]}: bad field {part[:64]!r}")
        fields.append((typ, n, fname.strip()))
    return name, fields


class TypeCache:
    """The packed numpy dtypes of one log's formats, each laid out once (issue 21: a nested type named by many
    fields, or a topic subscribed many times, must not be laid out again each time).

    A format's *counted size* is the sum of its fields' sizes with a type of zero bytes counted as one byte,
    so it grows with every field however the types nest: the one ``limit`` on it bounds both the record's
    bytes and the number of fields a type fans out to (what ``--info`` lists). Padding stays as bytes so
    the offsets are PX4's. A format that cannot be laid out is remembered as such."""

    def __init__(self, formats: dict, limit: int = 1 << 16):
        self.formats = formats
        self.limit = limit
        self._done: dict = {}  # name -> (dtype, counted size, depth), or an UlogFormatError
        self._open: list[str] = []

    def dtype(self, name: str) -> np.dtype:
        """The dtype of format ``name``; UlogFormatError when it cannot be laid out."""
        got = self.get(name)
        if isinstance(got, UlogFormatError):
            raise UlogFormatError(str(got))  # a new one: a remembered error raised again would grow its traceback
        return got[0]

    def get(self, name: str):
        """(dtype, counted size, depth) of format ``name``, or the UlogFormatError (returned, never raised)."""
        return self._get(name)

    def counted_size(self, name: str) -> int:
        """Bytes of ``name`` with every zero-size type counted as one (0 when it cannot be laid out)."""
        got = self._get(name)
        return 0 if isinstance(got, UlogFormatError) else got[1]

    def _get(self, name: str):
        got = self._done.get(name)
        if got is not None:
            return got
        if name not in self.formats:  # not remembered: any text of the file could be asked for
            return _error(f"format {name[:64]} is not defined")
        top = not self._open
        got = self._build(name)
        if top or not isinstance(got, UlogFormatError) or getattr(got, "intrinsic", False):
            self._done[name] = got  # a failure only seen from a deep start is not this type's own
        return got

    def _build(self, name: str):
        if name in self._open:
            return _error(f"format {name[:64]} contains itself: nested deeper than {MAX_NESTING}, without end", True)
        fields = self.formats[name]
        if len(self._open) > MAX_NESTING:
            return _error(f"format {name[:64]}: nested deeper than {MAX_NESTING}")
        self._open.append(name)
        try:
            return self._layout(name, fields)
        finally:
            self._open.pop()

    def _layout(self, name: str, fields):
        out, seen = [], set()
        counted, depth = 0, 0
        for typ, n, fname in fields:
            if fname in seen:
                return _error(f"format {name[:64]}: field {fname[:64]} twice", True)
            seen.add(fname)
            if typ in TYPES:
                base = np.dtype(TYPES[typ])
                if typ == "char" and n:
                    base, n = np.dtype(f"S{n}"), 0
                size = base.itemsize
            else:
                sub = self._get(typ)
                if isinstance(sub, UlogFormatError):
                    return _error(f"format {name[:64]}: {sub}", getattr(sub, "intrinsic", False))
                base, size = sub[0], max(sub[1], 1)
                depth = max(depth, sub[2] + 1)
            out.append((fname, base, (n,)) if n else (fname, base))
            counted += size * max(n, 1)
            if counted > self.limit:
                return _error(f"format {name[:64]}: larger than {self.limit} bytes "
                              "(every field counted as at least one byte)", True)
        if depth > MAX_NESTING:
            return _error(f"format {name[:64]}: nested deeper than {MAX_NESTING}", True)
        return np.dtype(out), counted, depth


def _error(text: str, intrinsic: bool = False) -> UlogFormatError:
    """An UlogFormatError; ``intrinsic``: the type's own fault, whatever refers to it (so it is remembered)."""
    e = UlogFormatError(text)
    e.intrinsic = intrinsic
    return e


def build_dtype(name: str, formats: dict, depth: int = 0, limit: int = 1 << 16) -> np.dtype:
    """The packed numpy dtype of format ``name`` (nested formats as nested records, padding kept as bytes so
    the offsets are PX4's); UlogFormatError when it cannot be laid out or exceeds ``limit`` bytes (zero-size
    types counted as one byte each). A reader keeps one :class:`TypeCache` instead."""
    return TypeCache(formats, limit).dtype(name)


def trimmed_dtype(dt: np.dtype) -> np.dtype:
    """``dt`` without its trailing ``_padding`` fields (PX4 may omit them from the data)."""
    names = list(dt.names)
    while names and names[-1].startswith("_padding"):
        names.pop()
    if len(names) == len(dt.names):
        return dt
    return np.dtype({"names": names, "formats": [dt.fields[n][0] for n in names],
                     "offsets": [dt.fields[n][1] for n in names],
                     "itemsize": max((dt.fields[n][1] + dt.fields[n][0].itemsize for n in names), default=0)})


def field_list(dt: np.dtype, prefix: str = "", limit: int = 1 << 16) -> list[tuple[str, str]]:
    """[(field path, type)] of a record dtype, for ``--info`` (padding left out), at most ``limit`` of them: an
    array of a nested type is listed element by element, so its length is walked only until the list is
    full, and an element type with no fields (nothing to list) is walked once, not once per element."""
    out: list = []
    _fields(dt, prefix, out, limit)
    return out


def _fields(dt: np.dtype, prefix: str, out: list, limit: int) -> None:
    for n in dt.names:
        if len(out) >= limit:
            return
        if n.startswith("_padding"):
            continue
        sub = dt.fields[n][0]
        shape = sub.shape
        base = sub.base if shape else sub
        if base.names is not None:
            if not shape:
                _fields(base, f"{prefix}{n}.", out, limit)
                continue
            for i in range(shape[0]):
                before = len(out)
                _fields(base, f"{prefix}{n}[{i}].", out, limit)
                if len(out) == before or len(out) >= limit:  # nothing listed (no fields) or full: no more
                    break
            continue
        kind = _type_name(base)
        out.append((f"{prefix}{n}" + (f"[{shape[0]}]" if shape else ""), kind))


_TYPE_NAMES = {np.dtype(v): k for k, v in reversed(list(TYPES.items())) if k != "bool"}


def _type_name(dt: np.dtype) -> str:
    name = _TYPE_NAMES.get(dt)
    if name is not None:
        return name
    if dt.kind == "S":
        return f"char[{dt.itemsize}]"
    return str(dt)


class UlogRecord:
    """One data message: fields by attribute or item (``rec.x``, ``rec["q"][0]``), nested ones too."""

    __slots__ = ("_v",)

    def __init__(self, v):
        self._v = v

    def __getitem__(self, name):
        return _wrap(self._v[name])

    def __getattr__(self, name):
        try:
            return _wrap(self._v[name])
        except (KeyError, ValueError, IndexError):
            raise AttributeError(name) from None

    def __contains__(self, name):
        return name in (self._v.dtype.names or ())

    def __repr__(self):
        return f"UlogRecord({self._v!r})"


def _wrap(v):
    if isinstance(v, np.void) and v.dtype.names:
        return UlogRecord(v)
    if isinstance(v, np.ndarray):
        return v
    return v.item() if hasattr(v, "item") else v


class _Sub:
    __slots__ = ("channel", "dtype", "full", "size", "toff", "name", "format")

    def __init__(self, channel, dtype, full_size, toff, name, fmt):
        self.channel, self.dtype, self.full, self.toff, self.name = channel, dtype, full_size, toff, name
        self.size = dtype.itemsize
        self.format = fmt


@register_reader
class UlogReader(LogReader):
    """A PX4 ULog; one channel per subscription (topic, instance); time = each message's ``timestamp``."""

    format = "ulog"
    extensions = (".ulg",)
    magic = MAGIC
    time_label = "message timestamps (ULog timestamp)"

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self.info: dict[str, object] = {}  #: the I records (sys_name, ver_hw, ...)
        self.dropouts: list[tuple[int, int]] = []  #: (time before it [us], duration [ms]), the first MAX_DROPOUTS
        self.dropout_count = 0
        self.dropout_ms = 0
        self.start_us = 0
        self.formats: dict[str, list] = {}
        self.format_fields = 0  #: fields of the formats kept
        self.corrupt = 0  #: damaged records skipped
        self.subscriptions = 0  #: 'A' records read (counted against the ``records`` limit)
        self.types = TypeCache(self.formats, min(self.limits.message_bytes, MAX_RECORD))
        self._subs_by_key: dict = {}
        self._topic_types: dict = {}  # format name -> (full dtype, trimmed dtype, timestamp offset) or the error
        self._field_lists: dict = {}
        self._subs_gen = 0  # changes with the subscriptions (the resync's size tables follow it)
        self._tables = None

    # ---- what the analyzer's decoders use ----
    def dtype_for(self, channel: Channel) -> np.dtype:
        return self._subs_by_key[channel.key].dtype

    def decoder_for(self, channel: Channel):
        dt = self.dtype_for(channel)
        return lambda data: UlogRecord(np.frombuffer(data, dt, 1)[0])

    def batch_decoder_for(self, channel: Channel):
        """fn(list of payloads) -> structured array (the vectorised path)."""
        dt = self.dtype_for(channel)
        return lambda rows: np.frombuffer(b"".join(rows), dt)

    def fields_of(self, channel: Channel, limit: int = MAX_FIELD_LIST) -> list[tuple[str, str]]:
        """The topic's fields (at most ``limit``), listed once per format however many topics share it."""
        sub = self._subs_by_key[channel.key]
        key = (sub.format, limit)
        got = self._field_lists.get(key)
        if got is None:
            got = self._field_lists[key] = field_list(sub.dtype, limit=limit)
        return list(got)

    # ---- the parse ----
    def _damage(self, what: str, at: int) -> None:
        self.corrupt += 1
        if self.corrupt <= MAX_DAMAGE_WARNINGS:
            self.warn(f"damaged record at byte {at}: {what}; skipped")
        elif self.corrupt == MAX_DAMAGE_WARNINGS + 1:
            self.warn(f"more than {MAX_DAMAGE_WARNINGS} damaged records: further ones only counted")

    def _messages(self):
        self._subs_by_key = {}
        subs: dict[int, _Sub] = {}
        appended: list[int] = []
        record_limit = self.limits.records
        data_n = 0
        with open_regular(self.path, "log") as f:
            head = f.read(HEADER_SIZE)
            if len(head) < HEADER_SIZE or not head.startswith(MAGIC):
                from ..errors import UnreadableLogError

                raise UnreadableLogError(f"{self.path}: ULog header too short or wrong ({len(head)} bytes)")
            self.start_us = _U64.unpack_from(head, 8)[0]
            # the log's zero where pyulog and Flight Review put it; parameter changes and dropouts are timed,
            # as pyulog times them, by the latest data timestamp before them (the start before any data)
            self.start_ns, self.start_label = self.start_us * 1000, "ULog header start_timestamp"
            last_t = self.start_us
            definitions = True  # the definitions section: until the first 'A', 'L' or 'C' record (pyulog's)
            self.profile = f"ULog v{head[7]}"
            off = HEADER_SIZE  # file offset of buf[0]
            buf = f.read(BLOCK)
            p = 0
            first = True
            while True:
                n = len(buf)
                if n - p >= 3:
                    size, typ = _HDR.unpack_from(buf, p)
                    end = p + 3 + size
                else:
                    end = n + 1
                if end > n:
                    self.bytes_read = off + p
                    more = f.read(BLOCK)
                    if not more:
                        if n - p > 8 and not self._plausible(buf, p, size, typ, subs):
                            # a damaged header claiming bytes past the end: records may still follow it
                            self._damage(f"record type 0x{typ:02x} of {size} bytes past the end of the file",
                                         off + p)
                            p = self._resync(buf, p + 1, subs)
                            continue
                        if n - p:
                            self.warn(f"file ends inside a record ({n - p} bytes at the end): truncated")
                        break
                    buf = buf[p:] + more
                    off += p
                    p = 0
                    continue
                at = off + p
                if appended and at + 3 + size > appended[0]:
                    # the record the logger was writing when it appended data: continue at the offset
                    f.seek(appended.pop(0))
                    off = f.tell()
                    buf, p = f.read(BLOCK), 0
                    continue
                if typ == 0x44:  # 'D' data, the bulk: first
                    if size >= 2:
                        sub = subs.get(_U16.unpack_from(buf, p + 3)[0])
                        if sub is not None:
                            plen = size - 2
                            if sub.size <= plen <= sub.full:
                                q = p + 5
                                t = _U64.unpack_from(buf, q + sub.toff)[0]
                                if t > MAX_TIMESTAMP_US:  # a flipped byte: centuries after boot
                                    self._damage(f"data of {sub.name} with timestamp {t} us", at)
                                    p = end
                                    continue
                                ch = sub.channel
                                if t >= last_t:
                                    last_t = t
                                data_n += 1
                                yield ch, t * 1000, (buf[q:q + sub.size] if ch.wanted else None)
                                p = end
                                continue
                            self._damage(f"data of {sub.name} with {plen} bytes (expected {sub.size}"
                                         f"{'' if sub.full == sub.size else f'-{sub.full}'})", at)
                        else:
                            self._damage("data for an unknown subscription", at)
                    else:
                        self._damage("data record too short", at)
                    p = self._resync(buf, p + 1, subs)
                    continue
                if typ not in _KNOWN_TYPES or (size == 0 and typ != 0x53):
                    self._damage(f"unknown record type 0x{typ:02x} or size {size}", at)
                    p = self._resync(buf, p + 1, subs)
                    continue
                body = buf[p + 3:end]
                p = end
                if typ in (0x41, 0x4C, 0x43):
                    definitions = False
                # every record counts against ``records``, not only the data (a subscription, a parameter
                # change or a logged string costs a few bytes each)
                self.budget.records += 1
                if self.budget.records + data_n > record_limit:
                    self.warn(f"stopped after {record_limit} records ({self.budget.records - 1} of them not data, "
                              f"{self.subscriptions} subscriptions): limit records={record_limit} "
                              "(raise it with --limit records=N)", summary=True)
                    break
                try:
                    if typ == 0x41:  # 'A' add subscription
                        self.subscriptions += 1
                        multi, msg_id = body[0], _U16.unpack_from(body, 1)[0]
                        name = body[3:].decode("utf-8", "replace").rstrip("\x00")
                        self._subscribe(subs, multi, msg_id, name, at)
                    elif typ == 0x46 and self.format_fields >= MAX_FORMAT_FIELDS:
                        self.warn(f"formats over {MAX_FORMAT_FIELDS} fields in all: the further ones skipped "
                                  "(their topics with them)")
                    elif typ == 0x46:  # 'F' format
                        fname, fields = parse_format(body.decode("utf-8", "replace"))
                        if fname not in self.formats:
                            if self.format_fields + len(fields) > MAX_FORMAT_FIELDS:
                                self.format_fields = MAX_FORMAT_FIELDS  # full: no further one is parsed
                                self.warn(f"formats over {MAX_FORMAT_FIELDS} fields in all: the further ones "
                                          "skipped (their topics with them)")
                                continue
                            self.budget.keep_schema(len(body), f"ULog format {fname[:64]}")
                            self.formats[fname] = fields
                            self.format_fields += len(fields)
                        elif self.formats[fname] != fields:  # PX4 defines each once: the first is kept, and laid out once
                            self.warn(f"format {fname[:64]} defined again differently: the first definition kept")
                    elif typ == 0x50:  # 'P' parameter: a start value in the definitions, else a change
                        name, value = _param(body)
                        if name is not None:
                            self.set_param(name, value, None if definitions else last_t * 1000)
                    elif typ == 0x51:  # 'Q' parameter default (bit 0: the system's, bit 1: the current setup's)
                        name, value = _param(body[1:])
                        if name is not None and (body[0] & 1 or name not in self.param_defaults) \
                                and (name in self.param_defaults or len(self.param_defaults) < self.limits.channels):
                            self.param_defaults[name] = value
                    elif typ == 0x4C:  # 'L' logged string: level, timestamp [us], text
                        self.add_log_message(_U64.unpack_from(body, 1)[0] * 1000, LOG_LEVELS.get(body[0], "UNKNOWN"),
                                             body[9:])
                    elif typ == 0x43:  # 'C' tagged logged string: level, tag, timestamp [us], text
                        self.add_log_message(_U64.unpack_from(body, 3)[0] * 1000, LOG_LEVELS.get(body[0], "UNKNOWN"),
                                             body[11:])
                    elif typ == 0x52:  # 'R' remove
                        subs.pop(_U16.unpack_from(body, 0)[0], None)
                        self._subs_gen += 1
                    elif typ == 0x4F:  # 'O' dropout
                        ms = _U16.unpack_from(body, 0)[0]
                        self.dropout_count += 1
                        self.dropout_ms += ms
                        if len(self.dropouts) < MAX_DROPOUTS:
                            self.dropouts.append((last_t, ms))
                    elif typ == 0x49:  # 'I' info
                        self._info(body)
                    elif typ == 0x42 and first:  # 'B' flag bits
                        if len(body) >= 40 and body[8] & 1:
                            appended = sorted(o for o in struct.unpack_from("<3Q", body, 16) if o)
                            appended = [o for o in appended if HEADER_SIZE < o < self.size]
                            if appended:
                                self.notes.append("ULog with appended data (flag bits): read at the offsets")
                        unknown = any(body[9:16]) or (body[8] & ~1)
                        if unknown:
                            self.warn("ULog incompatible flag bits this reader does not know: read anyway")
                    # M info, S sync: not needed for the analysis
                except (IndexError, struct.error, ValueError, UnicodeError) as e:
                    self._damage(f"record '{chr(typ)}' unreadable ({type(e).__name__}: {e})", at)
                first = False
                self.bytes_read = off + p
        if self.dropout_count:
            self.notes.append(f"{self.dropout_count} logging dropouts (ULog 'O' records), {self.dropout_ms} ms in "
                              "total: the logger lost data there")
        if self.corrupt:
            self.warn(f"{self.corrupt} damaged records skipped in all", summary=True)

    def _resync(self, buf, p: int, subs) -> int:
        """Where to go on after damage at ``p``: the next sync record or the next plausible data record
        (a known subscription with a payload of its size), whichever comes first in the block; else the
        block's end (the next block goes on from there). Searched in windows that double from 64 bytes (a
        short stretch in Python, a long one vectorised), so the cost is that of the bytes stepped over."""
        end = len(buf) - 5  # a data record's header and msg id must fit
        unpack = _HDR.unpack_from
        w = 64
        while p < end:
            stop = min(p + w, end)
            k = buf.find(SYNC_MAGIC, p, stop + 3 + len(SYNC_MAGIC))
            if k >= 0:
                stop = min(stop, max(k - 3, p))
            if w == 64:
                for q in range(p, stop):
                    size, typ = unpack(buf, q)
                    if typ == 0x44 and size >= 2:
                        sub = subs.get(_U16.unpack_from(buf, q + 3)[0])
                        if sub is not None and sub.size <= size - 2 <= sub.full:
                            return q
            elif stop > p:
                q = self._plausible_data(buf, p, stop, subs)
                if q is not None:
                    return q
            if k >= 0 and k - 3 <= stop:
                return max(k - 3, p)
            p = stop
            w = min(w * 4, 1 << 20)
        return max(p, end)

    @staticmethod
    def _plausible(buf, p: int, size: int, typ: int, subs) -> bool:
        """Whether the header at ``p`` could be a real record cut by the file's end (a log stopped mid-write):
        a known type, and for data a known subscription with a payload of its size."""
        if typ not in _KNOWN_TYPES or size == 0:
            return False
        if typ != 0x44:
            return True
        sub = subs.get(_U16.unpack_from(buf, p + 3)[0]) if size >= 2 else None
        return sub is not None and sub.size <= size - 2 <= sub.full

    def _plausible_data(self, buf, p: int, stop: int, subs):
        """The first q in [p, stop) where a data record of a known subscription with a payload of its size
        starts, vectorised; None when there is none."""
        lo, hi = self._size_tables(subs)
        a = np.frombuffer(buf, np.uint8, count=stop - p + 5, offset=p)
        m = stop - p
        cand = np.flatnonzero(a[2:m + 2] == 0x44)
        if not cand.size:
            return None
        size = a[cand].astype(np.int32) | (a[cand + 1].astype(np.int32) << 8)
        mid = a[cand + 3].astype(np.int32) | (a[cand + 4].astype(np.int32) << 8)
        ok = np.flatnonzero((size - 2 >= lo[mid]) & (size - 2 <= hi[mid]))
        return p + int(cand[ok[0]]) if ok.size else None

    def _size_tables(self, subs):
        """Per msg id, the smallest and largest payload of its subscription (none: an empty range), rebuilt
        only when the subscriptions changed."""
        key = self._subs_gen
        cached = self._tables
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        lo = np.full(65536, 1 << 30, dtype=np.int32)
        hi = np.full(65536, -1, dtype=np.int32)
        for k, v in subs.items():
            lo[k], hi[k] = v.size, v.full
        self._tables = (key, lo, hi)
        return lo, hi

    def _topic_type(self, name: str):
        """(full dtype, dtype without trailing padding, timestamp offset) of a topic's format, laid out once
        per format name (a subscription record is 7 bytes: its cost must not be a layout); or the error."""
        got = self._topic_types.get(name)
        if got is None:
            # a data record's size is a uint16: no topic can be larger than that (self.types' limit)
            got = self.types.get(name)
            if not isinstance(got, UlogFormatError):
                full = got[0]
                ts = full.fields.get("timestamp") if full.fields else None
                if ts is None:
                    got = _error(f"topic {name[:64]}: no timestamp field")
                else:
                    got = (full, trimmed_dtype(full), ts[1])
            if name in self.formats:  # bounded by the formats kept (schema_total_bytes)
                self._topic_types[name] = got
        return got

    def _subscribe(self, subs, multi: int, msg_id: int, name: str, at: int) -> None:
        key = (name, multi)
        sub = self._subs_by_key.get(key)
        if sub is None:  # a topic subscribed again (the same or another msg id) costs a look-up, no more
            got = self._topic_type(name)
            if isinstance(got, UlogFormatError):
                self._damage(f"subscription {name[:64]}: {got}", at)
                return
            full, dt, toff = got
            topic = name if multi == 0 else f"{name}[{multi}]"
            sub = _Sub(None, dt, full.itemsize, toff, topic, name)
            if len(self._subs_by_key) < 2 * self.limits.channels:
                self._subs_by_key[key] = sub  # before add_channel: its routing decision may build a decoder
            sub.channel = self.channels.get(key) or self.add_channel(
                key, Channel(topic=topic, type_name=f"ulog/{name}", encoding="ulog", schema_encoding="ulog",
                             schema_data=name.encode()))
        if subs.get(msg_id) is not sub:
            subs[msg_id] = sub
            self._subs_gen += 1  # the resync's size tables are rebuilt

    def _info(self, body: bytes) -> None:
        klen = body[0]
        key = body[1:1 + klen].decode("utf-8", "replace")
        typ, _, kname = key.partition(" ")
        val = body[1 + klen:]
        if kname not in self.info and len(self.info) >= MAX_INFO:
            return
        if typ.startswith("char["):
            self.info[kname] = val[:MAX_INFO_TEXT].decode("utf-8", "replace").rstrip("\x00")
        elif typ in TYPES and len(val) >= np.dtype(TYPES[typ]).itemsize:
            self.info[kname] = np.frombuffer(val, TYPES[typ], 1)[0].item()
        if kname in ("sys_name", "ver_hw"):
            sysn, hw = self.info.get("sys_name", ""), self.info.get("ver_hw", "")
            self.profile = " ".join(str(x) for x in (sysn, hw) if x)


def _param(body: bytes):
    """(name, value) of a 'P' record's body (``uint8 key length, "type name", value``): int32_t as int, float
    as float; (None, None) for a type a parameter cannot have."""
    klen = body[0]
    typ, _, name = body[1:1 + klen].decode("utf-8", "replace").partition(" ")
    st = PARAM_TYPES.get(typ)
    if st is None or not name:
        return None, None
    return name, st.unpack_from(body, 1 + klen)[0]
