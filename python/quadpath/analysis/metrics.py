"""Per-flight metrics, the paper's Tables I-IV columns: pure functions of the flight's arrays.

- duration: log span [s]; airborne time [s]: sum of the sample intervals that start airborne.
- TD (travelled distance) [m]: sum of |p[i+1] - p[i]| over airborne intervals (3-D).
- mean speed [m/s] = TD / airborne time (Table I's "Mean Speed").
- RMSE [m] = sqrt(mean(d_i^2)) and max error [m] = max d_i, with d_i the minimum distance from each
  airborne position to the reference path P (eq. (3)'s x_r, from ``quadpath.closest_points``).
- V_d: the logged desired speed while airborne: a number when constant, "profile" when it varies.
"""
from __future__ import annotations

import numpy as np

from .flight import Flight

#: V_d varying more than this (max - min) is reported as a speed profile [m/s].
VD_CONSTANT_TOL = 0.05


def airborne_intervals(t: np.ndarray, airborne: np.ndarray) -> np.ndarray:
    """Mask of the intervals [t_i, t_i+1] that count as airborne (both ends airborne)."""
    if len(t) < 2:
        return np.zeros(0, dtype=bool)
    return airborne[:-1] & airborne[1:]


def travelled_distance(position: np.ndarray, mask: np.ndarray | None = None) -> float:
    """TD: sum of the 3-D steps between consecutive positions (only masked intervals) [m]."""
    if len(position) < 2:
        return 0.0
    total = 0.0
    for a in range(0, len(position) - 1, BLOCK):  # in blocks: few temporaries on long logs
        seg = position[a:a + BLOCK + 1]
        step = np.linalg.norm(np.diff(seg, axis=0), axis=1)
        step[~np.isfinite(step)] = 0.0
        total += float(step[mask[a:a + BLOCK]].sum() if mask is not None else step.sum())
    return total


#: Positions checked against the global search to validate the windowed one.
CHECK_SAMPLES = 2000
kTolWindowed = 1e-6  # [m]
BLOCK = 65536


def path_errors(path, position: np.ndarray) -> np.ndarray:
    """Minimum distance of each position (M, 3) to the path P [m] (NaN rows give NaN).

    A flight is a time series, so the core's windowed search (``sequential=True``, O(window) per sample,
    as the controller tracks x_r) is used; it is validated against the global minimum on an evenly spread
    subset, and the global search (O(path) per sample) replaces it if any of those differ.
    """
    import quadpath

    if len(position) == 0:
        return np.zeros(0)
    pos = np.ascontiguousarray(position, dtype=float)
    d = np.empty(len(pos))
    # in blocks, so the core's per-call outputs (point, s, index, angles) stay small; the tracker
    # re-acquires at each block start, which the global check below covers like any other sample
    for a in range(0, len(pos), BLOCK):
        blk = quadpath.closest_points(path, pos[a:a + BLOCK], sequential=True)
        d[a:a + BLOCK] = blk["distance"]
        del blk
    idx = np.unique(np.linspace(0, len(pos) - 1, min(len(pos), CHECK_SAMPLES)).astype(int))
    g = np.asarray(quadpath.closest_points(path, np.ascontiguousarray(pos[idx]))["distance"], dtype=float)
    ok = np.isfinite(g)
    if np.any(np.abs(d[idx][ok] - g[ok]) > kTolWindowed):
        for a in range(0, len(pos), BLOCK):
            d[a:a + BLOCK] = quadpath.closest_points(path, pos[a:a + BLOCK])["distance"]
    return d


