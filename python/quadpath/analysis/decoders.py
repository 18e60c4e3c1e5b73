"""Per-channel decoders: raw message bytes -> an object with attributes (or a dict for JSON).

A decoder is built once per channel; building it may fail (unknown type, bad schema, a limit), and then
only that channel is skipped with a note. Every schema is data (:mod:`quadpath.io.rosmsg`,
:mod:`quadpath.io.lcmtypes`): nothing from a file is compiled, imported or executed. Encodings: ROS 2 CDR
and ROS 1 (definitions from the log, else the standard types), JSON, protobuf (mcap_protobuf when
installed: descriptors are data too), LCM (by the 8-byte fingerprint); the record formats (ULog,
DataFlash, CSV) by their reader's own ``decoder_for(channel)``.
"""
from __future__ import annotations

import functools
import json
from typing import Callable

from ..io.lcmtypes import LcmTypeRegistry
from ..io.limits import DEFAULT_LIMITS, Limits
from ..io.rosmsg import RosTypes, normalize_ros_type, split_msgdef  # noqa: F401 (split_msgdef: API)
from ..errors import DecodeError, LimitExceeded, SchemaError

Decoder = Callable[[bytes], object]

#: ROS 2 releases tried, in order, for CDR messages without an embedded definition (a type may differ
#: between releases, log-formats.md).
ROS2_STORES = ("ROS2_HUMBLE", "ROS2_FOXY", "ROS2_GALACTIC", "ROS2_IRON", "ROS2_JAZZY")


@functools.lru_cache(maxsize=None)
def builtin_types(store: str, limits: Limits = DEFAULT_LIMITS) -> RosTypes:
    """rosbags' shipped definitions of one release (cached: they never change)."""
    return RosTypes.builtin(store, limits)


#: Parsed definitions kept for reuse: channels that share a schema (one MCAP schema, many channels) parse it once.
SCHEMA_CACHE = 32
_schema_cache: dict = {}


def schema_types(data: bytes, type_name: str, ros1: bool, limits: Limits) -> RosTypes:
    """``RosTypes.from_msgdef`` of a log's definition, parsed once per (definition, type, limits): a file of
    many channels on one large schema costs one parse, not one per channel (a refusal is kept too)."""
    key = (data, type_name, ros1, limits)
    got = _schema_cache.pop(key, None)
    if got is None:
        try:
            got = RosTypes.from_msgdef(data.decode("utf-8", "replace"), type_name, ros1=ros1, limits=limits)
        except (SchemaError, LimitExceeded) as e:
            got = e
    _schema_cache[key] = got  # most recent last
    while len(_schema_cache) > SCHEMA_CACHE:
        _schema_cache.pop(next(iter(_schema_cache)))
    if isinstance(got, Exception):
        raise got.with_traceback(None)  # the same refusal, without the tracebacks of earlier raises
    return got


def ros_types_for(channel, limits: Limits = DEFAULT_LIMITS) -> RosTypes | None:
    """The definitions that decode a ROS channel: its own schema when it has one, else the standard types
    (None for a channel that is not ROS)."""
    enc = (channel.encoding or "").lower()
    senc = (channel.schema_encoding or "").lower()
    if enc not in ("cdr", "ros1"):
        return None
    if senc in ("ros2msg", "ros1msg") and channel.schema_data:
        return schema_types(bytes(channel.schema_data), channel.type_name, enc == "ros1", limits)
    if senc in ("", "rosbags"):
        return builtin_types("ROS1_NOETIC" if enc == "ros1" else ROS2_STORES[0], limits)
    raise DecodeError(f"{enc} with schema encoding {senc!r} is not supported")


