"""LCM types as data: the ``.lcm`` grammar parsed, fingerprints computed, messages decoded, no code made.

A schema found in a log (LCM-in-MCAP) or given with ``--lcm-types`` is tokenised and parsed here; the
fingerprint is computed as the LCM spec and lcm-gen do (the member-name/type/dimension hash, nested types'
hashes added, rotated left by one); messages are decoded by walking the parsed struct. Nothing of a schema
ever reaches ``exec``, ``eval``, ``import`` or a compiler: a comment is skipped, whatever it holds.

Supported: packages, several structs per file, members of the primitive types (int8_t, int16_t,
int32_t, int64_t, byte, float, double, boolean, string), nested structs (same or other package, in any
registered source), arrays of any number of dimensions, each fixed (``[3]``) or sized by an earlier
integer member (``[num_points]``), several members per line (``double x, y;``) and constants
(``const int32_t A = 1, B = 2;``: not on the wire, readable from the type). Bounds
(:class:`quadpath.io.Limits`): array lengths (``array_length``, fixed ones checked when the schema is
parsed), strings (``string_bytes``), schema text (``schema_bytes``), nesting depth (:data:`MAX_DEPTH`).
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import DecodeError, LimitExceeded, SchemaError
from .files import read_limited
from .limits import DEFAULT_LIMITS, Limits

#: Primitive type -> (struct format, size [bytes]); string is variable.
PRIMITIVES = {"int8_t": ("b", 1), "int16_t": ("h", 2), "int32_t": ("i", 4), "int64_t": ("q", 8),
              "byte": ("B", 1), "float": ("f", 4), "double": ("d", 8), "boolean": ("b", 1), "string": (None, 4)}
_INTEGER = ("int8_t", "int16_t", "int32_t", "int64_t", "byte")
#: Deepest nesting of struct members decoded.
MAX_DEPTH = 32
#: Steps (struct visits) of one fingerprint computation; memoised, a type needs one per struct it uses,
#: only a recursive type that fans out needs more.
MAX_HASH_STEPS = 100_000
#: Deepest nesting of struct types a fingerprint is computed through.
MAX_HASH_DEPTH = 200
#: Nested structs one message may decode into beyond one per byte of the message (every struct holds
#: at least one byte, unless all of its members are empty arrays): bounds a fan-out of empty types.
STRUCT_SLACK = 1024
_MAX_STRUCTS = 1000
_MAX_MEMBERS = 10_000
_TOKEN = re.compile(r"\s+|//[^\n]*|/\*.*?\*/|(?P<tok>[A-Za-z_][A-Za-z0-9_]*|[-+]?(?:0[xX][0-9a-fA-F]+|"
                    r"\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)|[{}\[\];,=.])", re.DOTALL)
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_M64 = (1 << 64) - 1


@dataclass
class Member:
    type: str  #: a primitive, or the full name (package.struct) of a struct
    name: str
    dims: list = field(default_factory=list)  #: per dimension: an int (fixed) or the name of an earlier member

    @property
    def primitive(self) -> bool:
        return self.type in PRIMITIVES


@dataclass
class Struct:
    package: str
    name: str
    members: list[Member]
    constants: dict = field(default_factory=dict)
    source: str = ""

    @property
    def full_name(self) -> str:
        return f"{self.package}.{self.name}" if self.package else self.name


def _tokens(text: str) -> list[str]:
    out = []
    pos = 0
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        if m is None:
            line = text.count("\n", 0, pos) + 1
            raise SchemaError(f"line {line}: unexpected character {text[pos]!r}")
        if m.group("tok"):
            out.append(m.group("tok"))
        pos = m.end()
    return out


def parse(text: str, limits: Limits = DEFAULT_LIMITS) -> list[Struct]:
    """The structs of one ``.lcm`` source text; SchemaError (naming the problem) when it does not parse,
    LimitExceeded when a fixed array is longer than ``limits.array_length``."""
    if len(text) > limits.schema_bytes:
        raise LimitExceeded("schema_bytes", len(text), limits.schema_bytes, "LCM schema text")
    toks = _tokens(text)
    i = 0
    package = ""
    structs: list[Struct] = []

    def need(what: str) -> str:
        nonlocal i
        if i >= len(toks):
            raise SchemaError(f"unexpected end of the definition, expected {what}")
        t = toks[i]
        i += 1
        return t

    def expect(tok: str) -> None:
        t = need(repr(tok))
        if t != tok:
            raise SchemaError(f"expected {tok!r}, found {t!r}")

    def ident(what: str) -> str:
        t = need(what)
        if not _IDENT.match(t):
            raise SchemaError(f"expected {what}, found {t!r}")
        return t

    def dotted(what: str) -> str:
        nonlocal i
        name = ident(what)
        while i < len(toks) and toks[i] == ".":
            i += 1
            name += "." + ident(what)
        return name

    while i < len(toks):
        t = need("package or struct")
        if t == "package":
            package = dotted("a package name")
            expect(";")
        elif t == "struct":
            name = ident("a struct name")
            expect("{")
            members: list[Member] = []
            consts: dict = {}
            names: set[str] = set()
            scalars: dict[str, Member] = {}  # earlier members without dimensions, by name (array sizes)
            while True:
                t = need("a member or '}'")
                if t == "}":
                    break
                if t == "const":
                    ctype = ident("a constant's type")
                    if ctype not in PRIMITIVES or ctype == "string":
                        raise SchemaError(f"struct {name}: constant of type {ctype!r}")
                    while True:
                        cname = ident("a constant's name")
                        expect("=")
                        value = need("a constant's value")
                        try:
                            consts[cname] = (float(value) if ctype in ("float", "double")
                                             else int(value, 0))
                        except ValueError:
                            raise SchemaError(f"struct {name}: constant {cname} = {value!r} is not a "
                                              f"{ctype}") from None
                        sep = need("',' or ';'")
                        if sep == ";":
                            break
                        if sep != ",":
                            raise SchemaError(f"struct {name}: expected ',' or ';', found {sep!r}")
                    continue
                i -= 1
                mtype = dotted("a member type")
                if mtype not in PRIMITIVES and "." not in mtype and package:
                    mtype = f"{package}.{mtype}"
                while True:
                    mname = ident("a member name")
                    if mname in names:
                        raise SchemaError(f"struct {name}: member {mname!r} twice")
                    dims: list = []
                    while i < len(toks) and toks[i] == "[":
                        i += 1
                        d = need("an array size")
                        if d.isdigit():
                            d = int(d)
                            if d > limits.array_length:
                                raise LimitExceeded("array_length", d, limits.array_length,
                                                    f"struct {name}: member {mname}[{d}]")
                        elif _IDENT.match(d):
                            size_member = scalars.get(d)
                            if size_member is None or size_member.type not in _INTEGER:
                                raise SchemaError(f"struct {name}: array size {d!r} of {mname} is no earlier "
                                                  "integer member")
                        else:
                            raise SchemaError(f"struct {name}: bad array size {d!r} of {mname}")
                        dims.append(d)
                        expect("]")
                    fixed = 1
                    for d in dims:
                        if isinstance(d, int):
                            fixed *= d
                    if fixed > limits.array_length:
                        raise LimitExceeded("array_length", fixed, limits.array_length,
                                            f"struct {name}: member {mname}")
                    members.append(Member(mtype, mname, dims))
                    names.add(mname)
                    if not dims:
                        scalars[mname] = members[-1]
                    if len(members) > _MAX_MEMBERS:
                        raise SchemaError(f"struct {name}: more than {_MAX_MEMBERS} members")
                    sep = need("',' or ';'")
                    if sep == ";":
                        break
                    if sep != ",":
                        raise SchemaError(f"struct {name}: expected ',' or ';' after {mname}, found {sep!r}")
            if not members:
                raise SchemaError(f"struct {name} has no members")
            structs.append(Struct(package, name, members, consts, text))
            if len(structs) > _MAX_STRUCTS:
                raise SchemaError(f"more than {_MAX_STRUCTS} structs")
        else:
            raise SchemaError(f"expected 'package' or 'struct', found {t!r}")
    if not structs:
        raise SchemaError("no struct defined")
    return structs


# ---- fingerprints (lcmgen.c's hash, lcm-gen's _get_hash_recursive) ----
def _wrap64(v: int) -> int:
    return ((v + (1 << 63)) & _M64) - (1 << 63)


def _hash_update(v: int, c: int) -> int:
    c = c & 0xFF
    c = c - 256 if c >= 128 else c  # lcm-gen hashes C chars (signed)
    return _wrap64((_wrap64(v << 8) ^ (v >> 55)) + c)


def _hash_string(v: int, s: str) -> int:
    v = _hash_update(v, len(s))
    for ch in s.encode("utf-8"):
        v = _hash_update(v, ch)
    return v


def base_hash(s: Struct) -> int:
    """The struct's own hash of member names, primitive types and dimensions (unsigned 64 bit)."""
    v = 0x12345678
    for m in s.members:
        v = _hash_string(v, m.name)
        if m.primitive:
            v = _hash_string(v, m.type)
        v = _hash_update(v, len(m.dims))
        for d in m.dims:
            v = _hash_update(v, 0 if isinstance(d, int) else 1)  # LCM_CONST, LCM_VAR
            v = _hash_string(v, str(d))
    return v & _M64


