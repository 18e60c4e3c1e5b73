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
from .signals import PHYSICAL_RANGES, SIGNAL_UNITS, ReferencePathMsg, SignalGroup, normalize_type

_BLOCK = 65536

#: The electrical signals the energy computation uses (energy.py).
ELECTRICAL_SIGNALS = ("current", "voltage", "soc")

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


@dataclass
class Flight:
    t0_ns: int
    t: np.ndarray                      #: time of the position samples since the log start [s]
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


def _rank(g: SignalGroup) -> tuple:
    t = normalize_type(g.type_name)
    pri = TYPE_PRIORITY.index(t) if t in TYPE_PRIORITY else len(TYPE_PRIORITY)
    return (0 if g.user else 1, pri, -len(g))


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
    starts = [int(g.arrays()[0][0]) for g in groups if len(g.arrays()[0])]
    t0 = min(starts) if starts else 0
    vel = _combined(groups, "vx", "vy")
    pos = _combined(groups, "x", "y")
    if vel is None and pos is None:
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
    else:
        raise NoSignalError("; ".join(notes) or "no usable position")
    d = drift(t_rec, reconstructed, logged_t, logged) if (reconstructed is not None and logged is not None) else {}
    have_rec = reconstructed is not None
    if use_logged and not keep_reconstructed:
        reconstructed = None  # used for the drift only: free it before the next arrays
    # speed: from the velocity signals when on the same time base, else from the positions
    if vel is not None and not use_logged:
        c = vel[2]
        vz = np.nan_to_num(c["vz"]) if "vz" in c else 0.0
        speed = np.sqrt(np.nan_to_num(c["vx"]) ** 2 + np.nan_to_num(c["vy"]) ** 2 + vz ** 2)
    else:
        speed = _speed_from_positions(t_used, p_used)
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
    warnings: list[str] = []
    for g in groups:
        if g.outliers:
            warnings.append(f"channel {g.topic!r}: {g.outliers} of {len(g)} samples with implausible timestamps "
                            f"(outside the bulk of the channel's times) dropped")
        for name, k in g.rejected.items():
            lo, hi = PHYSICAL_RANGES[name]
            warnings.append(f"channel {g.topic!r}: {k} samples of {name} outside [{lo:g}, {hi:g}] "
                            f"{SIGNAL_UNITS[name]} (not physical) rejected")
    return Flight(t0_ns=t0, t=t_used, position=p_used, position_source=psrc, airborne=airborne,
                  airborne_source=asrc, speed=speed, yaw=yaw_out, reconstructed=reconstructed,
                  logged_t=logged_t, logged=logged, drift=d, electrical=electrical, desired_speed=desired,
                  sources=sources, path=ex.path, notes=notes, warnings=warnings)


def _speed_from_positions(t: np.ndarray, p: np.ndarray, block: int = 65536) -> np.ndarray:
    """|dp/dt| by backward differences (the first sample copies the second) [m/s]; in blocks."""
    v = np.zeros(len(t))
    if len(t) < 2:
        return v
    for a in range(1, len(t), block):
        b = min(len(t), a + block)
        dt = t[a:b] - t[a - 1:b - 1]
        step = np.linalg.norm(p[a:b] - p[a - 1:b - 1], axis=1)
        np.divide(step, dt, out=v[a:b], where=dt > 0)
    v[0] = v[1]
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
