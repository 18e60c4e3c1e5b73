"""ROS message definitions as data, and a decoder for ROS 2 CDR and ROS 1 serialisation that walks them.

A definition found in a log (an MCAP ``ros2msg``/``ros1msg`` schema, a ROS 1 connection header, a rosbag2
``message_definitions`` row) is parsed by rosbags' msg grammar parser, which only returns data; it is
*never* registered into a rosbags typestore, because registering generates Python source from the
definition and executes it. The standard types come from rosbags' built-in stores (definitions shipped
with rosbags, not from a file), as data too. Decoding and the vectorised decoders' layout walk are done
here, bounded: fixed array lengths (multiplied through nesting) are checked when the definition is
loaded, sequence lengths and strings against the message and the limits as it is decoded.
"""
from __future__ import annotations

import functools
import re
import struct
from collections.abc import Sequence

import numpy as np

from ..errors import LimitExceeded, SchemaError, UnsupportedLayout
from .limits import DEFAULT_LIMITS, Limits

_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4
#: Primitive -> (size [bytes], numpy kind).
PRIMITIVES = {
    "bool": (1, "u1"), "byte": (1, "u1"), "char": (1, "u1"), "int8": (1, "i1"), "uint8": (1, "u1"),
    "int16": (2, "i2"), "uint16": (2, "u2"), "int32": (4, "i4"), "uint32": (4, "u4"),
    "int64": (8, "i8"), "uint64": (8, "u8"), "float32": (4, "f4"), "float64": (8, "f8"),
}
_STRUCT_FMT = {"u1": "B", "i1": "b", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "i8": "q", "u8": "Q",
               "f4": "f", "f8": "d"}
#: Deepest nesting of messages decoded.
MAX_DEPTH = 32
_SPLIT = re.compile(r"^=+\s*$", re.MULTILINE)