class LcmType:
    """One registered struct: its name, fingerprint and source; ``decode(data)`` decodes a message."""

    def __init__(self, struct_: Struct, fingerprint: bytes, registry: "LcmTypeRegistry"):
        self.struct = struct_
        self.name = struct_.full_name
        self.fingerprint = fingerprint
        self.source = struct_.source
        self._registry = registry

    def decode(self, data) -> "LcmMessage":
        """The message in ``data`` (fingerprint first); ValueError naming the problem when it does not fit."""
        if bytes(data[:8]) != self.fingerprint:
            raise ValueError(f"{self.name}: fingerprint {bytes(data[:8]).hex()} is not {self.fingerprint.hex()}")
        dec = _Decoder(memoryview(data), self._registry)
        msg = dec.struct(self.struct, 0)
        return msg

    def __repr__(self) -> str:
        return f"LcmType({self.name!r}, fingerprint={self.fingerprint.hex()})"


class LcmMessage:
    """A decoded LCM message: its members as attributes (arrays as lists), ``_type`` its full name."""

    def __init__(self, type_name: str, values: dict):
        self.__dict__.update(values)
        self._type = type_name

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for k, v in self.__dict__.items() if k != "_type")
        return f"{self._type}({fields[:200]})"


class _Decoder:
    __slots__ = ("buf", "pos", "reg", "limits", "left", "structs")

    def __init__(self, buf, reg):
        self.buf, self.pos, self.reg, self.limits = buf, 8, reg, reg.limits
        self.left = reg.limits.array_length  # array elements one message may decode into
        self.structs = len(buf) + STRUCT_SLACK  # nested structs it may decode into (see STRUCT_SLACK)

    def take(self, n: int):
        p = self.pos
        if n < 0 or n > len(self.buf) - p:
            raise ValueError(f"message ends at byte {len(self.buf)}, {n} more bytes needed at byte {p}")
        self.pos = p + n
        return p

    def prim(self, t: str, count: int):
        if t == "string":
            out = []
            for _ in range(count):
                (n,) = struct.unpack_from(">i", self.buf, self.take(4))
                if n > self.limits.string_bytes:
                    raise LimitExceeded("string_bytes", n, self.limits.string_bytes, "string")
                p = self.take(n)
                if n < 1:
                    raise ValueError("string length 0 (an LCM string holds at least its NUL)")
                out.append(bytes(self.buf[p:p + n - 1]).decode("utf-8", "replace"))
            return out
        fmt, size = PRIMITIVES[t]
        p = self.take(size * count)
        vals = struct.unpack_from(f">{count}{fmt}", self.buf, p)
        if t == "boolean":
            return [bool(v) for v in vals]
        return list(vals)

    def struct(self, s: Struct, depth: int) -> LcmMessage:
        if depth > MAX_DEPTH:
            raise ValueError(f"nested deeper than {MAX_DEPTH} structs")
        self.structs -= 1
        if self.structs < 0:
            raise ValueError(f"{s.name}: more nested structs than the message's {len(self.buf)} bytes can hold "
                             "(a schema that fans out over empty types)")
        values: dict = {}
        for m in s.members:
            if not m.dims:
                values[m.name] = self.values(m, 1, depth)[0]
                continue
            shape = []
            for d in m.dims:
                n = d if isinstance(d, int) else int(values[d])
                if n < 0:
                    raise ValueError(f"{s.name}.{m.name}: negative array size {n}")
                shape.append(n)
            total = 1
            for n in shape:
                total *= n
            self.left -= total
            if total > self.limits.array_length or self.left < 0:
                raise LimitExceeded("array_length", max(total, self.limits.array_length - self.left),
                                    self.limits.array_length, f"{s.name}.{m.name}: array elements of one message")
            values[m.name] = _nest(self.values(m, total, depth), shape)
        return LcmMessage(s.full_name, values)

    def values(self, m: Member, count: int, depth: int) -> list:
        if m.primitive:
            return self.prim(m.type, count)
        nested = self.reg.struct_named(m.type)
        if nested is None:
            raise ValueError(f"nested type {m.type} is not registered")
        return [self.struct(nested, depth + 1) for _ in range(count)]


