"""Reading one log into a ``Flight``: the first half of the per-file pipeline of :mod:`quadpath.analysis.analyze`
(open by content -> extract in one streaming pass -> assemble), its options and exit codes, and what a result
says of a failure. Below the figures computed from the flight (metrics, energy, the voltage prediction), so that
those may read a log file themselves (``predict_voltage(FILE)``) without importing the pipeline that uses them.
"""
from __future__ import annotations

import traceback
from dataclasses import dataclass, field

from .energy import EnergyOptions
from ..errors import (
    DecodeError,
    LogError,
    MappingError,
    NoSignalError,
    UnknownFormatError,
    UnreadableLogError,
)
from ..io import DEFAULT_LIMITS, LcmTypeRegistry, Limits, open_log, open_regular
from ..io.lcmtypes import looks_like_lcm_source
from .extract import extract
from .flight import Flight, FlightOptions, assemble
from .signals import MappingSpec

__all__ = ["AnalyzeOptions", "open_analysis_log", "read_flight", "failure", "log_summary", "EXIT_OK", "EXIT_INTERNAL",
           "EXIT_USAGE", "EXIT_WARNINGS", "EXIT_NO_SIGNAL", "EXIT_UNREADABLE", "EXIT_IMPLAUSIBLE"]

# The exit codes of a file's result (quadpath-analyze's, documented in quadpath.analysis.cli).
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_WARNINGS = 3  # only with --strict
EXIT_NO_SIGNAL = 4
EXIT_UNREADABLE = 5
EXIT_IMPLAUSIBLE = 6  # a figure no multirotor can have (plausibility.py), unless --allow-implausible


@dataclass
class AnalyzeOptions:
    mapping: list = field(default_factory=list)  #: [MappingSpec]
    lcm_types: list = field(default_factory=list)  #: folders / .lcm files
    path_spec: str | None = None  #: --path: built-in spec or CSV file; None: a path message in the log
    flight: FlightOptions = field(default_factory=FlightOptions)
    energy: EnergyOptions = field(default_factory=EnergyOptions)
    plot_dir: str | None = None
    progress: object = None  #: callable(bytes_read, size) or None
    fast: bool = True
    debug: bool = False
    limits: Limits = DEFAULT_LIMITS  #: what reading one file may cost (--limit NAME=VALUE)
    rate_hz: float | None = None  #: --rate: the logging rate of a CSV without a time column [Hz]
    info: bool = False  #: --info: list each channel's fields and types in the summary
    predict_voltage: bool = False  #: --predict-voltage: the battery model's voltage trace from the trajectory
    start_voltage: float | None = None  #: --start-voltage: resting voltage at take-off [V] (default: the log's)
    smoothing: float | None = None  #: --smoothing: sigma of the position smoothing [s] (default voltage.SMOOTHING_S)
    allow_implausible: bool = False  #: --allow-implausible: figures no multirotor can have give exit 0 (warned)
    tf_frame: tuple | None = None  #: --tf CHILD[:PARENT]: the /tf transform that gives the position (child, parent)
    predict_at: float | None = None  #: --at T: the in-flight voltage prediction T s after take-off [s]


def open_analysis_log(path: str, opt: AnalyzeOptions):
    """The log at ``path``, its reader chosen by content (``quadpath.io.open_log``) within ``opt.limits``.
    UnknownFormatError says so when the file is an LCM type definition rather than a log."""
    try:
        return open_log(path, opt.limits, {"rate_hz": opt.rate_hz} if opt.rate_hz else None)
    except UnknownFormatError as e:
        msg = str(e)
        try:
            with open_regular(path) as f:
                head = f.read(4096)
            if looks_like_lcm_source(head):
                msg = (f"{path}: this is an LCM type definition (.lcm source), not a log: "
                       "pass it with --lcm-types to decode logs that use it")
        except OSError:
            pass
        raise UnknownFormatError(msg) from None


