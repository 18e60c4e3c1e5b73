"""ArduPilot DataFlash logs, binary (``.bin``) and text (``.log``), read through pymavlink's DFReader.

The binary format is self-describing: every message is ``0xA3 0x95 <type>`` + a packed body, and ``FMT``
messages (type 128) give each type's name, length, format characters and column names (``FMTU`` adds
units, multipliers and the instance column, ``#``). The text form is one message per line,
``NAME, v1, v2, ...``, after ``FMT, ...`` lines. DFReader applies the format's multipliers (centidegrees
``c``/``C`` to degrees, ``L`` 1e-7 to degrees of latitude/longitude).

Guarding pymavlink: DFReader maps the whole file, indexes every message before the first is returned,
steps over damage one byte per Python step, recurses once per damaged message and prints to stdout/stderr.
So the file's size is checked against ``limits.total_bytes`` before it is handed over, its prints are
captured (reported as warnings, counted), and it is read through a guarded subclass (:func:`_guarded`):
damage is stepped over with C-speed and vectorised searches to exactly where pymavlink's own loop would
stop (O(file size) with small constants, reported as a count of stretches and bytes), its recursion is a
loop, and a text row with a value its column cannot take (``nan``/``inf`` in an integer column) loses that
row, not the file. Anything else failing inside it ends the read with a warning and keeps what was read;
the records limit is the base's. A message is at most 255 bytes (the format has a one-byte length), so
``message_bytes`` cannot be crossed.

The log's zero (``start_ns``) is its first ``TimeUS``, where pymavlink's clock counts from. ``PARM``
messages give the parameters (the first value of a name is its start value, later ones changes; ``Default``
where logged), ``MSG`` the log's text messages (level INFO unless the text starts with a level's name).

One channel per message name and instance: instance 0 (or a message without an instance column) is the
name (``XKF1``), instance ``k > 0`` is ``XKF1[k]``; the instance is FMTU's ``#`` column, else EKF's core
``C``, else ``Instance``/``Inst``. Time = each message's own ``TimeUS`` [us since boot]; a message without
one (FMT, PARM of old logs) takes the last seen. ``POS`` messages get the log's origin, its first fix
(``_lat0``, ``_lon0``), for the projection to metres. Data stay in ArduPilot's frames (NED, degrees): the
analyzer converts them where it maps them to signals (quadpath.analysis.frames).
"""
from __future__ import annotations

import contextlib
import io
import os

from ..errors import LimitExceeded, UnreadableLogError
from .base import Channel, LogReader, register_reader
from .files import open_regular

BINARY_MAGIC = b"\xa3\x95\x80"
#: Messages that describe the log rather than the vehicle (not channels).
META = frozenset({"FMT", "FMTU", "UNIT", "MULT"})
#: Instance columns tried when FMTU names none.
INSTANCE_COLUMNS = ("C", "Instance", "Inst", "I")
#: Lines of pymavlink's own output kept as warnings.
MAX_CAPTURED = 5
#: Damaged stretches and bad rows reported one by one; further ones are only counted.
MAX_DAMAGE_WARNINGS = 5
#: Levels a DataFlash MSG text may start with (ArduPilot's MSG has no level field: INFO otherwise).
MSG_LEVELS = {"EMERGENCY": "EMERGENCY", "ALERT": "ALERT", "CRITICAL": "CRITICAL", "ERROR": "ERROR",
              "WARNING": "WARNING", "NOTICE": "NOTICE", "INFO": "INFO", "DEBUG": "DEBUG", "CRIT": "CRITICAL",
              "ERR": "ERROR", "WARN": "WARNING"}
#: DataFlash format character -> type name (for --info).
FORMAT_TYPES = {
    "a": "int16[32]", "b": "int8", "B": "uint8", "g": "float16", "h": "int16", "H": "uint16", "i": "int32",
    "I": "uint32", "f": "float", "n": "char[4]", "N": "char[16]", "Z": "char[64]", "c": "int16 x 0.01",
    "C": "uint16 x 0.01", "e": "int32 x 0.01", "E": "uint32 x 0.01", "L": "int32 x 1e-7 (deg)", "d": "double",
    "M": "uint8 (mode)", "q": "int64", "Q": "uint64",
}


