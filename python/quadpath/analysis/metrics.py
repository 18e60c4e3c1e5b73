"""Per-flight metrics, the paper's Tables I-IV columns: pure functions of the flight's arrays.

- duration: log span [s]; airborne time [s]: sum of the sample intervals that start airborne.
- TD (travelled distance) [m]: the length of the airborne track, counted by :func:`track_motion` so that
  the estimate's noise and quantisation are not summed as flight (below).
- mean speed [m/s] = TD / airborne time (Table I's "Mean Speed"); max speed: the logged velocity's, else the
  same smoothed track's (:func:`track_motion`).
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


# ---- travelled distance and speed that count motion, not the estimate's noise ----
#: Width (sigma) of the Gaussian that smooths noisy positions before they are differenced [s]. A multirotor's
#: position loop has a bandwidth of about 1 Hz (an estimate: the inner velocity loop's time constant is
#: 0.2-0.4 s, models.md section 2); this Gaussian passes 1 Hz at 82 % and attenuates 3 Hz to 17 %, while a
#: Crazyflie's 1 cm steps at 100 Hz and a few mm of noise (0.5-1 m/s of apparent speed when differenced
#: sample to sample) are averaged over about 35 samples.
MOTION_SMOOTHING_S = 0.2
#: The smoothing never spans more path than this at the flight's typical (median) speed [m]: a fast flight is
#: smoothed over a shorter time (10 m/s: 10 ms), so that corners are not cut (the Gaussian shortens an arc of
#: radius R by about (scale / R)^2 / 2: 0.1 % at R = 2 m), while its noise matters less against its steps.
MOTION_SMOOTHING_SCALE_M = 0.1
#: The shortest smoothing [s].
MIN_MOTION_SMOOTHING_S = 0.005
#: Position noise below this is no real estimator's: such positions (a simulator's record, a post-processed
#: track) are summed as logged, without smoothing [m].
NOISE_NEGLIGIBLE_M = 1e-4
#: Noise below this fraction of the typical step between samples adds under about 1 % to their sum (the excess
#: of a step d with perpendicular noise n is about n^2 / d): such positions (an EKF's output at 5-50 Hz, a fast
#: flight) are summed as logged.
NOISE_STEP_FRACTION = 0.1
#: A step of the smoothed track is counted once it is this many sigma of the smoothed noise (3-D) away from
#: the last counted point: a hover's residual jitter is never summed as flight.
STEP_THRESHOLD_SIGMA = 4.0
#: Samples further apart than this are a gap in the log: the track is smoothed on each side apart, and the
#: straight line across the gap is counted [s].
MOTION_GAP_S = 1.0


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] sample indices of the runs of True in an interval mask (interval i joins samples i, i+1)."""
    if not len(mask):
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)  # interval index one past the run: sample index of the run's last sample
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def position_noise(t: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """(sigma [m], quantum [m]) of a position estimate: the 3-D white-noise level from the robust spread of the
    second differences at the native rate (sqrt(6) sigma for white noise; a smooth motion adds only a dt^2),
    and the grid the positions lie on (0 when they lie on none: 1 cm for a Crazyflie's log)."""
    n = len(p)
    if n < 5:
        return 0.0, 0.0
    stride = max(1, (n - 2) // 200_000)  # a bounded, evenly spread subset of long logs
    idx = np.arange(1, n - 1, stride)
    dt = np.diff(t[::max(1, stride // 4)])
    med = float(np.median(dt[dt > 0])) / max(1, stride // 4) if np.any(dt > 0) else 0.0
    ok = (np.abs(t[idx + 1] - t[idx] - med) <= 0.5 * med) & (np.abs(t[idx] - t[idx - 1] - med) <= 0.5 * med)
    idx = idx[ok]
    sig2, quantum = 0.0, 0.0
    for k in range(p.shape[1]):
        x = p[:, k]
        if len(idx) >= 3:
            d2 = x[idx + 1] - 2.0 * x[idx] + x[idx - 1]
            d2 = d2[np.isfinite(d2)]
            if len(d2):
                mad = float(np.median(np.abs(d2 - np.median(d2))))
                sig2 += (1.4826 * mad / np.sqrt(6.0)) ** 2
        steps = np.abs(np.diff(x[idx[:20000]] if len(idx) else x[:20000]))
        steps = steps[np.isfinite(steps) & (steps > 1e-9)]
        if len(steps) >= 20:
            q = float(np.percentile(steps, 5))
            r = steps / q
            if q > 1e-6 and np.mean(np.abs(r - np.round(r)) < 0.05) > 0.9:
                quantum = max(quantum, q)
    # a dithered quantiser adds q / sqrt(12) per axis of noise that the second differences may not show (a
    # hover sitting on one grid value differences to zero)
    sigma = float(np.sqrt(max(sig2, 3.0 * (quantum / np.sqrt(12.0)) ** 2)))
    return sigma, quantum


def _gauss_smooth(x: np.ndarray, sigma_idx: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 with sigma in samples; the kernel renormalised at the ends (no pull to 0)."""
    if sigma_idx <= 0.3 or len(x) < 3:
        return x.copy()
    half = min(int(np.ceil(3.0 * sigma_idx)), (len(x) - 1) // 2)  # "same" keeps the length only so
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_idx) ** 2)
    k /= k.sum()
    ones = np.convolve(np.ones(len(x)), k, mode="same")
    return np.column_stack([np.convolve(x[:, j], k, mode="same") / ones for j in range(x.shape[1])])


def _counted_length(q: np.ndarray, threshold: float) -> float:
    """Length of a track counted step by step, a step once the track is ``threshold`` from the last counted
    point (every step when 0), the remainder to the last point added."""
    if len(q) < 2:
        return 0.0
    if threshold <= 0.0:
        return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
    total = 0.0
    ax, ay, az = (float(v) for v in q[0])
    th2 = threshold * threshold
    for x, y, z in q[1:].tolist():
        dx, dy, dz = x - ax, y - ay, z - az
        d2 = dx * dx + dy * dy + dz * dz
        if d2 >= th2:
            total += d2 ** 0.5
            ax, ay, az = x, y, z
    last = q[-1]
    total += float(np.sqrt((last[0] - ax) ** 2 + (last[1] - ay) ** 2 + (last[2] - az) ** 2))
    return total


class Motion:
    """What :func:`track_motion` found: TD [m], the speed along the flight's samples [m/s] (None when the positions
    were clean and summed as logged) and the method's parameters and error bound, for the output."""

    def __init__(self, distance_m: float, speed, method: dict):
        self.distance_m = distance_m
        self.speed = speed
        self.method = method


def _binned_runs(t, position, runs, finite, h):
    """Per airborne run, split at gaps: (sample indices, bin times, bin-mean positions)."""
    out = []
    for a, b in runs:
        seg_idx = np.arange(a, b + 1)
        seg_idx = seg_idx[finite[seg_idx]]
        if not len(seg_idx):
            continue
        cuts = np.flatnonzero(np.diff(t[seg_idx]) > MOTION_GAP_S) + 1
        for part in np.split(seg_idx, cuts):
            tt, pp = t[part], position[part]
            b_idx = np.floor((tt - tt[0]) / h).astype(np.int64)
            nb = int(b_idx[-1]) + 1
            cnt = np.bincount(b_idx, minlength=nb).astype(float)
            keep = cnt > 0
            tb = np.bincount(b_idx, weights=tt, minlength=nb)[keep] / cnt[keep]
            pb = np.column_stack([np.bincount(b_idx, weights=pp[:, j], minlength=nb)[keep] / cnt[keep]
                                  for j in range(3)])
            out.append((part, tb, pb))
    return out


def _smoothed(tb, pb, sigma_s):
    hb = float(np.median(np.diff(tb))) if len(tb) > 1 else 1.0
    return _gauss_smooth(pb, sigma_s / hb)


def track_motion(t: np.ndarray, position: np.ndarray, mask: np.ndarray | None = None,
                 smoothing_s: float | None = None) -> Motion:
    """TD and speed that count motion, not the estimate's noise or quantisation.

    The position noise (sigma) and grid are measured from the log (:func:`position_noise`). Clean positions
    (sigma < NOISE_NEGLIGIBLE_M, or under NOISE_STEP_FRACTION of the typical step) are summed as logged. Noisy
    ones are, per airborne run (``mask``: the airborne intervals; split at gaps over MOTION_GAP_S): averaged into
    bins of a quarter of the smoothing, smoothed by a Gaussian of ``smoothing_s``, and counted by steps of at
    least STEP_THRESHOLD_SIGMA times the smoothed noise. ``smoothing_s`` None: MOTION_SMOOTHING_S (the vehicle's
    bandwidth), shortened so that it spans at most MOTION_SMOOTHING_SCALE_M of path at the flight's median speed.

    Error bound (``method["bound_m"]``): the smoothing cuts corners by about 1 - exp(-(w s)^2 / 2) at turn rate
    w; that bias is estimated from the data as the length of the track smoothed over s less its length smoothed
    over s sqrt 2 (the bias grows as s^2; the estimate also holds the noise those lengths differ by, so it errs
    high), and the bound is twice that, plus one threshold per run for the remainder."""
    n = len(position)
    mask = np.ones(max(0, n - 1), dtype=bool) if mask is None else mask
    runs = _runs(mask)
    if n < 2 or not runs:
        return Motion(0.0, None, {"method": "none"})
    air = np.zeros(n, dtype=bool)
    for a, b in runs:
        air[a:b + 1] = True
    finite = np.isfinite(position).all(axis=1)
    sel = air & finite
    if sel.all():  # the usual case: no copies of a long log
        sigma, quantum = position_noise(t, position)
        head = position[:200_001]
    else:
        sigma, quantum = position_noise(t[sel], position[sel])
        head = position[np.flatnonzero(sel)[:200_001]]
    steps = np.linalg.norm(np.diff(head, axis=0), axis=1)
    typical_step = float(np.median(steps)) if len(steps) else 0.0
    if sigma < NOISE_NEGLIGIBLE_M or sigma < NOISE_STEP_FRACTION * typical_step:
        return Motion(travelled_distance(position, mask), None,
                      {"method": "as logged", "noise_m": sigma, "quantum_m": quantum, "typical_step_m": typical_step})
    dts = np.diff(t[np.flatnonzero(sel)[:200_001]])
    med_dt = float(np.median(dts[dts > 0])) if np.any(dts > 0) else MOTION_SMOOTHING_S
    v_typ = float("nan")
    if smoothing_s is None:  # adapted to the flight: MOTION_SMOOTHING_SCALE_M of path at its median speed
        coarse = _binned_runs(t, position, runs, finite, max(MOTION_SMOOTHING_S / 4.0, med_dt))
        sp = [np.linalg.norm(np.gradient(_smoothed(tb, pb, MOTION_SMOOTHING_S), tb, axis=0), axis=1)
              for _part, tb, pb in coarse if len(tb) >= 2]
        v_typ = float(np.median(np.concatenate(sp))) if sp else 0.0
        smoothing_s = MOTION_SMOOTHING_S
        if v_typ > 0 and np.isfinite(v_typ):
            smoothing_s = float(np.clip(MOTION_SMOOTHING_SCALE_M / v_typ, max(MIN_MOTION_SMOOTHING_S, med_dt),
                                        MOTION_SMOOTHING_S))
    h = max(smoothing_s / 4.0, med_dt)  # bin width [s]
    n_eff = max(1.0, 2.0 * np.sqrt(np.pi) * smoothing_s / med_dt)  # samples a Gaussian of s averages
    threshold = STEP_THRESHOLD_SIGMA * sigma / np.sqrt(n_eff)
    speed = np.full(n, np.nan)
    total = plain = plain_wide = 0.0
    prev_end = None
    pieces = _binned_runs(t, position, runs, finite, h)
    for part, tb, pb in pieces:
        sm = _smoothed(tb, pb, smoothing_s)
        wide = _smoothed(tb, pb, np.sqrt(2.0) * smoothing_s)
        if prev_end is not None:  # across a gap: the straight line
            total += float(np.linalg.norm(sm[0] - prev_end))
        total += _counted_length(sm, threshold)
        if len(sm) > 1:
            plain += float(np.linalg.norm(np.diff(sm, axis=0), axis=1).sum())
            plain_wide += float(np.linalg.norm(np.diff(wide, axis=0), axis=1).sum())
        prev_end = sm[-1]
        if len(tb) >= 2:
            speed[part] = np.interp(t[part], tb, np.linalg.norm(np.gradient(sm, tb, axis=0), axis=1))
        else:
            speed[part] = 0.0
    bias = max(0.0, plain - plain_wide)
    return Motion(total, speed, {
        "method": "smoothed", "noise_m": sigma, "quantum_m": quantum, "smoothing_s": smoothing_s,
        "typical_speed_mps": v_typ, "bin_s": h, "threshold_m": threshold, "runs": len(pieces),
        "smoothing_bias_m": bias, "bound_m": 2.0 * bias + len(pieces) * threshold})


def describe_motion(method: dict) -> str:
    """One line for the output: how TD and the speed were counted."""
    m = method.get("method")
    if m == "as logged":
        return (f"TD summed over the logged positions (their noise, {method['noise_m'] * 1000:.2f} mm, is negligible "
                f"against the {method.get('typical_step_m', 0.0) * 1000:.1f} mm between samples: no smoothing needed)")
    if m == "smoothed":
        q = f", on a {method['quantum_m'] * 100:g} cm grid" if method.get("quantum_m") else ""
        return (f"TD and speed from the positions smoothed over {method['smoothing_s']:g} s (Gaussian sigma; "
                f"the estimate's noise {method['noise_m'] * 1000:.1f} mm{q}), steps counted above "
                f"{method['threshold_m'] * 1000:.1f} mm; error bound +-{method['bound_m']:.2f} m "
                f"(smoothing bias {method['smoothing_bias_m']:.2f} m, {method['runs']} airborne run(s))")
    return ""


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
    from .. import _core

    if len(position) == 0:
        return np.zeros(0)
    pos = np.ascontiguousarray(position, dtype=float)
    d = np.empty(len(pos))
    # in blocks, so the core's per-call outputs (point, s, index, angles) stay small; the tracker
    # re-acquires at each block start, which the global check below covers like any other sample
    for a in range(0, len(pos), BLOCK):
        blk = _core.closest_points(path, pos[a:a + BLOCK], sequential=True)
        d[a:a + BLOCK] = blk["distance"]
        del blk
    idx = np.unique(np.linspace(0, len(pos) - 1, min(len(pos), CHECK_SAMPLES)).astype(int))
    g = np.asarray(_core.closest_points(path, np.ascontiguousarray(pos[idx]))["distance"], dtype=float)
    ok = np.isfinite(g)
    if np.any(np.abs(d[idx][ok] - g[ok]) > kTolWindowed):
        for a in range(0, len(pos), BLOCK):
            d[a:a + BLOCK] = _core.closest_points(path, pos[a:a + BLOCK])["distance"]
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
    out = {"min_voltage_v": float("nan"), "max_voltage_v": float("nan"), "mean_current_a": float("nan"),
           "max_current_a": float("nan")}
    if flight.battery_issue:
        return out
    a, b = _airborne_span(flight)
    el = flight.electrical
    if "voltage" in el:
        t, v = el["voltage"]
        v = v[(t >= a) & (t <= b)]
        if len(v):
            out["min_voltage_v"] = float(np.min(v))
            out["max_voltage_v"] = float(np.max(v))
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
    motion = track_motion(t, p, mask) if not flight.no_position else Motion(float("nan"), None, {})
    td = motion.distance_m
    if motion.speed is not None and not flight.sources.get("speed", "").startswith("logged velocity"):
        # no logged velocity: the speed trace is the same smoothed track's, so TD, mean and max speed agree
        ok = np.isfinite(motion.speed)
        flight.speed = np.where(ok, motion.speed, flight.speed)
        flight.sources["speed"] = f"smoothed positions (Gaussian {motion.method['smoothing_s']:g} s)"
    out = {
        "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "airborne_s": airborne_s,
        "distance_m": td,
        "mean_speed_mps": td / airborne_s if airborne_s > 0 else float("nan"),
        "max_speed_mps": _nanmax(flight.speed[flight.airborne]),
        "distance_method": motion.method,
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