def make_decoder(log, channel, lcm_registry: LcmTypeRegistry | None = None,
                 limits: Limits | None = None) -> Decoder:
    """The decoder for one channel of ``log``; raises DecodeError naming the channel and reason."""
    limits = limits or getattr(log, "limits", None) or DEFAULT_LIMITS
    enc = (channel.encoding or "").lower()
    where = f"channel {channel.topic!r} ({channel.type_name or 'no type'}, encoding {enc or 'none'})"
    try:
        return _make_decoder(channel, lcm_registry, enc, limits)
    except LimitExceeded as e:
        raise DecodeError(f"{where}: schema over a limit: {e}") from e
    except DecodeError as e:
        raise DecodeError(f"{where}: {_first_line(e)}") from e
    except ImportError:  # a missing package (rosbags): the whole log needs it, not only this channel
        raise
    except Exception as e:
        raise DecodeError(f"{where}: cannot build a decoder: {type(e).__name__}: {_first_line(e)}") from e


def _first_line(e: Exception) -> str:
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


def _make_decoder(channel, lcm_registry, enc: str, limits: Limits) -> Decoder:
    if enc in ("cdr", "ros1"):
        return _ros_decoder(channel, enc, limits)
    if enc == "json":
        return json.loads
    if enc == "protobuf":
        try:
            from mcap.records import Schema
            from mcap_protobuf.decoder import DecoderFactory
        except ImportError as e:
            raise DecodeError("protobuf channels need the mcap-protobuf-support package") from e
        schema = Schema(id=1, name=channel.type_name, encoding=channel.schema_encoding, data=channel.schema_data)
        fn = DecoderFactory().decoder_for(channel.encoding, schema)
        if fn is None:
            raise DecodeError(f"no decoder for schema encoding {channel.schema_encoding!r}")
        return fn
    if enc == "lcm":
        return _lcm_decoder(channel, lcm_registry or _default_registry(limits))
    own = getattr(channel.source, "decoder_for", None)
    if own is not None:  # formats whose reader knows the layout (ULog, DataFlash, CSV)
        return own(channel)
    raise DecodeError("unsupported message encoding")


def _ros_decoder(channel, enc: str, limits: Limits) -> Decoder:
    t = normalize_ros_type(channel.type_name, msg=True)
    try:
        types = ros_types_for(channel, limits)
    except SchemaError as e:
        raise DecodeError(str(e)) from None
    cdr = enc == "cdr"
    own = bool(channel.schema_data) and (channel.schema_encoding or "").lower() in ("ros2msg", "ros1msg")
    if own:
        try:
            types.check(t)
        except SchemaError as e:
            raise DecodeError(str(e)) from None
    if not cdr:
        return lambda data: types.decode(data, t, False)
    # CDR: the log's own definition, then the standard types of each ROS 2 release (a type may differ between
    # releases, and some logs embed wrong definitions); the first that decodes a message is kept
    candidates = ([types] if own else []) + [lambda s=s: builtin_types(s, limits) for s in ROS2_STORES]
    state = {"types": None}

    def decode(data):
        if state["types"] is not None:
            return state["types"].decode(data, t, True)
        first = None
        for c in candidates:
            ts = c if isinstance(c, RosTypes) else c()
            if t not in ts.fielddefs:
                continue
            try:
                msg = ts.decode(data, t, True)
            except LimitExceeded:
                raise
            except Exception as e:
                first = first or e
                continue
            state["types"] = ts
            return msg
        raise first or DecodeError(f"type {t} is not a standard ROS 2 type and the log has no definition")
    return decode


def _default_registry(limits: Limits) -> LcmTypeRegistry:
    reg = LcmTypeRegistry(limits)
    reg.add_quadpath_types()
    return reg