def _nanmax(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(np.max(v)) if len(v) else float("nan")


def rmse(distances: np.ndarray) -> float:
    d = distances[np.isfinite(distances)]
    return float(np.sqrt(np.mean(d * d))) if len(d) else float("nan")


def desired_speed_label(flight: Flight) -> tuple[str, float | None]:
    """(label, value): "1.50" for a constant V_d, "profile" for a varying one, "-" when not logged."""
    if flight.desired_speed is None:
        return "-", None
    t, v = flight.desired_speed
    ok = np.isfinite(v)
    if flight.t.size and np.any(flight.airborne):
        ta = flight.t[flight.airborne]
        ok &= (t >= ta[0]) & (t <= ta[-1])
    v = v[ok]
    if len(v) == 0:
        return "-", None
    if v.max() - v.min() > VD_CONSTANT_TOL:
        return "profile", float(np.mean(v))
    return f"{np.median(v):.2f}", float(np.median(v))


def _airborne_span(flight: Flight) -> tuple[float, float]:
    if np.any(flight.airborne):
        ta = flight.t[flight.airborne]
        return float(ta[0]), float(ta[-1])
    return (float(flight.t[0]), float(flight.t[-1])) if len(flight.t) else (0.0, 0.0)


def electrical_figures(flight: Flight) -> dict:
    """What a PX4 / ArduPilot user reads first: min voltage, mean and max current over the analysed span
    (NaN when not logged, or when the pack is not physical)."""
    out = {"min_voltage_v": float("nan"), "mean_current_a": float("nan"), "max_current_a": float("nan")}
    if flight.battery_issue:
        return out
    a, b = _airborne_span(flight)
    el = flight.electrical
    if "voltage" in el:
        t, v = el["voltage"]
        v = v[(t >= a) & (t <= b)]
        if len(v):
            out["min_voltage_v"] = float(np.min(v))
    if "current" in el:
        t, i = el["current"]
        m = (t >= a) & (t <= b)
        if np.count_nonzero(m) >= 2:
            tt, ii = t[m], i[m]
            out["mean_current_a"] = float(np.trapezoid(ii, tt) / (tt[-1] - tt[0])) if tt[-1] > tt[0] else float(ii[0])
            out["max_current_a"] = float(np.max(ii))
    return out


def mode_segments(flight: Flight) -> list[tuple[float, float, str]]:
    """[(start [s], end [s], mode name)] of the whole log, from the autopilot's mode signal."""
    from .autopilot import mode_name

    if flight.modes is None:
        return []
    t, m, typ = flight.modes
    ok = np.isfinite(m)
    t, m = t[ok], m[ok]
    if not len(t):
        return []
    end = float(flight.t[-1]) if len(flight.t) else float(t[-1])
    change = np.flatnonzero(np.diff(m) != 0) + 1
    starts = np.concatenate([[0], change])
    out = []
    for k, i in enumerate(starts):
        stop = float(t[starts[k + 1]]) if k + 1 < len(starts) else max(end, float(t[-1]))
        out.append((float(t[i]), stop, mode_name(typ, m[i])))
    return out


def time_by_mode(flight: Flight) -> dict | None:
    """{mode name: airborne seconds in it} over the analysed intervals (None without a mode signal)."""
    from .autopilot import mode_name

    if flight.modes is None or len(flight.t) < 2:
        return None
    tm, m, typ = flight.modes
    ok = np.isfinite(m)
    tm, m = tm[ok], m[ok]
    if not len(tm):
        return None
    t = flight.t
    mask = airborne_intervals(t, flight.airborne)
    idx = np.clip(np.searchsorted(tm, t[:-1], side="right") - 1, 0, len(tm) - 1)  # mode at each interval start
    dt = np.diff(t)
    out: dict = {}
    for k in np.unique(m[idx][mask]):
        out[mode_name(typ, k)] = float(dt[mask & (m[idx] == k)].sum())
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def flight_metrics(flight: Flight, path=None) -> dict:
    """The metrics of one flight; ``path`` is a quadpath.Path (RMSE/max error are NaN without one)."""
    t, p = flight.t, flight.position
    mask = airborne_intervals(t, flight.airborne)
    dt = np.diff(t) if len(t) > 1 else np.zeros(0)
    airborne_s = float(dt[mask].sum()) if len(dt) else 0.0
    del dt  # long logs: free each temporary before the next step allocates its own
    td = travelled_distance(p, mask)
    out = {
        "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "airborne_s": airborne_s,
        "distance_m": td,
        "mean_speed_mps": td / airborne_s if airborne_s > 0 else float("nan"),
        "max_speed_mps": _nanmax(flight.speed[flight.airborne]),
        "rmse_m": float("nan"),
        "max_error_m": float("nan"),
        "samples": len(t),
    }
    if flight.no_position:
        out.update(distance_m=float("nan"), mean_speed_mps=float("nan"), max_speed_mps=float("nan"),
                   distance_note=f"no distance: {flight.no_position}")
    elif not np.any(mask):
        out.update(distance_m=float("nan"), mean_speed_mps=float("nan"),
                   distance_note=f"no distance: never airborne in the analysed window ({flight.airborne_source})")
    label, value = desired_speed_label(flight)
    out["vd"] = label
    out["vd_mean_mps"] = value
    out.update(electrical_figures(flight))
    modes = time_by_mode(flight)
    if modes is not None:
        out["time_by_mode_s"] = modes
    if flight.drift:
        out["drift_final_m"] = flight.drift.get("final_m")
        out["drift_max_m"] = flight.drift.get("max_m")
    if path is not None and np.any(flight.airborne):
        d = path_errors(path, p if flight.airborne.all() else p[flight.airborne])
        out["rmse_m"] = rmse(d)
        out["max_error_m"] = float(np.nanmax(d)) if np.any(np.isfinite(d)) else float("nan")
        out["_errors"] = d
    return out
