"""From extracted signal groups to one flight: a common time base, the position used for the
metrics (logged or reconstructed, Section V), yaw, speed, airborne mask and electrical series.

Which group gives a signal: a user mapping first, then the recognised types in the order of
:data:`TYPE_PRIORITY`, then the channel with most samples. The chosen topic is recorded in
``Flight.sources`` so the output can say where each number came from.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import NoSignalError
from .extract import Extraction
from .reconstruction import dead_reckon, drift, unwrap, unwrap_interp
from .signals import MAX_CLOCK_SPAN_NS, PHYSICAL_RANGES, SIGNAL_UNITS, ReferencePathMsg, SignalGroup, normalize_type

_BLOCK = 65536

#: The electrical signals the energy computation uses (energy.py).
ELECTRICAL_SIGNALS = ("current", "voltage", "soc", "charge_mah", "energy_wh")

#: Below this a logged pack voltage is no LiPo pack at all (one cell's cut-off is about 3.0 V, models.md
#: section 4; with a margin for sag) [V]: the power module is absent or broken, and no energy is computed.
MIN_PACK_VOLTAGE_V = 2.5

TYPE_PRIORITY = [
    "quadpath_msgs.vehicle_state_t", "ardrone_autonomy/Navdata", "nav_msgs/Odometry",
    "geometry_msgs/PoseStamped", "geometry_msgs/TwistStamped", "geometry_msgs/Twist", "sensor_msgs/Imu",
    "quadpath_msgs.battery_state_t", "sensor_msgs/BatteryState", "quadpath_msgs.velocity_command_t",
]


@dataclass
class FlightOptions:
    """How to turn signals into a flight."""

    yaw_sign: float = 1.0  #: +1 REP-103 (counter-clockwise positive), -1 flips the logged yaw
    position: str = "auto"  #: auto (logged if present, else reconstructed) | logged | reconstructed
    airborne_altitude: float = 0.2  #: altitude above which the vehicle counts as airborne [m] (no flying flag)
    start: tuple | None = None  #: dead-reckoning start (x, y[, z]) [m]; default the first logged position or 0
    t_from: float | None = None  #: analysed window start, seconds since the log's zero [s] (--from)
    t_to: float | None = None  #: analysed window end [s] (--to)
    settle: float | None = None  #: seconds after the first airborne sample left out (take-off, settling) [s]

    def __post_init__(self):
        if self.yaw_sign not in (1.0, -1.0, 1, -1):
            raise ValueError(f"yaw_sign must be +1 or -1, got {self.yaw_sign!r}")
        if self.position not in ("auto", "logged", "reconstructed"):
            raise ValueError(f"position must be auto, logged or reconstructed, got {self.position!r}")
        if self.start is not None:
            st = tuple(float(v) for v in self.start)
            if len(st) not in (2, 3) or not all(np.isfinite(st)):
                raise ValueError(f"start must be 2 or 3 finite numbers (x, y[, z]), got {self.start!r}")
            self.start = st if len(st) == 3 else (*st, 0.0)
        for name in ("t_from", "t_to", "settle"):
            v = getattr(self, name)
            if v is not None and not np.isfinite(v):
                raise ValueError(f"{name} must be a finite number of seconds, got {v!r}")
        if self.settle is not None and self.settle < 0:
            raise ValueError(f"settle must be >= 0 s, got {self.settle!r}")
        if self.t_from is not None and self.t_to is not None and self.t_to <= self.t_from:
            raise ValueError(f"the window is empty: --to {self.t_to:g} s is not after --from {self.t_from:g} s")

    def window_label(self) -> str:
        """The analysed window as the output states it ("" for the whole flight)."""
        parts = []
        if self.t_from is not None:
            parts.append(f"from {self.t_from:g} s")
        if self.t_to is not None:
            parts.append(f"to {self.t_to:g} s")
        if self.settle:
            parts.append(f"{self.settle:g} s after take-off left out (settle)")
        return ", ".join(parts)


@dataclass
class Flight:
    t0_ns: int                         #: the log's zero [ns, in the clock of its stamps] (see ``zero``)
    t: np.ndarray                      #: time of the position samples since the log's zero [s]
    position: np.ndarray               #: (N, 3) positions used for the metrics [m]
    position_source: str
    airborne: np.ndarray               #: (N,) bool
    airborne_source: str
    speed: np.ndarray                  #: (N,) speed [m/s]
    yaw: np.ndarray | None = None
    reconstructed: np.ndarray | None = None
    logged_t: np.ndarray | None = None
    logged: np.ndarray | None = None
    drift: dict = field(default_factory=dict)
    electrical: dict = field(default_factory=dict)   #: signal -> (t [s], values)
    desired_speed: tuple | None = None               #: (t [s], V_d [m/s])
    sources: dict = field(default_factory=dict)      #: signal -> topic
    path: ReferencePathMsg | None = None
    notes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)  #: rejected samples (timestamps, non-physical values)
    battery_issue: str = ""  #: why the logged battery signals are not physical ("" when they may be)
    modes: tuple | None = None  #: (t [s], mode number, type name) of the autopilot's flight mode
    no_position: str = ""  #: why the log gives no position ("" when it gives one)
    time_sources: dict = field(default_factory=dict)  #: topic -> what timed its samples
    zero: str = ""  #: what t = 0 is (the format's own start, or the earliest stamp)
    params: dict = field(default_factory=dict)  #: the log's parameters at its start (PX4 'P', ArduPilot PARM)


def _rank(g: SignalGroup) -> tuple:
    from .autopilot import COLUMN_PRIORITY

    t = normalize_type(g.type_name)
    order = TYPE_PRIORITY + COLUMN_PRIORITY
    pri = order.index(t) if t in order else len(order)
    # a multi-instance topic (ULog "battery_status[1]", DataFlash "XKF1[1]"): instance 0 first
    tail = g.topic.rsplit("[", 1)[1].rstrip("]") if g.topic.endswith("]") and "[" in g.topic else "0"
    inst = int(tail) if tail.isdigit() else 1 << 16  # a tlog's other source ("[sys2]", "[sys1:191]"): after every instance
    return (0 if g.user else 1, pri, inst, -len(g))


def _best(groups, *names) -> tuple[SignalGroup, np.ndarray, dict] | None:
    for g in sorted(groups, key=_rank):
        if all(n in g.names for n in names) and len(g):
            t, cols = g.arrays()
            if all(np.any(np.isfinite(cols[n])) for n in names):
                return g, t, cols
    return None


def _combined(groups, *names):
    """Like _best, but the signals may come from different channels: the first one's channel gives the
    time base, the others are interpolated onto it (angles unwrapped)."""
    b = _best(groups, *names)
    if b is not None:
        return b
    first = _best(groups, names[0])
    if first is None:
        return None
    g, t, cols = first
    cols = dict(cols)
    topics = [g.topic]
    for n in names[1:]:
        if n in cols and np.any(np.isfinite(cols[n])):
            continue
        o = _best(groups, n)
        if o is None:
            return None
        tt = o[1].astype(float)
        cols[n] = (unwrap_interp(t.astype(float), tt, o[2][n]) if n == "yaw"
                   else np.interp(t.astype(float), tt, o[2][n]))
        topics.append(o[0].topic)
    label = SignalGroup(" + ".join(dict.fromkeys(topics)), g.type_name, list(cols), [], user=g.user)
    return label, t, cols


def assemble(ex: Extraction, options: FlightOptions | None = None, keep_reconstructed: bool = True) -> Flight:
    """Builds the flight; raises NoSignalError when nothing gives a position or velocity.

    ``keep_reconstructed=False``: when the logged position is used, the dead-reckoned one is only needed for
    the drift, and ``Flight.reconstructed`` is left None (long logs: less memory; the plots draw it).
    """
    opt = options or FlightOptions()
    groups = [g for g in ex.groups if len(g)]
    _add_constants(groups, ex.constants)
    clock_warnings: list[str] = []
    groups = _one_clock(groups, clock_warnings)
    starts = [int(g.arrays()[0][0]) for g in groups if len(g.arrays()[0])]
    t0, zero = _log_zero(getattr(ex.log, "start_ns", None), getattr(ex.log, "start_label", ""), starts)
    vel = _combined(groups, "vx", "vy")
    pos = _combined(groups, "x", "y")
    no_position = ""
    if vel is None and pos is None:
        no_position = _never_valid(groups)
    if vel is None and pos is None and not no_position:
        found = sorted({n for g in groups for n in g.names})
        raise NoSignalError(
            "no usable position or velocity signal (need body velocities vx, vy with a yaw, or a position x, y)"
            + (f"; found only: {', '.join(found)}" if found else "; no recognised message type")
            + ". Map one with --signal, e.g. --signal vx=/topic:field@mm/s")
    sources: dict[str, str] = {}
    notes: list[str] = []
    tcache: dict[int, np.ndarray] = {}

    def secs(t_ns: np.ndarray) -> np.ndarray:
        """Log time [ns] -> seconds since the start, one array per distinct input (shared)."""
        key = id(t_ns)
        if key not in tcache:
            out = np.empty(len(t_ns))
            for a in range(0, len(t_ns), _BLOCK):  # in blocks: no full-length int64 temporary
                np.multiply(t_ns[a:a + _BLOCK] - t0, 1e-9, out=out[a:a + _BLOCK])
            tcache[key] = out
        return tcache[key]

    logged_t = logged = None
    if pos is not None:
        g, t, cols = pos
        logged_t = secs(t)
        logged = np.empty((len(t), 3))
        logged[:, 0] = cols["x"]
        logged[:, 1] = cols["y"]
        logged[:, 2] = cols["z"] if "z" in cols else 0.0
        np.nan_to_num(logged[:, 2], copy=False)
        ok = np.isfinite(logged[:, 0]) & np.isfinite(logged[:, 1])
        if not ok.all():  # an estimator's invalid samples (PX4 xy_valid = 0): left out, and said
            notes.append(f"{g.topic}: {len(ok) - np.count_nonzero(ok)} of {len(ok)} positions not valid "
                         "(NaN or flagged invalid by the estimator): left out")
            logged_t, logged = logged_t[ok], logged[ok]
        if logged_t is secs(t):  # every row kept: the flight holds the positions now, the channel need not
            g.release("x", "y", "z")
        k = remove_spikes(logged_t, logged)
        if k:
            notes.append(f"{g.topic}: {k} one-sample position spikes (out and back faster than "
                         f"{SPIKE_SPEED_MPS:g} m/s) replaced by their neighbours' mean")
        sources["position"] = g.topic
    reconstructed = yaw_rec = None
    t_rec = None
    if vel is not None:
        g, t, cols = vel
        t_rec = secs(t)
        if "yaw" in cols and np.any(np.isfinite(cols["yaw"])):
            yaw = cols["yaw"]
            sources["yaw"] = g.topic
        else:
            yg = _best(groups, "yaw")
            if yg is None:
                yaw = None
                notes.append(f"velocities on {g.topic!r} but no yaw anywhere: cannot rotate them to the world "
                             "frame (Section V); map one with --signal yaw=TOPIC:FIELD")
            else:
                yaw = unwrap_interp(t_rec, (yg[1] - t0) * 1e-9, yg[2]["yaw"])
                sources["yaw"] = yg[0].topic
        if yaw is not None:
            alt = _best(groups, "altitude")
            altitude = None
            if alt is not None:
                altitude = np.interp(t_rec, (alt[1] - t0) * 1e-9, alt[2]["altitude"])
                sources["altitude"] = alt[0].topic
            vz = cols.get("vz")
            start = (0.0, 0.0, 0.0)
            if opt.start is not None:
                start = opt.start
            elif logged is not None and len(logged):
                start = tuple(np.array([np.interp(t_rec[0], logged_t, logged[:, k]) for k in range(3)]))
            reconstructed = dead_reckon(t_rec, cols["vx"], cols["vy"], yaw, vz=vz, altitude=altitude,
                                        yaw_sign=opt.yaw_sign, start=start)
            yaw_rec = yaw
            sources["velocity"] = g.topic
    use_logged = logged is not None and (opt.position == "logged" or
                                         (opt.position == "auto") or reconstructed is None)
    if opt.position == "reconstructed" and reconstructed is None:
        raise NoSignalError("--position reconstructed needs body velocities and a yaw, which the log lacks")
    if opt.position == "logged" and logged is None:
        raise NoSignalError("--position logged needs a logged position (x, y), which the log lacks")
    if opt.position == "reconstructed":
        use_logged = False
    if use_logged:
        t_used, p_used = logged_t, logged
        psrc = f"logged ({sources['position']})"
    elif reconstructed is not None:
        t_used, p_used = t_rec, reconstructed
        psrc = f"reconstructed, Section V ({sources['velocity']}, yaw {sources.get('yaw')})"
    elif no_position:
        # no position at all (a log on the ground, an estimator without a fix): the flight is the timeline
        # of its longest channel, with no position; the metrics say why there is no distance
        g = max(groups, key=len)
        t_used = secs(g.arrays()[0])
        p_used = np.full((len(t_used), 3), np.nan)
        psrc = f"none ({no_position})"
    else:
        raise NoSignalError("; ".join(notes) or "no usable position")
    d = drift(t_rec, reconstructed, logged_t, logged) if (reconstructed is not None and logged is not None) else {}
    have_rec = reconstructed is not None
    if use_logged and not keep_reconstructed:
        reconstructed = None  # used for the drift only: free it before the next arrays
    # speed: from the logged velocities where there are any (differenced positions amplify every stamp's
    # jitter), else from the positions
    if vel is not None:
        c = vel[2]
        sp = np.square(c["vx"])  # |v| in place: one array on long logs
        sp += np.square(c["vy"])
        if "vz" in c:
            sp += np.square(c["vz"])
        np.sqrt(sp, out=sp)
        ok = np.isfinite(sp)
        tv = secs(vel[1])
        if tv is t_used and ok.all():  # the same channel gives both: no interpolation, no copy
            speed = sp
        elif use_logged and np.count_nonzero(ok) >= 2:
            speed = np.interp(t_used, tv, sp) if ok.all() else np.interp(t_used, tv[ok], sp[ok])
        else:
            speed = np.nan_to_num(sp, copy=False)
        sources["speed"] = f"logged velocity ({vel[0].topic})"
        vel[0].release("vx", "vy", "vz")  # dead-reckoned and turned into speed: not needed again
    else:
        speed = _speed_from_positions(t_used, p_used)
        sources["speed"] = f"positions differenced over {SPEED_WINDOW_S:g} s"
    airborne, asrc = _airborne(groups, t0, t_used, p_used, sources, opt)
    electrical = {}
    for name in ELECTRICAL_SIGNALS:
        b = _best(groups, name)
        if b is not None:
            ok = np.isfinite(b[2][name])
            if np.count_nonzero(ok) >= 2:
                ts = secs(b[1])
                electrical[name] = (ts, b[2][name]) if ok.all() else (ts[ok], b[2][name][ok])
                sources[name] = b[0].topic
    vd = _best(groups, "desired_speed")
    desired = None
    if vd is not None:
        desired = ((vd[1] - t0) * 1e-9, vd[2]["desired_speed"])
        sources["desired_speed"] = vd[0].topic
    if yaw_rec is not None and use_logged and have_rec:
        yaw_out = np.interp(t_used, t_rec, unwrap(yaw_rec))
    elif yaw_rec is not None and not use_logged:
        yaw_out = yaw_rec
    else:
        yg = _best(groups, "yaw")
        yaw_out = unwrap_interp(t_used, (yg[1] - t0) * 1e-9, yg[2]["yaw"]) if yg else None
    window = _window_mask(t_used, airborne, opt)
    if window is not None:
        airborne = airborne & window
        notes.append(f"analysed window: {opt.window_label()} (times since the log's zero); "
                     f"{float(np.count_nonzero(window)) / max(1, len(window)) * 100:.0f} % of the samples")
    battery_issue = _battery_issue(groups, electrical, sources, t_used, airborne)
    modes = None
    mg = _best(groups, "mode")
    if mg is not None:
        modes = (secs(mg[1]), mg[2]["mode"], normalize_type(mg[0].type_name))
        sources["mode"] = mg[0].topic
    path = ex.path
    if path is None:
        path = _setpoint_path(groups, secs, t_used, airborne, sources, notes)
    warnings: list[str] = clock_warnings
    time_sources = {}
    for g in groups:
        time_sources[g.topic] = g.time_source or g.reader_time
        if g.reordered:
            notes.append(f"channel {g.topic!r}: {g.reordered} samples out of time order in the file (sorted)")
        if g.duplicates:
            notes.append(f"channel {g.topic!r}: {g.duplicates} samples repeat the time of the one before "
                         "(a re-sent message or a coarse clock): dropped, one sample per time")
    for g in groups:
        if g.outliers:
            warnings.append(f"channel {g.topic!r}: {g.outliers} of {len(g)} samples with implausible timestamps "
                            f"(outside the bulk of the channel's times) dropped")
        for name, k in g.rejected.items():
            lo, hi = PHYSICAL_RANGES[name]
            warnings.append(f"channel {g.topic!r}: {k} samples of {name} outside [{lo:g}, {hi:g}] "
                            f"{SIGNAL_UNITS[name]} (not physical) rejected")
    return Flight(t0_ns=t0, zero=zero, params=dict(getattr(ex.log, "params", {}) or {}), t=t_used, position=p_used, position_source=psrc, airborne=airborne,
                  airborne_source=asrc, speed=speed, yaw=yaw_out, reconstructed=reconstructed,
                  logged_t=logged_t, logged=logged, drift=d, electrical=electrical, desired_speed=desired,
                  sources=sources, path=path, notes=notes, warnings=warnings, battery_issue=battery_issue,
                  modes=modes, no_position=no_position, time_sources=time_sources)


def _log_zero(start_ns, label: str, starts: list[int]) -> tuple[int, str]:
    """(t0 [ns], what it is): the log's own zero where its format has one (the ULog header's start, a bag's start,
    ...: where the format's own tools count from) and it lies within one clock span of the data; else the
    earliest stamp of the data."""
    first = min(starts) if starts else 0
    if start_ns is not None and (not starts or abs(int(start_ns) - first) <= MAX_CLOCK_SPAN_NS):
        return int(start_ns), label or "the log's start"
    if start_ns is not None:
        return first, (f"the earliest stamp of the analysed channels ({label or 'the log start'} lies "
                       f"{abs(int(start_ns) - first) * 1e-9:.3g} s away, in another clock)")
    return first, "the earliest stamp of the analysed channels"


def _one_clock(groups, warnings: list[str]) -> list:
    """The channels whose (plausible) times lie within one clock span of the main channel's (the one with most
    samples); a channel wholly in another epoch (timed by GPS time while the rest is boot time, or after a clock
    jump) is left out with a warning, so the analysed flight has one consistent clock."""
    spans = []
    for g in groups:
        t = g.arrays()[0]
        if len(t):
            spans.append((len(t), int(t[0]), int(t[-1]), g))
    if len(spans) < 2:
        return groups
    _n, lo, hi, _g = max(spans, key=lambda s: s[0])
    keep = []
    for n, a, b, g in spans:
        if a > hi + MAX_CLOCK_SPAN_NS or b < lo - MAX_CLOCK_SPAN_NS:
            warnings.append(f"channel {g.topic!r}: its {n} samples lie {min(abs(a - hi), abs(lo - b)) * 1e-9:.3g} s "
                            "from the rest of the log, in another clock (a clock jump): left out")
        else:
            keep.append(g)
    return keep


#: A logged position that leaves and comes back within one sample faster than this is a glitch of the log,
#: not motion [m/s] (faster than multirotors of this class fly, models.md section 2: the AR.Drone tops at
#: about 5 m/s; a racing quad at about 30).
SPIKE_SPEED_MPS = 30.0


def remove_spikes(t: np.ndarray, p: np.ndarray) -> int:
    """Replaces one-sample spikes of ``p`` (N, 3) in place (out and back faster than SPIKE_SPEED_MPS while
    the neighbours agree); returns how many. In blocks: few temporaries on long logs."""
    n = len(t)
    found = 0
    for a in range(1, n - 1, _BLOCK):
        b = min(n - 1, a + _BLOCK)  # candidates a..b-1, each with both neighbours
        prev, mid, nxt = p[a - 1:b - 1], p[a:b], p[a + 1:b + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.linalg.norm(mid - prev, axis=1) / (t[a:b] - t[a - 1:b - 1])
            back = np.linalg.norm(nxt - mid, axis=1) / (t[a + 1:b + 1] - t[a:b])
            across = np.linalg.norm(nxt - prev, axis=1) / (t[a + 1:b + 1] - t[a - 1:b - 1])
        idx = np.flatnonzero((out > SPIKE_SPEED_MPS) & (back > SPIKE_SPEED_MPS) & (across < SPIKE_SPEED_MPS)) + a
        if len(idx):
            p[idx] = 0.5 * (p[idx - 1] + p[idx + 1])
            found += len(idx)
    return int(found)


def _add_constants(groups, constants: dict) -> None:
    """A constant signal (``--signal vy=0``) becomes a column of the channels it completes: the
    user-mapped ones, else every channel that lacks it."""
    if not constants:
        return
    targets = [g for g in groups if g.user] or groups
    for name, value in constants.items():
        for g in targets:
            if name in g.names:
                continue
            t, cols = g.arrays()
            cols[name] = np.full(len(t), float(value))
            g.names.append(name)


def _window_mask(t: np.ndarray, airborne: np.ndarray, opt: FlightOptions) -> np.ndarray | None:
    """Samples inside the analysed window (None: the whole flight). Every metric is over airborne samples,
    so the window narrows the airborne mask; the energy takes the same span."""
    if opt.t_from is None and opt.t_to is None and not opt.settle:
        return None
    m = np.ones(len(t), dtype=bool)
    if opt.t_from is not None:
        m &= t >= opt.t_from
    if opt.t_to is not None:
        m &= t <= opt.t_to
    if opt.settle and np.any(airborne):
        m &= t >= t[np.argmax(airborne)] + opt.settle
    return m


def _never_valid(groups) -> str:
    """Why a log that has position or velocity channels gives no position ("" when it has none at all)."""
    why = []
    for g in groups:
        if not any(n in g.names for n in ("x", "y", "vx", "vy")):
            continue
        _t, cols = g.arrays()
        names = [n for n in ("x", "y", "vx", "vy") if n in cols]
        if all(not np.any(np.isfinite(cols[n])) for n in names):
            why.append(f"{g.topic}: {', '.join(names)} never valid in its {len(g)} samples (the estimator "
                       "had no horizontal position or velocity: no GPS fix, or the vehicle never left the ground)")
    return "; ".join(why)


def _battery_issue(groups, electrical, sources, t, airborne) -> str:
    """Why the logged battery signals are not a physical pack ("" when they may be one)."""
    if "voltage" not in electrical:
        return ""
    tv, v = electrical["voltage"]
    if np.any(airborne):
        ta = t[airborne]
        m = (tv >= ta[0]) & (tv <= ta[-1])
        if np.count_nonzero(m) >= 2:
            v = v[m]
    med = float(np.median(v))
    if med >= MIN_PACK_VOLTAGE_V:
        return ""
    return (f"the battery voltage on {sources.get('voltage')} reads {float(np.min(v)):.2f}-{float(np.max(v)):.2f} V "
            f"(median {med:.2f} V), below the {MIN_PACK_VOLTAGE_V:g} V of any LiPo cell: not a physical pack (no "
            "power module, or a broken one), so its voltage and current are not believed")


#: Points of a setpoint stream closer than this to the previous kept one are merged into it [m].
SETPOINT_SPACING_M = 0.05


def _setpoint_path(groups, secs, t, airborne, sources, notes) -> ReferencePathMsg | None:
    """The reference path an autopilot flew to (PX4 trajectory_setpoint): its position setpoints while
    airborne, as a polyline; None without setpoints."""
    b = _combined(groups, "ref_x", "ref_y")
    if b is None:
        return None
    g, tt, cols = b
    ts = secs(tt)
    pts = np.column_stack([cols["ref_x"], cols["ref_y"], cols["ref_z"] if "ref_z" in cols else np.zeros(len(ts))])
    ok = np.all(np.isfinite(pts), axis=1)
    if np.any(airborne):
        ta = t[airborne]
        ok &= (ts >= ta[0]) & (ts <= ta[-1])
    pts = pts[ok]
    if len(pts) < 2:
        return None
    keep = [0]
    for i in range(1, len(pts)):  # drop repeats (a hold is one point), keep the order
        if np.linalg.norm(pts[i] - pts[keep[-1]]) >= SETPOINT_SPACING_M:
            keep.append(i)
    pts = pts[keep]
    if len(pts) < 2:
        return None
    sources["reference"] = g.topic
    return ReferencePathMsg(g.topic, pts, False, "setpoints")


#: Span over which a speed is differenced from positions [s]: a sample-to-sample difference turns every
#: centimetre of quantisation or stamp jitter into metres per second (0.01 m in 10 ms is 1 m/s).
SPEED_WINDOW_S = 0.2


def _speed_from_positions(t: np.ndarray, p: np.ndarray, window: float = SPEED_WINDOW_S) -> np.ndarray:
    """|dp/dt| [m/s] by central differences over ``window`` seconds (about; at least one sample each side),
    one-sided at the ends."""
    n = len(t)
    v = np.zeros(n)
    if n < 2:
        return v
    dt = float(np.median(np.diff(t)))
    k = max(1, int(round(0.5 * window / dt))) if dt > 0 else 1
    k = min(k, max(1, (n - 1) // 2))
    lo = np.clip(np.arange(n) - k, 0, n - 1)
    hi = np.clip(np.arange(n) + k, 0, n - 1)
    for a in range(0, n, _BLOCK):
        b = min(n, a + _BLOCK)
        span = t[hi[a:b]] - t[lo[a:b]]
        step = np.linalg.norm(p[hi[a:b]] - p[lo[a:b]], axis=1)
        np.divide(step, span, out=v[a:b], where=span > 0)
    return v


def _airborne(groups, t0, t, p, sources, opt: FlightOptions):
    fl = _best(groups, "flying")
    if fl is not None:
        ft = (fl[1] - t0) * 1e-9
        idx = np.clip(np.searchsorted(ft, t, side="right") - 1, 0, len(ft) - 1)
        sources["flying"] = fl[0].topic
        return fl[2]["flying"][idx] > 0.5, f"flying state ({fl[0].topic})"
    alt = _best(groups, "altitude")
    if alt is not None:
        a = np.interp(t, (alt[1] - t0) * 1e-9, alt[2]["altitude"])
        return a > opt.airborne_altitude, f"altitude > {opt.airborne_altitude:g} m ({alt[0].topic})"
    z = p[:, 2]
    if np.any(z > opt.airborne_altitude) and np.any(z <= opt.airborne_altitude):
        return z > opt.airborne_altitude, f"z > {opt.airborne_altitude:g} m"
    return np.ones(len(t), dtype=bool), "whole log (no flying state or altitude)"