def _lcm_decoder(channel, registry: LcmTypeRegistry) -> Decoder:
    if channel.schema_encoding == "lcm" and channel.schema_data:  # LCM-in-MCAP: schema = .lcm source
        try:
            registry.add_source_bytes(bytes(channel.schema_data), label=channel.type_name)
        except (SchemaError, LimitExceeded) as e:
            raise DecodeError(f"its LCM schema is refused: {e}") from None
    cache: dict[bytes, object] = {}

    def decode(data):
        fp = bytes(data[:8])
        t = cache.get(fp)
        if t is None:
            t = registry.lookup(fp)
            if t is None:
                raise DecodeError(f"unknown LCM fingerprint {fp.hex()}: pass its .lcm file with --lcm-types")
            cache[fp] = t
        return t.decode(data)

    if channel.schema_encoding == "lcm-fingerprint":  # eventlog: one fingerprint per channel key
        t = registry.lookup(channel.schema_data)
        if t is None:
            raise DecodeError(f"unknown LCM type (fingerprint {bytes(channel.schema_data).hex()}): "
                              "pass its .lcm definition with --lcm-types DIR")
        channel.type_name = t.name
    return decode


#: Fields listed per channel (--info, the wrong-field error).
MAX_FIELDS = 400
#: Schema nodes visited to list one channel's fields (a fan-out of types without fields lists nothing).
MAX_VISITS = 20_000


def channel_fields(log, channel, lcm_registry: LcmTypeRegistry | None = None,
                   limits: Limits | None = None) -> list[tuple[str, str]]:
    """[(field path, type)] of a channel's messages, as ``--signal TOPIC:FIELD`` names them (nested fields
    dotted, arrays as ``name[N]``), from the schema alone (nothing is decoded); [] when unknown."""
    limits = limits or getattr(log, "limits", None) or DEFAULT_LIMITS
    own = getattr(channel.source, "fields_of", None)
    try:
        if own is not None:
            return own(channel)[:MAX_FIELDS]
        enc = (channel.encoding or "").lower()
        if enc in ("cdr", "ros1"):
            types = ros_types_for(channel, limits)
            out: list = []
            _ros_fields(types.fielddefs, normalize_ros_type(channel.type_name, msg=True), "", out, 0, [MAX_VISITS])
            return out[:MAX_FIELDS]
        if enc == "lcm" and lcm_registry is not None:
            t = lcm_registry.lookup(channel.schema_data) if channel.schema_encoding == "lcm-fingerprint" else None
            st = t.struct if t is not None else (lcm_registry.struct_named(channel.type_name) if channel.type_name else None)
            if st is None:
                return []
            out = []
            _lcm_fields(lcm_registry, st, "", out, 0, [MAX_VISITS])
            return out[:MAX_FIELDS]
    except Exception:
        return []
    return []


def _ros_fields(defs, t: str, prefix: str, out: list, depth: int, left: list) -> None:
    from ..io.rosmsg import _ARRAY, _BASE, _NAME, _SEQUENCE

    if depth > 8 or len(out) > MAX_FIELDS or t not in defs:
        return
    for name, (kind, desc) in defs[t][1]:
        left[0] -= 1
        if left[0] < 0 or len(out) > MAX_FIELDS:  # a fan-out of types without fields lists nothing: bounded
            return
        if kind == _BASE:
            out.append((prefix + name, desc[0]))
        elif kind == _NAME:
            _ros_fields(defs, desc, prefix + name + ".", out, depth + 1, left)
        elif kind in (_ARRAY, _SEQUENCE):
            sub_kind, sub = desc[0]
            n = desc[1] if kind == _ARRAY else ""
            elem = sub[0] if sub_kind == _BASE else sub
            out.append((f"{prefix}{name}[{n}]", f"{elem}[{n}]"))


def _lcm_fields(registry, st, prefix: str, out: list, depth: int, left: list) -> None:
    if depth > 8 or len(out) > MAX_FIELDS:
        return
    for m in st.members:
        left[0] -= 1
        if left[0] < 0 or len(out) > MAX_FIELDS:
            return
        dims = "".join(f"[{d}]" for d in m.dims)
        if m.primitive or not dims and registry.struct_named(m.type) is None:
            out.append((prefix + m.name + dims, m.type + dims))
        elif not dims:
            _lcm_fields(registry, registry.struct_named(m.type), prefix + m.name + ".", out, depth + 1, left)
        else:
            out.append((prefix + m.name + dims, m.type + dims))
