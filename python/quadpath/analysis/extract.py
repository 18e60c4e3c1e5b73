"""One streaming pass over a log: decode only the channels that map to signals, collect arrays.

The routing is the reader's own (``iter_messages(topics=...)``): a channel is set up once, when the reader
first sees it; channels with no mapping are counted (for the summary) but never yielded nor decoded. A channel whose decoder
cannot be built, or whose messages fail to decode, is skipped with a note; the rest goes on.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..io import Channel, LcmTypeRegistry, LogReader
from ..errors import DecodeError, MappingError
from .decoders import channel_fields, make_decoder
from .fastdecode import FastCollector
from .signals import (
    PATH_TYPES,
    MappingSpec,
    ReferencePathMsg,
    SignalGroup,
    known_mapping,
    normalize_type,
    path_from_message,
    csv_mapping,
    stamp_getter,
    stamp_label,
    TF_TYPE,
    tf_mapping,
)

_MAX_DECODE_FAILURES = 20  # consecutive failures before a channel is given up


@dataclass
class Extraction:
    log: LogReader
    groups: list[SignalGroup] = field(default_factory=list)
    path: ReferencePathMsg | None = None
    notes: list[str] = field(default_factory=list)
    message_count: int = 0
    channel_signals: dict = field(default_factory=dict)  # channel key -> [signals]
    fast_channels: list = field(default_factory=list)  # topics decoded by the vectorised decoders
    constants: dict = field(default_factory=dict)  # signal -> value (--signal vy=0)
    tf_channels: list = field(default_factory=list)  # /tf channels left unmapped (no --tf frame chosen)


class _ChannelState:
    __slots__ = ("decode", "fails", "fast", "group", "is_path", "ok", "sink")

    def __init__(self):
        self.sink = None
        self.decode = None
        self.group: SignalGroup | None = None
        self.is_path = False
        self.fails = 0
        self.ok = 0
        self.fast = None


def extract(log: LogReader, mapping: list[MappingSpec] | None = None,
            lcm_registry: LcmTypeRegistry | None = None,
            progress: Callable[[int, int], None] | None = None,
            fast: bool = True, tf_frame: tuple | None = None) -> Extraction:
    """Reads ``log`` once and returns the mapped signals. ``progress(bytes_read, size)`` is called now and then.
    ``tf_frame`` (child, parent or None): the transform of ``tf2_msgs/TFMessage`` channels that gives the
    position and yaw (``--tf``); without it /tf is not mapped (its frames would be mixed)."""
    mapping = mapping or []
    if lcm_registry is None:
        lcm_registry = LcmTypeRegistry(log.limits)
        lcm_registry.add_quadpath_types()
    by_topic: dict[str, list[MappingSpec]] = {}
    out = Extraction(log=log)
    for spec in mapping:
        if spec.constant is not None:
            out.constants[spec.signal] = spec.constant
        else:
            by_topic.setdefault(spec.topic, []).append(spec)
    log.progress = progress
    states: dict[object, _ChannelState | None] = {}

    def route(ch: Channel) -> bool:  # once per channel: decode it only if it maps to a signal or a path
        st = states[ch.key] = _setup(log, ch, by_topic, lcm_registry, out, fast, tf_frame)
        # the vectorised decoders take runs of messages as blocks, straight from the reader's buffer
        ch.blocks = st is not None and isinstance(st.fast, FastCollector)
        return st is not None

    for ch, t, data in log.iter_messages(topics=route):
        st = states[ch.key]
        if st is None:  # given up after too many decode failures
            continue
        if type(t) is np.ndarray:  # a block of messages (only for the channels that take them)
            st.fast.add_block(t, data)
            continue
        sink = st.sink
        if sink is not None:  # the vectorised decoders' hot path: append to the batch, decode it when full
            sink[0](t)
            sink[1](data)
            if len(sink[2]) >= sink[3]:
                st.fast.flush()
            continue
        if st.fast is not None:  # the first message sizes the batch
            st.fast.add(t, data)
            st.sink = (st.fast.t.append, st.fast.data.append, st.fast.data, st.fast.batch)
            continue
        try:
            msg = st.decode(data)
        except Exception as e:
            st.fails += 1
            if st.ok == 0 and st.fails >= _MAX_DECODE_FAILURES:
                out.notes.append(f"channel {ch.topic!r}: skipped, {st.fails} messages failed to decode "
                                 f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})")
                states[ch.key] = None
            continue
        st.ok += 1
        if st.is_path:
            p = path_from_message(ch.type_name, msg)
            if p is not None and len(p.points) >= 2:
                p.topic = ch.topic
                out.path = p
        else:
            st.group.add(t, msg)
    for key, st in states.items():
        if st is None:
            continue
        if st.fast is not None:
            st.fast.flush()
            st.ok += st.fast.count
            st.fails += st.fast.failed
            out.fast_channels.append(log.channels[key].topic if key in log.channels else str(key))
        ch = log.channels.get(key)
        topic = ch.topic if ch else str(key)
        if st.fails and st.ok:
            out.notes.append(f"channel {topic!r}: {st.fails} of {st.fails + st.ok} messages undecodable, skipped")
        elif st.fails and not st.ok:
            out.notes.append(f"channel {topic!r}: no message decoded ({st.fails} failed)")
        if st.group is not None and st.group.errors:
            out.notes.append(f"channel {topic!r}: {st.group.errors} messages lacked a mapped field "
                             f"({st.group.first_error})")
    for key, st in states.items():  # a field the user named that the channel's messages lack: say which exist
        if st is None or st.group is None or not st.group.user or len(st.group) or not st.group.errors:
            continue
        ch = log.channels.get(key)
        specs = by_topic.get(ch.topic, []) if ch is not None else []
        fields = channel_fields(log, ch, lcm_registry) if ch is not None else []
        names = [f for f, _ in fields]
        bad = [s for s in specs if s.field not in names and s.field.split("[")[0] not in
               {n.split("[")[0] for n in names}] or specs
        listing = ", ".join(names[:60]) + (f", ... ({len(names)} in all)" if len(names) > 60 else "")
        if all(s.field in names for s in specs):
            raise MappingError(f"--signal {specs[0].signal}={specs[0].topic}:{specs[0].field}: the field is not "
                               f"a number in the messages of {ch.topic!r} ({st.group.first_error})")
        raise MappingError(
            f"--signal {bad[0].signal}={bad[0].topic}:{bad[0].field}: no field {bad[0].field!r} in the messages "
            f"of {ch.topic if ch else key!r} ({st.group.first_error}); "
            + (f"its fields: {listing}" if names else "run with --info to see the topics and their fields"))
    if progress is not None:
        progress(log.size, log.size)
    out.message_count = log.message_total
    out.notes = list(dict.fromkeys(out.notes))
    return out


# liblcm publishes this once per udpm instance to check the multicast loopback; every recording holds it.
_LCM_INTERNAL_CHANNELS = frozenset({"LCM_SELF_TEST"})


def _setup(log, ch: Channel, by_topic, registry, out: Extraction, fast: bool,
           tf_frame: tuple | None = None) -> _ChannelState | None:
    user = by_topic.get(ch.topic, [])
    ch_type = normalize_type(ch.type_name)
    auto = known_mapping(ch.type_name, ch.topic) if ch.type_name else None
    select = None
    if ch_type == TF_TYPE and not user:
        if tf_frame is None:
            out.tf_channels.append(ch.topic)
            return None
        auto, select = tf_mapping(*tf_frame)
        fast = False  # the transform is chosen per message
    if ch.encoding == "csv":
        auto = csv_mapping(bytes(ch.schema_data).decode("utf-8", "replace").split(",")) or None
    is_path = ch_type in PATH_TYPES
    if ch.encoding == "lcm" and not ch.type_name:
        if ch.topic in _LCM_INTERNAL_CHANNELS and not user:
            return None  # liblcm's own traffic, not a signal: no note
        # The LCM type is only known after the fingerprint lookup, done by building the decoder.
        try:
            dec = make_decoder(log, ch, registry)
        except DecodeError as e:
            out.notes.append(f"{e} (skipped)")
            return None
        ch_type = normalize_type(ch.type_name)
        auto = known_mapping(ch.type_name, ch.topic)
        is_path = ch_type in PATH_TYPES
    else:
        dec = None
    if not user and auto is None and not is_path:
        return None
    st = _ChannelState()
    st.is_path = is_path and not user
    if not st.is_path:
        names, getters = [], []
        user_names = {s.signal for s in user}
        for s in user:
            names.append(s.signal)
            getters.append(s.getter())
        for name, g in auto or []:
            if name not in user_names:
                names.append(name)
                getters.append(g)
        st.group = SignalGroup(ch.topic, ch.type_name, names, getters, user=bool(user),
                               stamp=stamp_getter(ch.type_name), stamp_kind=stamp_label(ch.type_name),
                               reader_time=getattr(log, "time_label", "log time"), select=select)
        if select is not None:  # the chosen transform's own header.stamp
            st.group.stamp = lambda m: int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
            st.group.stamp_kind = "message stamps (the transform's header.stamp)"
        out.groups.append(st.group)
        out.channel_signals[ch.key] = names
        if fast and not user:
            from .fastdecode import make_fast_collector

            st.fast = make_fast_collector(ch, st.group, registry, log)
            if st.fast is not None:
                return st
    else:
        out.channel_signals[ch.key] = ["reference path"]
    if dec is None:
        try:
            dec = make_decoder(log, ch, registry)
        except DecodeError as e:
            out.notes.append(f"{e} (skipped)")
            if st.group is not None:
                out.groups.remove(st.group)
            out.channel_signals.pop(ch.key, None)
            return None
    st.decode = dec
    return st