def read_flight(log, opt: AnalyzeOptions, res: dict, keep_reconstructed: bool = False) -> Flight:
    """The first half of the per-file pipeline: one streaming pass over ``log`` (extract) assembled into a
    ``Flight``, with what the result dict ``res`` says of them (warnings, notes, summary, sources, time sources,
    window). Raises the errors ``failure`` turns into a result (NoSignalError for a log without messages, ...).
    ``keep_reconstructed`` keeps the dead-reckoned track beside the logged position (the figures draw it)."""
    registry = LcmTypeRegistry(opt.limits)
    registry.add_quadpath_types()
    if opt.lcm_types:
        registry.add_paths(opt.lcm_types)
    ex = extract(log, opt.mapping, registry, progress=opt.progress, fast=opt.fast, tf_frame=opt.tf_frame)
    res["warnings"] = list(log.warnings)
    res["notes"] = list(log.notes) + ex.notes + registry.notes
    res["summary"] = log_summary(log, ex, registry if opt.info else None)
    if ex.tf_channels:
        res["notes"].append(f"{', '.join(ex.tf_channels)} (tf2_msgs/TFMessage) not used: its transforms mix "
                            "frames; choose one with --tf CHILD[:PARENT] (e.g. --tf base_link:odom)")
    if opt.tf_frame:
        tf_groups = [g for g in ex.groups if g.select is not None]
        child, parent = opt.tf_frame
        want = f"child frame {child!r}" + (f" of parent {parent!r}" if parent else "")
        if not tf_groups:
            res["notes"].append(f"--tf: no tf2_msgs/TFMessage channel in this log")
        for g in tf_groups:
            if not len(g):
                res["notes"].append(f"--tf: no transform with {want} on {g.topic}")
            elif g.unselected:
                res["notes"].append(f"--tf: {g.topic}: {len(g)} transforms with {want} used, {g.unselected} "
                                    "messages without it skipped")
    _check_mapping_topics(opt.mapping, log, res)
    if ex.message_count == 0:
        raise NoSignalError("the log holds no messages")
    flight = assemble(ex, opt.flight, keep_reconstructed=keep_reconstructed)
    res["summary"]["zero"] = flight.zero
    res["summary"]["duration_s"] = _log_duration(
        log, flight.t0_ns, float(flight.t[-1]) if len(flight.t) else None)
    ex.groups = []  # the flight holds what it needs: free the raw columns before the metrics
    res["notes"] += flight.notes
    res["warnings"] += flight.warnings
    res["sources"] = flight.sources
    res["position_source"] = flight.position_source
    res["airborne_source"] = flight.airborne_source
    res["drift"] = flight.drift
    res["notes"] += _instance_notes(log, flight.sources)
    res["time_sources"] = flight.time_sources
    if opt.flight.window_label():
        res["window"] = opt.flight.window_label()
    return flight


def failure(e: Exception, debug: bool = False) -> dict:
    """What a result says of an exception raised while analysing a file: its ``error`` and ``exit_code`` (and,
    for a bug with ``debug``, its ``traceback``; call it inside the ``except`` block)."""
    if isinstance(e, ImportError):  # a missing package: its import guard's one line names it
        return {"error": str(e), "exit_code": EXIT_USAGE}
    if isinstance(e, (UnknownFormatError, UnreadableLogError)):
        return {"error": str(e), "exit_code": EXIT_UNREADABLE}
    if isinstance(e, (NoSignalError, DecodeError)):
        return {"error": str(e), "exit_code": EXIT_NO_SIGNAL}
    if isinstance(e, (MappingError, LogError, ValueError)):
        return {"error": f"{type(e).__name__}: {e}", "exit_code": EXIT_USAGE if isinstance(e, MappingError)
                else EXIT_NO_SIGNAL}
    out = {"error": f"internal error ({type(e).__name__}: {e}); please report it", "exit_code": EXIT_INTERNAL}
    if debug:  # a bug: reported without a traceback unless --debug
        out["traceback"] = traceback.format_exc()
    return out


def _log_duration(log, t0_ns: int, flight_last_s: float | None = None) -> float | None:
    """The whole log's duration from its zero (what pyulog and Flight Review print) [s]: to the last stamp of any
    channel within one clock span of the zero (a channel whose stamps jumped to another epoch counts to the end of
    the analysed flight only, which is what is analysed of it)."""
    from .signals import MAX_CLOCK_SPAN_NS

    lasts = [c.last_ns for c in log.channels.values() if c.last_ns]
    lasts = [v for v in lasts if abs(v - t0_ns) <= MAX_CLOCK_SPAN_NS]
    if flight_last_s is not None:
        lasts.append(t0_ns + int(flight_last_s * 1e9))
    if not lasts:
        return None
    return (max(lasts) - t0_ns) * 1e-9