class _Capture(io.StringIO):
    """pymavlink's prints, kept (bounded) instead of shown."""

    def __init__(self):
        super().__init__()
        self.lines = 0

    def write(self, s):
        if self.lines < 1000 and s.strip():
            self.lines += s.count("\n") or 1
            return super().write(s)
        return len(s)


@contextlib.contextmanager
def _fd_capture(cap: _Capture, limit: int = 1 << 16):
    """Captures what is written to file descriptors 1 and 2 (pymavlink's C indexer prints there) into
    ``cap`` (its first ``limit`` bytes)."""
    import sys
    import tempfile

    for s in (sys.stdout, sys.stderr):
        try:
            s.flush()
        except (OSError, ValueError):
            pass
    saved = []
    with tempfile.TemporaryFile() as tmp:
        try:
            for fd in (1, 2):
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(tmp.fileno(), fd)
                except OSError:
                    pass
            yield
        finally:
            for fd, old in saved:
                os.dup2(old, fd)
                os.close(old)
            tmp.seek(0)
            cap.write(tmp.read(limit).decode("utf-8", "replace"))


#: Messages and columns pymavlink's clock setup reads (the guard converts them in the parse, where a bad value
#: drops the row; every other column is converted, and a bad row dropped, by the reader).
_CLOCK_TYPES = frozenset({"GPS", "GPS2", "TIME"})
_CLOCK_COLUMNS = ("TimeUS", "TimeMS")


class _Skip(Exception):
    """Raised inside pymavlink's parse where it would recurse to the next message: the caller's loop goes on."""


_GUARDED: dict = {}