@functools.lru_cache(maxsize=None)
def _builtin_fielddefs(store: str) -> tuple:
    """The (name, definition) pairs of a rosbags type store, built once per process (tens of ms: rosbags imports
    every distribution's stores) and shared by every file read after; immutable, so a reader never alters them."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ImportError("decoding ROS messages needs the rosbags package: pip install rosbags",
                          name="rosbags") from None

    return tuple(get_typestore(getattr(Stores, store)).fielddefs.items())


def preload() -> None:
    """Builds the built-in ROS 1 and ROS 2 type tables now (see quadpath.io.preload)."""
    _builtin_fielddefs("ROS1_NOETIC")
    _builtin_fielddefs("ROS2_HUMBLE")


def normalize_ros_type(name: str, msg: bool = False) -> str:
    """``pkg/msg/Type`` (msg=True) or ``pkg/Type`` (msg=False)."""
    parts = name.split("/")
    if len(parts) == 2:
        pkg, t = parts
    elif len(parts) == 3:
        pkg, _, t = parts
    else:
        return name
    return f"{pkg}/msg/{t}" if msg else f"{pkg}/{t}"


def split_msgdef(text: str, type_name: str) -> dict[str, str]:
    """A concatenated ROS message definition (main type, then ``===`` / ``MSG: pkg/Type`` blocks)."""
    parts = _SPLIT.split(text)
    out = {normalize_ros_type(type_name, msg=True): parts[0]}
    for part in parts[1:]:
        part = part.strip("\n")
        m = re.match(r"\s*MSG:\s*(\S+)\s*\n", part)
        if m:
            out[normalize_ros_type(m.group(1), msg=True)] = part[m.end():]
    return out


class RosMessage:
    """A decoded ROS message: fields as attributes (primitive arrays as numpy arrays), ``_type`` its name."""

    def __init__(self, type_name: str, values: dict):
        self.__dict__.update(values)
        self._type = type_name

    def __repr__(self) -> str:
        return f"{self._type}({', '.join(k for k in self.__dict__ if k != '_type')})"


class Layout:
    """Offsets of the numeric leaves of one message shape, and the bytes that determine the shape."""

    __slots__ = ("leaves", "sig", "sigval", "size")

    def __init__(self):
        self.leaves: dict[str, tuple[int, str]] = {}
        self.sig: list[tuple[int, int]] = []
        self.sigval: list[bytes] = []
        self.size = 0


class RosTypes:
    """Message definitions (name -> (constants, fields), rosbags' parse-tree form) and their decoder."""

    def __init__(self, fielddefs: dict, limits: Limits | None = None):
        self.fielddefs = fielddefs
        self.limits = limits or DEFAULT_LIMITS
        self._checked: set[str] = set()
        self._shapes: dict[str, tuple[int, int]] = {}
        self._zero: dict[tuple[str, bool], bool] = {}
        self._zero_values: dict[tuple[str, bool], RosMessage] = {}  #: decoded values of the zero-size types

    @classmethod
    def builtin(cls, store: str = "ROS2_HUMBLE", limits: Limits | None = None) -> "RosTypes":
        """The standard types of one ROS distribution as rosbags ships them (``Stores`` member name)."""
        return cls(dict(_builtin_fielddefs(store)), limits)

    @classmethod
    def from_msgdef(cls, text: str, type_name: str, ros1: bool, limits: Limits | None = None) -> "RosTypes":
        """The standard types plus those of a (concatenated) message definition, parsed as data."""
        try:
            from rosbags.typesys import get_types_from_msg
        except ImportError:
            raise ImportError("decoding ROS messages needs the rosbags package: pip install rosbags",
                              name="rosbags") from None

        lim = limits or DEFAULT_LIMITS
        if len(text) > lim.schema_bytes:
            raise LimitExceeded("schema_bytes", len(text), lim.schema_bytes, "message definition")
        types = cls.builtin("ROS1_NOETIC" if ros1 else "ROS2_HUMBLE", lim)
        for name, body in split_msgdef(text, type_name).items():
            try:
                types.fielddefs.update(get_types_from_msg(body, name))
            except Exception as e:
                raise SchemaError(f"message definition of {name} does not parse: {str(e).splitlines()[0][:200]}") from None
        return types

    # ---- the definition's own bounds, checked once per type ----
    def check(self, t: str) -> None:
        """Raises SchemaError (unknown or unsupported type, a type that contains itself, nesting deeper than
        MAX_DEPTH) or LimitExceeded (a fixed array, multiplied through the nesting, over ``array_length``)
        for type ``t``. Each type is looked at once (memoised), so a type used many times by many others
        (a fan-out) costs one step per field, not one per path."""
        if t in self._checked:
            return
        self._shape(t, ())
        self._checked.add(t)

    def _shape(self, t: str, parents: tuple) -> tuple[int, int]:
        """(the largest product of fixed array lengths on any path through ``t``, its nesting depth),
        memoised per type; raises as :meth:`check`."""
        got = self._shapes.get(t)
        if got is not None:
            return got
        if t in parents:
            raise SchemaError(f"type {t} contains itself")
        if len(parents) > MAX_DEPTH:
            raise SchemaError(f"types nested deeper than {MAX_DEPTH}")
        if t not in self.fielddefs:
            raise SchemaError(f"type {t} is not defined")
        mult, depth = 1, 0
        for name, (nt, detail) in self.fielddefs[t][1]:
            m, d = self._node_shape(int(nt), detail, parents + (t,), f"{t}.{name}")
            mult, depth = max(mult, m), max(depth, d)
        if depth + len(parents) > MAX_DEPTH:
            raise SchemaError(f"types nested deeper than {MAX_DEPTH}")
        self._shapes[t] = (mult, depth + 1)
        return mult, depth + 1

    def _node_shape(self, kind: int, detail, parents: tuple, where: str) -> tuple[int, int]:
        if kind == _BASE:
            if detail[0] not in PRIMITIVES and detail[0] != "string":
                raise SchemaError(f"{where}: type {detail[0]} is not supported")
            return 1, 0
        if kind == _NAME:
            return self._shape(detail, parents)
        if kind in (_ARRAY, _SEQUENCE):
            (snt, sdetail), length = detail
            m, d = self._node_shape(int(snt), sdetail, parents, where)
            if kind == _ARRAY:
                m *= int(length)
                if m > self.limits.array_length:
                    raise LimitExceeded("array_length", m, self.limits.array_length, f"{where}: fixed array of")
            return m, d
        raise SchemaError(f"{where}: node type {kind} is not supported")

    def zero_size(self, t: str, cdr: bool) -> bool:
        """True when every message of type ``t`` takes no byte on the wire (ROS 1: an empty message, or one
        of empty messages and zero-length fixed arrays; CDR: the same, but an empty message is one byte).
        The elements of a sequence of such a type are all alike: decoded once (memoised per type)."""
        key = (t, cdr)
        got = self._zero.get(key)
        if got is None:
            fields = self.fielddefs[t][1]
            got = bool(fields or not cdr) and all(self._zero_node(int(nt), d, cdr) for _n, (nt, d) in fields)
            self._zero[key] = got
        return got

    def _zero_node(self, kind: int, detail, cdr: bool) -> bool:
        if kind == _NAME:
            return self.zero_size(detail, cdr)
        if kind == _ARRAY:
            (snt, sdetail), length = detail
            return int(length) == 0 or self._zero_node(int(snt), sdetail, cdr)
        return False  # a primitive, a string or a sequence (its length) takes bytes

    # ---- decoding ----
    def decode(self, data, t: str, cdr: bool) -> RosMessage:
        """One message of type ``t`` (CDR with its 4-byte encapsulation header, or ROS 1); ValueError when
        the bytes do not fit the definition, LimitExceeded when a length is over a limit."""
        self.check(t)
        d = _Reader(data, cdr, self.limits, self)
        msg = d.message(self.fielddefs, t, 0)
        if len(data) - d.pos > (3 if cdr else 0):
            raise ValueError(f"{t}: {len(data) - d.pos} bytes left after the message (another definition?)")
        return msg

    # ---- layout of the numeric leaves (the vectorised decoders) ----
    def walk(self, data, t: str, cdr: bool, want: set[str]) -> Layout:
        """Offsets of the fields in ``want`` in this message, and the length bytes that shape it."""
        return _walk(data, self, t, cdr, want)


class Repeated(Sequence):
    """``n`` times the same element (a sequence or fixed array of a type that takes no byte on the wire):
    a sequence of ``n`` items held in O(1) memory."""

    __slots__ = ("item", "n")

    def __init__(self, item, n: int):
        self.item, self.n = item, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Repeated(self.item, len(range(*i.indices(self.n))))
        if not -self.n <= i < self.n:
            raise IndexError("index out of range")
        return self.item

    def __iter__(self):
        return (self.item for _ in range(self.n))

    def __repr__(self) -> str:
        return f"Repeated({self.item!r}, {self.n})"


class _Reader:
    __slots__ = ("buf", "pos", "base", "end", "cdr", "limits", "endian", "left", "types", "steps")

    def __init__(self, data, cdr: bool, limits: Limits, types=None):
        self.buf = memoryview(data)
        self.types = types
        self.steps = step_budget(data)  # fields visited (see step_budget)
        self.cdr, self.limits = cdr, limits
        self.left = limits.array_length  # elements (strings, nested messages) one message may decode into
        if cdr:
            if len(data) < 4 or data[1] not in (0, 1):
                raise ValueError("not CDR: bad encapsulation header")
            self.endian = "<" if data[1] == 1 else ">"
            self.pos = self.base = 4
        else:
            self.endian, self.pos, self.base = "<", 0, 0

    def align(self, n: int) -> None:
        if self.cdr and n > 1:
            self.pos += (-(self.pos - self.base)) % n

    def take(self, n: int) -> int:
        p = self.pos
        if n > len(self.buf) - p:
            raise ValueError(f"message ends at byte {len(self.buf)}, {n} more bytes needed at byte {p}")
        self.pos = p + n
        return p

    def u32(self) -> int:
        self.align(4)
        return struct.unpack_from(self.endian + "I", self.buf, self.take(4))[0]

    def string(self) -> str:
        n = self.u32()
        if n > self.limits.string_bytes:
            raise LimitExceeded("string_bytes", n, self.limits.string_bytes, "string")
        p = self.take(n)
        raw = bytes(self.buf[p:p + n])
        if self.cdr and raw.endswith(b"\x00"):
            raw = raw[:-1]
        return raw.decode("utf-8", "replace")

    def node(self, defs, kind: int, detail, depth: int):
        if kind == _BASE:
            name = detail[0]
            if name == "string":
                return self.string()
            size, k = PRIMITIVES[name]
            self.align(size)
            v = struct.unpack_from(self.endian + _STRUCT_FMT[k], self.buf, self.take(size))[0]
            return bool(v) if name == "bool" else v
        if kind == _NAME:
            return self.message(defs, detail, depth + 1)
        (snt, sdetail), length = detail
        n = int(length) if kind == _ARRAY else self.u32()
        if n > self.limits.array_length:
            raise LimitExceeded("array_length", n, self.limits.array_length, "sequence")
        snt = int(snt)
        if snt == _BASE and sdetail[0] in PRIMITIVES:
            size, k = PRIMITIVES[sdetail[0]]
            self.align(size)
            p = self.take(size * n)
            arr = np.frombuffer(self.buf, dtype=self.endian + k, count=n, offset=p).copy()
            return arr.astype(bool) if sdetail[0] == "bool" else arr
        if snt == _NAME and self.types is not None and self.types.zero_size(sdetail, self.cdr):
            # elements that take no byte are all alike: one decoded, held n times in O(1)
            return Repeated(self.node(defs, snt, sdetail, depth), n)
        if n > len(self.buf) - self.pos and not (snt == _NAME and not defs[sdetail][1]):
            raise ValueError(f"sequence of {n} elements is longer than the message")
        self.left -= n
        if self.left < 0:
            raise LimitExceeded("array_length", self.limits.array_length - self.left, self.limits.array_length,
                                "elements decoded from one message")
        return [self.node(defs, snt, sdetail, depth) for _ in range(n)]

    def message(self, defs, t: str, depth: int) -> RosMessage:
        if depth > MAX_DEPTH:
            raise ValueError(f"nested deeper than {MAX_DEPTH} messages")
        types = self.types
        if types is not None and types.zero_size(t, self.cdr):
            # a type that takes no byte decodes to the same value every time: built once per type (shared)
            got = types._zero_values.get((t, self.cdr))
            if got is None:
                got = types._zero_values[(t, self.cdr)] = self._message(defs, t, depth)
            return got
        return self._message(defs, t, depth)

    def _message(self, defs, t: str, depth: int) -> RosMessage:
        values = {}
        fields = defs[t][1]
        self.steps -= len(fields) + 1
        if self.steps < 0:
            raise ValueError(f"{t}: decoding takes more steps than the message's {len(self.buf)} bytes allow "
                             "(a definition that fans out)")
        if not fields and self.cdr:  # an empty ROS 2 message is one padding byte on the wire
            self.take(1)
        for name, (nt, detail) in fields:
            values[name] = self.node(defs, int(nt), detail, depth)
        return RosMessage(t, values)


#: Steps (fields and elements visited) one message's decode or layout walk may take, per byte of the
#: message, plus :data:`STEP_SLACK`: every visited node holds a byte, but for the nesting above it (at most
#: MAX_DEPTH) and for types that take no byte (visited once each, whatever their count).
STEPS_PER_BYTE = MAX_DEPTH
STEP_SLACK = 4096


def step_budget(data) -> int:
    """The steps a message of ``len(data)`` bytes may take to decode or walk."""
    return STEPS_PER_BYTE * len(data) + STEP_SLACK


def _walk(data, types, msgtype: str, cdr: bool, want: set[str]) -> Layout:
    """The layout of one message. Paths are built only along branches that hold a wanted field, elements
    of a type that takes no byte are skipped as a whole, and the walk is bounded by :func:`step_budget`
    (UnsupportedLayout past it), so its cost is at most proportional to the message's bytes."""
    lay = Layout()
    base = 4 if cdr else 0
    if cdr:
        if len(data) < 4 or data[1] != 1:
            raise UnsupportedLayout("not little-endian CDR")
    endian = "<"
    pos = base
    defs = types.fielddefs
    max_n = types.limits.array_length if hasattr(types, "limits") else len(data)
    zero = getattr(types, "zero_size", None)
    left = step_budget(data)
    n_data = len(data)

    def under(path):
        # the path itself, when a wanted field is at or below it; else None (nothing to record there)
        if path is None:
            return None
        if path in want:
            return path
        for k in want:
            if k.startswith(path) and k[len(path):len(path) + 1] in (".", "["):
                return path
        return None

    def align(n):
        nonlocal pos
        if cdr and n > 1:
            pos += (-(pos - base)) % n

    def u32():
        nonlocal pos
        align(4)
        if pos + 4 > n_data:
            raise UnsupportedLayout("message shorter than its layout")
        (n,) = struct.unpack_from("<I", data, pos)
        lay.sig.append((pos, 4))
        pos += 4
        return n

    def node(nt, detail, path):
        nonlocal pos, left
        left -= 1
        if left < 0:
            raise UnsupportedLayout(f"the layout takes more steps than the message's {n_data} bytes allow")
        kind = int(nt)
        if kind == _BASE:
            name = detail[0]
            if name == "string":
                n = u32()
                pos += n
            elif name in PRIMITIVES:
                size, k = PRIMITIVES[name]
                align(size)
                if path is not None and path in want:
                    lay.leaves[path] = (pos, endian + k)
                pos += size
            else:
                raise UnsupportedLayout(f"base type {name}")
        elif kind == _NAME:
            if zero is not None and zero(detail, cdr):
                return  # takes no byte and holds no number
            msg(detail, under(path))
        elif kind in (_ARRAY, _SEQUENCE):
            (snt, sdetail), length = detail
            n = length if kind == _ARRAY else u32()
            if n > max_n or (n > n_data and not (int(snt) == _NAME and zero is not None and zero(sdetail, cdr))):
                raise UnsupportedLayout("sequence longer than the message")
            snt = int(snt)
            if snt == _NAME and zero is not None and zero(sdetail, cdr):
                return  # n elements that take no byte
            inner = under(path)
            if snt == _BASE and sdetail[0] in PRIMITIVES and (inner is None or inner in want):
                size, _ = PRIMITIVES[sdetail[0]]
                align(size)
                pos += size * n
            else:
                for i in range(n):
                    node(snt, sdetail, None if inner is None else f"{inner}[{i}]")
                    if pos > n_data:
                        raise UnsupportedLayout("message shorter than its layout")
        else:
            raise UnsupportedLayout(f"node type {nt}")

    def msg(t, prefix):
        nonlocal pos
        if not defs[t][1] and cdr:  # an empty ROS 2 message is one padding byte on the wire
            pos += 1
        for name, (nt, detail) in defs[t][1]:
            if prefix is None:
                node(nt, detail, None)
            else:
                node(nt, detail, f"{prefix}.{name}" if prefix else name)

    msg(msgtype, "")
    if pos > n_data:
        raise UnsupportedLayout("message shorter than its layout")
    lay.size = n_data
    return lay
