"""Per-channel decoders: raw message bytes -> an object with attributes (or a dict for JSON).

A decoder is built once per channel; building it may fail (unknown type, bad schema), and then only
that channel is skipped with a note. Encodings: ROS 2 CDR (mcap_ros2, falling back to a rosbags
typestore for schemas mcap_ros2 rejects, e.g. camelCase fields), ROS 1 (rosbags), JSON, protobuf
(mcap_protobuf when installed), LCM (by the 8-byte fingerprint, types from lcm-gen).
"""
from __future__ import annotations

import contextlib
import io
import json
import re
from typing import Callable

from .errors import DecodeError
from .lcmtypes import LcmTypeRegistry

Decoder = Callable[[bytes], object]

_SPLIT = re.compile(r"^=+\s*$", re.MULTILINE)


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


def _rosbags_typestore_from_msgdef(text: str, type_name: str, ros1: bool):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = {}
    for name, body in split_msgdef(text, type_name).items():
        types.update(get_types_from_msg(body, name))
    ts.register(types)
    return ts


def make_decoder(log, channel, lcm_registry: LcmTypeRegistry | None = None) -> Decoder:
    """The decoder for one channel of ``log``; raises DecodeError naming the channel and reason."""
    enc = (channel.encoding or "").lower()
    senc = (channel.schema_encoding or "").lower()
    where = f"channel {channel.topic!r} ({channel.type_name or 'no type'}, encoding {enc or 'none'})"
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # mcap_ros2 prints parse errors
            return _make_decoder(log, channel, lcm_registry, enc, senc)
    except DecodeError as e:
        raise DecodeError(f"{where}: {_first_line(e)}") from e
    except Exception as e:
        raise DecodeError(f"{where}: cannot build a decoder: {type(e).__name__}: {_first_line(e)}") from e


def _first_line(e: Exception) -> str:
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


def _make_decoder(log, channel, lcm_registry, enc, senc) -> Decoder:
    if senc == "rosbags":  # a bag read by rosbags: its typestore knows the types
        return _rosbags_reader_decoder(log, channel)
    if enc == "cdr":
        return _cdr_decoder(channel)
    if enc == "ros1":
        text = channel.schema_data.decode("utf-8", "replace")
        ts = _rosbags_typestore_from_msgdef(text, channel.type_name, ros1=True)
        t = normalize_ros_type(channel.type_name, msg=True)
        return lambda data: ts.deserialize_ros1(data, t)
    if enc == "json":
        return json.loads
    if enc == "protobuf":
        try:
            from mcap_protobuf.decoder import DecoderFactory
        except ImportError as e:
            raise DecodeError("protobuf channels need the mcap-protobuf-support package") from e
        return _factory_decoder(DecoderFactory(), channel)
    if enc == "lcm":
        return _lcm_decoder(channel, lcm_registry)
    raise DecodeError("unsupported message encoding")


def _factory_decoder(factory, channel) -> Decoder:
    from mcap.records import Schema

    schema = Schema(id=1, name=channel.type_name, encoding=channel.schema_encoding, data=channel.schema_data)
    fn = factory.decoder_for(channel.encoding, schema)
    if fn is None:
        raise DecodeError(f"no decoder for schema encoding {channel.schema_encoding!r}")
    return fn


def _cdr_decoder(channel) -> Decoder:
    if channel.schema_encoding != "ros2msg":
        raise DecodeError(f"CDR with schema encoding {channel.schema_encoding!r} is not supported")
    text = channel.schema_data.decode("utf-8", "replace")
    try:
        from mcap_ros2.decoder import DecoderFactory

        return _factory_decoder(DecoderFactory(), channel)
    except Exception as first:  # e.g. camelCase field names, which mcap_ros2 rejects
        try:
            ts = _rosbags_typestore_from_msgdef(text, channel.type_name, ros1=False)
        except Exception as e:
            raise DecodeError(f"schema not parsable by mcap_ros2 ({first}) nor rosbags ({e})") from e
        t = normalize_ros_type(channel.type_name, msg=True)
        return lambda data: ts.deserialize_cdr(data, t)


def _rosbags_reader_decoder(log, channel) -> Decoder:
    reader = (channel.source or log).reader
    t = channel.type_name
    if channel.encoding == "ros1":
        return lambda data: reader.deserialize(data, t)
    from rosbags.typesys import Stores, get_typestore

    state = {"fallback": None}

    def decode(data):
        if state["fallback"] is not None:
            return state["fallback"].deserialize_cdr(data, t)
        try:
            return reader.deserialize(data, t)
        except Exception:
            # A .db3 without definitions: the type may differ between ROS 2 releases (log-formats.md).
            for store in (Stores.ROS2_FOXY, Stores.ROS2_GALACTIC, Stores.ROS2_IRON, Stores.ROS2_JAZZY):
                ts = get_typestore(store)
                try:
                    msg = ts.deserialize_cdr(data, t)
                except Exception:
                    continue
                state["fallback"] = ts
                return msg
            raise
    return decode


def _lcm_decoder(channel, registry: LcmTypeRegistry | None) -> Decoder:
    registry = registry if registry is not None else LcmTypeRegistry()
    if channel.schema_encoding == "lcm" and channel.schema_data:  # LCM-in-MCAP: schema = .lcm source
        registry.add_sources([channel.schema_data.decode("utf-8", "replace")], label=channel.type_name)
    cache: dict[bytes, object] = {}

    def decode(data):
        fp = bytes(data[:8])
        cls = cache.get(fp)
        if cls is None:
            cls = registry.lookup(fp)
            if cls is None:
                raise DecodeError(f"unknown LCM fingerprint {fp.hex()}: pass its .lcm file with --lcm-types")
            cache[fp] = cls
        return cls.decode(data)

    if channel.schema_encoding == "lcm-fingerprint":  # eventlog: one fingerprint per channel key
        cls = registry.lookup(channel.schema_data)
        if cls is None:
            raise DecodeError(f"unknown LCM type (fingerprint {bytes(channel.schema_data).hex()}): "
                              "pass its .lcm definition with --lcm-types DIR")
        channel.type_name = f"{cls.__module__.rpartition('.')[0]}.{cls.__name__}".lstrip(".")
    return decode