def _guarded(kind: str):
    """pymavlink's DFReader_binary / DFReader_text with their costs bounded (issue 21), built once.

    - Damage is stepped over in O(its length) with C-speed searches (``bytes.find`` for the next header of a
      known type, exactly where pymavlink's own byte-by-byte loop would stop), not one Python step per byte.
    - pymavlink recurses once per unparsable message (a RecursionError on a long damaged stretch): the
      recursion is turned into a loop.
    - A text row with a value its column's type cannot take (``nan`` or ``inf`` in an integer column, a
      number that is not one) loses that row, not the file; a line that is not UTF-8 too.
    Nothing else of pymavlink is changed: the messages, their values and the index are its own."""
    cls = _GUARDED.get(kind)
    if cls is not None:
        return cls
    try:
        from pymavlink import DFReader
    except ImportError:
        raise ImportError("reading a DataFlash log needs the pymavlink package: pip install pymavlink",
                          name="pymavlink") from None

    base = DFReader.DFReader_binary if kind == "binary" else DFReader.DFReader_text

    class Guarded(base):
        def __init__(self, filename):
            self.qp_bad_rows = 0  # rows dropped (a bad value, an unreadable line)
            self.qp_bad_text = []  # the first few, for the warnings
            self.qp_skipped = 0  # damaged stretches stepped over
            self.qp_skipped_bytes = 0
            self.qp_skipped_lines = 0  # text lines of no known type (pymavlink skips them silently)
            self._qp_depth = 0
            self._qp_indexing = False
            super().__init__(filename)

        def init_arrays(self, progress_callback=None):  # the text reader's index: one parse per new type
            self._qp_indexing = True
            mapped = self.data_map
            self.data_map = _TypeNameSafe(mapped)  # a line starting with bytes that are not UTF-8: skipped
            try:
                super().init_arrays(progress_callback)
            finally:
                self.data_map = mapped
                self._qp_indexing = False

        def _parse_next(self):
            if self._qp_depth:  # pymavlink recursing to the next message: unwind to the loop below
                raise _Skip
            self._qp_depth = 1
            try:
                while True:
                    if kind == "binary":
                        self._qp_resync()
                    elif not self._qp_indexing:
                        self._qp_skip_lines()
                    start = self.offset
                    try:
                        return super()._parse_next()
                    except _Skip:
                        pass
                    except (ValueError, OverflowError, TypeError, IndexError, KeyError, UnicodeError,
                            AttributeError) as e:
                        self._qp_bad(start, e)
                    if self._qp_indexing:  # the index asks for one message at a given offset, not the next
                        return None
            finally:
                self._qp_depth = 0

        def _qp_bad(self, start, e):
            self.qp_bad_rows += 1
            if len(self.qp_bad_text) < MAX_DAMAGE_WARNINGS:
                self.qp_bad_text.append(f"at byte {start}: {type(e).__name__}: {str(e)[:80]}")
            if self.offset > start:
                return
            if kind == "binary":  # pymavlink stopped where it began: one byte on, the resync does the rest
                self.offset = start + 1
                self.remaining = self.data_len - self.offset
            else:  # before the end of the line (not UTF-8): step over the line
                end = self.data_map.find(b"\n", start)
                self.offset = self.data_len if end < 0 else end + 1

        def _qp_resync(self):
            """Moves to the next header of a known type when the offset is not at one (pymavlink would walk
            there byte by byte, printing a line per stretch)."""
            data, off = self.data_map, self.offset
            n = self.data_len
            if n - off < 3 or (data[off] == 0xA3 and data[off + 1] == 0x95 and data[off + 2] in self.formats):
                return
            start = off
            for _ in range(8):  # a short stretch: a few C-speed searches
                off = data.find(b"\xa3\x95", off + 1)
                if off < 0 or n - off < 3:
                    off = n
                    break
                if data[off + 2] in self.formats:
                    break
            else:  # a long one (headers of unknown types, a train of them): vectorised, in growing windows
                off = _next_header(data, off + 1, n, self.formats)
            self.qp_skipped += 1
            self.qp_skipped_bytes += off - start
            self.offset, self.remaining = off, n - off

        def _qp_skip_lines(self):
            """Steps over the lines pymavlink would skip (fewer than two fields, or a type it has no FMT for),
            read as it reads them, without a parse (and a recursion) per line: a block of lines at a time."""
            data, n, formats = self.data_map, self.data_len, self.formats
            delim = self.delimiter.encode()
            off = self.offset
            block = 256  # the next line first (a good log: one line, then the parse), more when skipping
            while 0 <= off < n:
                lines = data[off:off + block].split(b"\n")
                if off + block < n:  # the block's last line may go on in the next block
                    lines.pop()
                block = min(block * 16, 1 << 20)
                if not lines:  # one line longer than the block
                    end = data.find(b"\n", off)
                    lines = [data[off:n if end < 0 else end]]
                for ln in lines:
                    parts = ln.rstrip().split(delim, 1)
                    if len(parts) >= 2:
                        try:
                            if parts[0].decode("utf-8") in formats:
                                self.offset = off
                                return
                        except UnicodeDecodeError:
                            self.offset = off  # pymavlink's parse says what it is
                            return
                        self.qp_skipped_lines += 1  # a blank line is no news
                    off += len(ln) + 1
            self.offset = off

        def _add_msg(self, m):
            if kind == "text":  # the values pymavlink's clock reads outside this parse: a bad one drops the row
                fmt = m.fmt
                for c in (fmt.columns if fmt.name in _CLOCK_TYPES else _CLOCK_COLUMNS):
                    if c in fmt.colhash:
                        getattr(m, c)
            super()._add_msg(m)

    Guarded.__name__ = f"Guarded{base.__name__}"
    _GUARDED[kind] = Guarded
    return Guarded


class _TypeNameSafe:
    """The text log's map as pymavlink's text indexer sees it: the same bytes, except that the 4-byte type
    names it decodes (``data_map[ofs:ofs + 4].decode()``) come back as valid UTF-8 (bad bytes as '?'), so a
    line that does not start with UTF-8 is one more line of no known type, not the end of the file."""

    __slots__ = ("_m",)

    def __init__(self, mapped):
        self._m = mapped

    def __getitem__(self, key):
        got = self._m[key]
        if isinstance(key, slice) and len(got) <= 4:
            try:
                got.decode("utf-8")
            except UnicodeDecodeError:
                return got.decode("utf-8", "replace").encode("ascii", "replace")[:len(got)].ljust(len(got), b"?")
        return got

    def __getattr__(self, name):
        return getattr(self._m, name)

    def __len__(self):
        return len(self._m)


def _next_header(data, off: int, n: int, formats) -> int:
    """The first offset >= ``off`` of ``0xA3 0x95 <type in formats>`` in ``data[:n]`` (``n`` when none), in
    windows that double from 64 KiB to 8 MiB: O(bytes searched)."""
    import numpy as np

    known = np.zeros(256, dtype=bool)
    known[[t for t in formats if isinstance(t, int) and 0 <= t < 256]] = True
    w = 1 << 16
    while off < n - 2:
        a = np.frombuffer(data[off:min(off + w + 2, n)], dtype=np.uint8)
        hit = np.flatnonzero((a[:-2] == 0xA3) & (a[1:-1] == 0x95) & known[a[2:]])
        if hit.size:
            return off + int(hit[0])
        off += len(a) - 2
        w = min(w * 2, 1 << 23)
    return n