def _nest(flat: list, shape: list) -> list:
    """A flat row-major list as nested lists of ``shape``."""
    if len(shape) <= 1:
        return flat
    step = len(flat) // shape[0] if shape[0] else 0
    return [_nest(flat[k * step:(k + 1) * step], shape[1:]) for k in range(shape[0])]


# ---- the registry ----
_PKG = Path(__file__).resolve().parent.parent


def quadpath_lcm_dirs() -> list[Path]:
    """Folders that may hold quadpath's own .lcm files, in order: $QUADPATH_LCM_TYPES (os.pathsep-separated),
    package data ``quadpath/lcm_types``, the installed ``quadpath_msgs`` package (the build copies the
    sources beside the generated code), a source checkout's ``lcm_types/``."""
    import importlib.util

    dirs = [Path(d) for d in os.environ.get("QUADPATH_LCM_TYPES", "").split(os.pathsep) if d]
    dirs.append(_PKG / "lcm_types")
    try:
        spec = importlib.util.find_spec("quadpath_msgs")
        dirs += [Path(loc) for loc in (spec.submodule_search_locations or [])] if spec else []
    except (ImportError, ValueError):
        pass
    dirs.append(_PKG.parent.parent / "lcm_types")
    return [d for d in dirs if d.is_dir() and any(d.glob("*.lcm"))]