def _instance_notes(log, sources: dict) -> list[str]:
    """Topics logged in several instances (ULog multi-id, DataFlash instance column): which one was used."""
    groups: dict[str, list[str]] = {}
    for c in log.channels.values():
        base = c.topic.rsplit("[", 1)[0] if c.topic.endswith("]") else c.topic
        groups.setdefault(base, []).append(c.topic)
    used = set(sources.values())
    out = []
    for base, topics in groups.items():
        if len(topics) > 1:
            pick = [t for t in topics if t in used]
            out.append(f"{base}: {len(topics)} instances ({', '.join(sorted(topics))}); "
                       + (f"the analysis uses {', '.join(pick)}" if pick else "none of them is used")
                       + " (map another with --signal SIGNAL=TOPIC[k]:FIELD)")
    return out


def _check_mapping_topics(mapping: list[MappingSpec], log, res) -> None:
    topics = {c.topic for c in log.channels.values()}
    for spec in mapping:
        if spec.constant is not None:  # SIGNAL=NUMBER names no topic
            continue
        if spec.topic not in topics:
            res["notes"].append(f"--signal {spec.signal}: topic {spec.topic!r} is not in this log "
                                f"(topics: {', '.join(sorted(topics)) or 'none'})")


#: Fields --info lists in all, over every channel (each type once) [count].
MAX_INFO_FIELDS = 20_000


def log_summary(log, ex, fields_registry=None) -> dict:
    """What the file holds; with ``fields_registry`` (--info) each channel's fields and their types."""
    from .decoders import channel_fields

    chans = []
    firsts, lasts = [], []
    typed: dict = {}  # --info: each type's fields computed once, MAX_INFO_FIELDS listed in all
    listed = 0
    for key, c in log.channels.items():
        sig = (ex.channel_signals.get(key, []) if ex else [])
        chans.append({"topic": c.topic, "type": c.type_name, "encoding": c.encoding, "count": c.count,
                      "rate_hz": c.rate_hz, "signals": list(sig)})
        if fields_registry is not None:
            tkey = (c.encoding, c.type_name) if c.type_name else None
            fl = typed.get(tkey) if tkey is not None else None
            if fl is None and listed < MAX_INFO_FIELDS:  # each type's fields computed once
                fl = [list(f) for f in channel_fields(log, c, fields_registry)]
                if tkey is not None:
                    typed[tkey] = fl
            if fl is not None and listed < MAX_INFO_FIELDS:
                chans[-1]["fields"] = fl[:MAX_INFO_FIELDS - listed]
                listed += len(chans[-1]["fields"])
            else:
                chans[-1]["fields_omitted"] = True
        if c.first_ns is not None:
            if c.first_ns:  # 0: a message never stamped (PX4 logs a few so), not the log's start
                firsts.append(c.first_ns)
            if c.last_ns:
                lasts.append(c.last_ns)
    chans.sort(key=lambda c: c["topic"])
    start = getattr(log, "start_ns", None)
    zero = start if start is not None else (min(firsts) if firsts else None)
    out = {"format": log.format, "profile": log.profile, "messages": sum(c["count"] for c in chans),
           "duration_s": _log_duration(log, zero) if zero is not None else None, "channels": chans,
           "zero": (getattr(log, "start_label", "") or "the log's start") if start is not None
           else "the earliest stamp"}
    if fields_registry is not None:  # --info: the log's own text messages and parameters, as pyulog lists them
        t0 = getattr(log, "start_ns", None)
        t0 = t0 if t0 is not None else (min(firsts) if firsts else 0)
        out["log_messages"] = [{"t_s": (t - t0) * 1e-9, "level": lvl, "text": txt}
                               for t, lvl, txt in getattr(log, "log_messages", [])]
        if getattr(log, "log_messages_dropped", 0):
            out["log_messages_dropped"] = log.log_messages_dropped
        changes = getattr(log, "param_changes", {}) or {}
        defaults = getattr(log, "param_defaults", {}) or {}
        params = []
        for name, value in sorted((getattr(log, "params", {}) or {}).items()):
            row = {"name": name, "value": value}
            if name in changes:
                row["changed"] = [{"t_s": (t - t0) * 1e-9, "value": v} for t, v in changes[name]]
            if name in defaults and defaults[name] != value:
                row["default"] = defaults[name]
            params.append(row)
        out["params"] = params
    return out