def _msg_level(text: str) -> str:
    """The level a DataFlash MSG states by its first word ("Error: ...", "WARNING ..."), else INFO."""
    word = text.lstrip().split(None, 1)[0].rstrip(":!,").upper() if text.strip() else ""
    return MSG_LEVELS.get(word, "INFO")


@register_reader
class DataFlashReader(LogReader):
    """An ArduPilot DataFlash log (binary or text) through pymavlink's DFReader."""

    format = "dataflash"
    extensions = (".bin", ".log")
    time_label = "message stamps (TimeUS)"

    @classmethod
    def detect(cls, path, head):
        if head is None:
            return False
        return head.startswith(BINARY_MAGIC) or head.lstrip(b" \t\r\n\xef\xbb\xbf").startswith(b"FMT,")

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        self.fields: dict[str, list[tuple[str, str]]] = {}
        self.origin = None  #: (lat, lon) [deg] of the first POS fix
        self.text = False
        self._bad = 0

    # ---- what the analyzer's decoders use ----
    def decoder_for(self, channel: Channel):
        return lambda data: data  # already a dict of the message's columns

    def fields_of(self, channel: Channel) -> list[tuple[str, str]]:
        return self.fields.get(channel.type_name.partition("/")[2], [])

    def _messages(self):
        lim = self.limits
        if self.size > lim.total_bytes:
            raise LimitExceeded("total_bytes", self.size, lim.total_bytes,
                                f"{self.path}: a DataFlash log is mapped whole by pymavlink: its size")
        with open_regular(self.path, "log") as f:  # a regular file, readable (DFReader opens it by name)
            head = f.read(64)
        self.text = not head.startswith(BINARY_MAGIC)
        self.profile = "text" if self.text else "binary"
        cap = _Capture()
        try:
            with _fd_capture(cap), contextlib.redirect_stdout(cap), contextlib.redirect_stderr(cap):
                r = _guarded("text" if self.text else "binary")(os.fspath(self.path))
        except ImportError:  # pymavlink missing: _guarded's one line names it
            raise
        except (MemoryError, RecursionError) as e:
            raise UnreadableLogError(f"{self.path}: pymavlink could not index the DataFlash log "
                                     f"({type(e).__name__})") from None
        except Exception as e:
            raise UnreadableLogError(f"{self.path}: not a readable DataFlash log ({type(e).__name__}: "
                                     f"{str(e)[:200]})") from None
        last_t = 0
        # counted once: in the read below
        r.qp_bad_rows, r.qp_bad_text, r.qp_skipped, r.qp_skipped_bytes, r.qp_skipped_lines = 0, [], 0, 0, 0
        try:
            while True:
                try:
                    with contextlib.redirect_stdout(cap), contextlib.redirect_stderr(cap):
                        m = r.recv_msg()
                except RecursionError:
                    self.warn("a long damaged stretch pymavlink could not step over: read stopped there")
                    break
                except Exception as e:
                    self.warn(f"pymavlink stopped on damaged data ({type(e).__name__}: {str(e)[:120]}): "
                              "read stopped there")
                    break
                if m is None:
                    break
                self.bytes_read = getattr(r, "offset", 0)
                fmt = m.fmt
                name = fmt.name
                t = getattr(m, "TimeUS", None) if "TimeUS" in fmt.colhash else None
                if isinstance(t, (int, float)) and t == t and 0 <= t < 1 << 62:
                    last_t = int(t)
                    if self.start_ns is None:  # the log's zero: its first TimeUS (FMTU's too), as pymavlink's
                        self.start_ns, self.start_label = last_t * 1000, "first TimeUS of the log"  # clock has it
                if name in META:
                    continue
                cols = m._fieldnames
                values = None
                if self.text:  # every value converted here, wanted or not: a bad one loses the row in any read
                    try:
                        values = {c: getattr(m, c) for c in cols}
                    except (ValueError, OverflowError, TypeError) as e:
                        self._bad_row(f"{name}: {type(e).__name__}: {str(e)[:80]}")
                        continue
                get = values.get if values is not None else (lambda c, d=None: getattr(m, c, d))
                if name == "PARM":  # the first value of a name is its start value, later ones changes
                    pname, value = get("Name"), get("Value")
                    if isinstance(pname, str) and pname and isinstance(value, (int, float)):
                        self.set_param(pname, float(value), last_t * 1000)
                        default = get("Default") if "Default" in fmt.colhash else None
                        if isinstance(default, (int, float)) and default == default and (
                                pname in self.param_defaults or len(self.param_defaults) < lim.channels):
                            self.param_defaults[pname] = float(default)
                elif name == "MSG":
                    text = get("Message")
                    if isinstance(text, str):
                        self.add_log_message(last_t * 1000, _msg_level(text), text)
                ifield = fmt.instance_field or next((c for c in INSTANCE_COLUMNS if c in fmt.colhash), None)
                inst = get(ifield, 0) if ifield else 0
                inst = inst if isinstance(inst, int) and 0 <= inst < 256 else 0
                key = (name, inst)
                ch = self.channels.get(key)
                if ch is None:
                    ch = self.add_channel(key, Channel(topic=name if inst == 0 else f"{name}[{inst}]",
                                                       type_name=f"dataflash/{name}", encoding="dataflash",
                                                       schema_encoding="dataflash", schema_data=fmt.format.encode()))
                    if name not in self.fields:
                        self.fields[name] = [(c, FORMAT_TYPES.get(k, k)) for c, k in zip(cols, fmt.format)]
                data = None
                if ch.wanted:
                    data = values if values is not None else {c: getattr(m, c) for c in cols}
                    if name == "POS":
                        self._local(data)
                yield ch, last_t * 1000, data
        finally:
            self._damage_report(r)
            with contextlib.redirect_stdout(cap), contextlib.redirect_stderr(cap):
                try:
                    r.close()
                except Exception:
                    pass
            text = cap.getvalue().strip()
            if text:
                lines = text.splitlines()
                for ln in lines[:MAX_CAPTURED]:
                    self.warn(f"pymavlink: {ln.strip()[:200]}")
                if len(lines) > MAX_CAPTURED:
                    self.warn(f"pymavlink: {len(lines) - MAX_CAPTURED} more lines of complaints")

    def _bad_row(self, what: str) -> None:
        self._bad += 1
        if self._bad <= MAX_DAMAGE_WARNINGS:
            self.warn(f"a message with a value its column cannot hold ({what}): that message skipped")

    def _damage_report(self, r) -> None:
        """The damage the guarded pymavlink stepped over, in a few warnings (counted beyond them)."""
        if self._bad > MAX_DAMAGE_WARNINGS:
            self.warn(f"{self._bad} messages with a value their column cannot hold skipped in all", summary=True)
        bad = getattr(r, "qp_bad_rows", 0)
        for t in getattr(r, "qp_bad_text", [])[:MAX_DAMAGE_WARNINGS]:
            self.warn(f"a {'row' if self.text else 'message'} pymavlink cannot read {t}: skipped")
        if bad > MAX_DAMAGE_WARNINGS:
            self.warn(f"{bad} unreadable {'rows' if self.text else 'messages'} skipped in all", summary=True)
        if getattr(r, "qp_skipped_lines", 0):
            self.warn(f"{r.qp_skipped_lines} lines with no known message type (no FMT line for it) skipped",
                      summary=True)
        if getattr(r, "qp_skipped", 0):
            self.warn(f"{r.qp_skipped} damaged stretches ({r.qp_skipped_bytes} bytes) stepped over to the next "
                      "message", summary=True)

    def _local(self, d: dict) -> None:
        """Gives a POS message the log's origin (its first fix): ``_lat0``, ``_lon0`` [deg]."""
        lat, lon = d.get("Lat"), d.get("Lng")
        if self.origin is None and isinstance(lat, (int, float)) and isinstance(lon, (int, float)) \
                and (lat, lon) != (0, 0) and abs(lat) <= 90 and abs(lon) <= 180:
            self.origin = (float(lat), float(lon))
            self.notes.append(f"POS: positions about the first fix ({lat:.7f}, {lon:.7f}) of the log")
        d["_lat0"], d["_lon0"] = self.origin or (float("nan"), float("nan"))