def lcm_type_names(source: str) -> list[str]:
    """Full names (package.struct) defined in .lcm source text ([] when it does not parse)."""
    try:
        return [s.full_name for s in parse(source)]
    except (SchemaError, LimitExceeded):
        return []


def looks_like_lcm_source(head: bytes) -> bool:
    t = head.decode("utf-8", "replace")
    return bool(re.search(r"\b(package\s+[\w.]+\s*;|struct\s+\w+\s*\{)", t))


class LcmTypeRegistry:
    """LCM types by fingerprint and by name: quadpath's own and any others, all parsed from ``.lcm`` text."""

    def __init__(self, limits: Limits | None = None) -> None:
        self.limits = limits or DEFAULT_LIMITS
        self._structs: dict[str, Struct] = {}
        self._by_fp: dict[bytes, LcmType] = {}
        self._sources: set[str] = set()
        self._raw_sources: dict[bytes, Exception | None] = {}  #: add_source_bytes: schema -> its refusal or None
        self._pending: set[str] = set()  #: structs not registered by fingerprint yet (a nested type unknown)
        self._hashes: dict[str, int] = {}  #: memoised fingerprint hashes (see _hash)
        self._base: dict[str, int] = {}  #: memoised base_hash of each struct
        self._acyc: dict[str, bool] = {}  #: memoised: no cycle of types reachable from the struct
        self._steps = 0
        self.notes: list[str] = []

    def __len__(self) -> int:
        return len(self._by_fp)

    def types(self) -> list[LcmType]:
        return list(self._by_fp.values())

    def lookup(self, fingerprint) -> LcmType | None:
        return self._by_fp.get(bytes(fingerprint))

    def struct_named(self, full_name: str) -> Struct | None:
        return self._structs.get(full_name)

    def source_for(self, fingerprint) -> str | None:
        """The .lcm source text that defined the type with this fingerprint."""
        t = self.lookup(fingerprint)
        return t.source if t is not None else None

    def add_source_bytes(self, raw: bytes, label: str = "schema") -> list[LcmType]:
        """:meth:`add_source` of a schema as the log holds it (bytes), each distinct one parsed once: many
        channels on one large schema cost one parse, and a refused schema is refused again at no cost."""
        raw = bytes(raw)
        if raw in self._raw_sources:
            err = self._raw_sources[raw]
            if err is not None:
                raise err.with_traceback(None)
            return []
        try:
            out = self.add_source(raw.decode("utf-8", "replace"), label)
        except (SchemaError, LimitExceeded) as e:
            self._raw_sources[raw] = e
            raise
        self._raw_sources[raw] = None
        return out

    def add_source(self, text: str, label: str = "schema") -> list[LcmType]:
        """Parses one .lcm text and registers its structs (a struct already registered under the same full
        name keeps its first definition). Raises SchemaError / LimitExceeded naming ``label``."""
        if text in self._sources:
            return []
        try:
            structs = parse(text, self.limits)
        except SchemaError as e:
            raise SchemaError(f"{label}: {e}") from None
        self._sources.add(text)
        for s in structs:
            if s.full_name in self._structs:
                if self._structs[s.full_name].members != s.members:
                    self.notes.append(f"{label}: a second, different definition of {s.full_name} ignored")
                continue
            self._structs[s.full_name] = s
            self._pending.add(s.full_name)
        return self._resolve()

    def _resolve(self) -> list[LcmType]:
        """Registers by fingerprint every struct whose nested types are all known (each struct once: the
        ones already registered are not looked at again)."""
        added = []
        for name in list(self._pending):
            s = self._structs[name]
            try:
                h = self._hash(s)
            except SchemaError as e:
                self._pending.discard(name)
                self.notes.append(f"{name}: not registered: {e}")
                continue
            if h is None:
                continue  # a nested type is not known (yet): tried again when more sources come
            self._pending.discard(name)
            t = LcmType(s, struct.pack(">Q", h), self)
            self._by_fp.setdefault(t.fingerprint, t)
            added.append(t)
        return added

    def _hash(self, s: Struct) -> int | None:
        """The fingerprint hash as lcm-gen's ``_get_hash_recursive`` (a type already on the chain of parents
        adds 0). A struct from which no cycle of types can be reached has one hash whatever the chain above
        it: that is memoised, so a fan-out (each type using the next many times) costs one step per member,
        not one per path. Only a recursive type is computed along every path, bounded by
        :data:`MAX_HASH_STEPS` (SchemaError past them), as is the nesting (:data:`MAX_HASH_DEPTH`)."""
        self._steps = 0
        return self._hash_rec(s, set())

    def _acyclic(self, name: str, visiting: set) -> bool:
        """True when no cycle of struct types can be reached from ``name`` (memoised)."""
        got = self._acyc.get(name)
        if got is not None:
            return got
        if name in visiting:
            return False
        if len(visiting) > MAX_HASH_DEPTH:
            raise SchemaError(f"{name}: types nested deeper than {MAX_HASH_DEPTH}")
        visiting.add(name)
        ok = True
        for m in self._structs[name].members:
            if not m.primitive and m.type in self._structs and not self._acyclic(m.type, visiting):
                ok = False
                break
        visiting.discard(name)
        self._acyc[name] = ok
        return ok

    def _hash_rec(self, s: Struct, parents: set) -> int | None:
        name = s.full_name
        if name in parents:
            return 0
        memo = self._hashes.get(name)
        if memo is not None:
            return memo
        self._steps += 1
        if self._steps > MAX_HASH_STEPS:
            raise SchemaError(f"the fingerprint of {name} takes more than {MAX_HASH_STEPS} steps "
                              "(a recursive type that fans out)")
        if len(parents) > MAX_HASH_DEPTH:
            raise SchemaError(f"{name}: types nested deeper than {MAX_HASH_DEPTH}")
        h = self._base.get(name)
        if h is None:
            h = self._base[name] = base_hash(s)
        parents.add(name)
        try:
            for m in s.members:
                if not m.primitive:
                    nested = self._structs.get(m.type)
                    if nested is None:
                        return None
                    sub = self._hash_rec(nested, parents)
                    if sub is None:
                        return None
                    h = (h + sub) & _M64
        finally:
            parents.discard(name)
        h = (((h << 1) & _M64) + (h >> 63)) & _M64
        if self._acyclic(name, set()):
            self._hashes[name] = h
        return h

    def add_paths(self, paths) -> None:
        """``--lcm-types``: folders (their ``*.lcm``) and files; DecodeError naming a missing one."""
        files: list[Path] = []
        for p in paths:
            p = Path(p)
            if p.is_dir():
                files += sorted(f for f in p.glob("*.lcm") if f.is_file())
            elif p.exists():
                files.append(p)
            else:
                raise DecodeError(f"--lcm-types {p}: no such file or folder")
        if not files:
            raise DecodeError(f"--lcm-types {', '.join(map(str, paths))}: no .lcm files found")
        for f in files:
            text = read_limited(f, self.limits.schema_bytes, "LCM type definition").decode("utf-8", "replace")
            try:
                self.add_source(text, label=str(f))
            except (SchemaError, LimitExceeded) as e:
                raise DecodeError(f"--lcm-types {f}: {e}") from None

    def add_quadpath_types(self) -> None:
        """quadpath's own types, from their .lcm sources (installed beside quadpath_msgs, or the checkout's)."""
        dirs = quadpath_lcm_dirs()
        if not dirs:
            self.notes.append("quadpath's LCM types not found (no lcm_types/*.lcm beside the package)")
            return
        for f in sorted(dirs[0].glob("*.lcm")):
            self.add_source(f.read_text(errors="replace"), label=f.name)
