"""ArduPilot DataFlash logs, binary (``.bin``) and text (``.log``), read through pymavlink's DFReader.

The binary format is self-describing: every message is ``0xA3 0x95 <type>`` + a packed body, and ``FMT``
messages (type 128) give each type's name, length, format characters and column names (``FMTU`` adds
units, multipliers and the instance column, ``#``). The text form is one message per line,
``NAME, v1, v2, ...``, after ``FMT, ...`` lines. DFReader applies the format's multipliers (centidegrees
``c``/``C`` to degrees, ``L`` 1e-7 to degrees of latitude/longitude).

Guarding pymavlink: DFReader maps the whole file, indexes every message before the first is returned,
recurses once per damaged message and prints to stdout/stderr. So the file's size is checked against
``limits.total_bytes`` before it is handed over, its prints are captured (reported as warnings, counted),
a failure inside it (a recursion on a long damaged stretch, a struct error) ends the read with a warning
and keeps what was read, and the records limit is the base's. A message is at most 255 bytes (the format
has a one-byte length), so ``message_bytes`` cannot be crossed.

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

    # ---- what the analyzer's decoders use ----
    def decoder_for(self, channel: Channel):
        return lambda data: data  # already a dict of the message's columns

    def fields_of(self, channel: Channel) -> list[tuple[str, str]]:
        return self.fields.get(channel.type_name.partition("/")[2], [])

    def _messages(self):
        from pymavlink import DFReader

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
                r = (DFReader.DFReader_text if self.text else DFReader.DFReader_binary)(os.fspath(self.path))
        except (MemoryError, RecursionError) as e:
            raise UnreadableLogError(f"{self.path}: pymavlink could not index the DataFlash log "
                                     f"({type(e).__name__})") from None
        except Exception as e:
            raise UnreadableLogError(f"{self.path}: not a readable DataFlash log ({type(e).__name__}: "
                                     f"{str(e)[:200]})") from None
        last_t = 0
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
                if name in META:
                    continue
                cols = m._fieldnames
                t = getattr(m, "TimeUS", None) if "TimeUS" in fmt.colhash else None
                if isinstance(t, (int, float)) and t == t and 0 <= t < 1 << 62:
                    last_t = int(t)
                ifield = fmt.instance_field or next((c for c in INSTANCE_COLUMNS if c in fmt.colhash), None)
                inst = getattr(m, ifield, 0) if ifield else 0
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
                    data = {c: getattr(m, c) for c in cols}
                    if name == "POS":
                        self._local(data)
                yield ch, last_t * 1000, data
        finally:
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

    def _local(self, d: dict) -> None:
        """Gives a POS message the log's origin (its first fix): ``_lat0``, ``_lon0`` [deg]."""
        lat, lon = d.get("Lat"), d.get("Lng")
        if self.origin is None and isinstance(lat, (int, float)) and isinstance(lon, (int, float)) \
                and (lat, lon) != (0, 0) and abs(lat) <= 90 and abs(lon) <= 180:
            self.origin = (float(lat), float(lon))
            self.notes.append(f"POS: positions about the first fix ({lat:.7f}, {lon:.7f}) of the log")
        d["_lat0"], d["_lon0"] = self.origin or (float("nan"), float("nan"))
