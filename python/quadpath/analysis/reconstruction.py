"""Dead reckoning, Section V of the paper: position from the body velocities rotated by the yaw.

The body (yaw) frame velocities (v_ax, v_ay) are rotated into the world frame with J of eq. (1),

    x_dot = cos(psi) v_ax - sin(psi) v_ay,   y_dot = sin(psi) v_ax + cos(psi) v_ay,

and integrated with the **trapezoidal rule** on the samples' own (possibly irregular) times:
``x[i+1] = x[i] + (x_dot[i] + x_dot[i+1]) / 2 * (t[i+1] - t[i])``. Its error is O(dt^2) per unit time
for smooth motion (tested against analytic circles and straight lines). z comes from an altitude
signal when there is one (interpolated, as the paper takes z from the onboard sensors), else from the
same trapezoidal integral of v_z. ``yaw_sign = -1`` flips the yaw (some AR.Drone driver versions
report rotZ clockwise-positive; REP-103 is counter-clockwise-positive, the default +1).
"""
from __future__ import annotations

import numpy as np

#: Samples per block in the long-log loops.
BLOCK = 65536


def unwrap_interp(t_new: np.ndarray, t: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Interpolates an angle [rad] without jumping at +-pi (unwrap, interpolate)."""
    ok = np.isfinite(angle)
    if not np.any(ok):
        return np.full(len(t_new), np.nan)
    return np.interp(t_new, t[ok], unwrap(angle[ok]))


def unwrap(angle: np.ndarray) -> np.ndarray:
    """``np.unwrap(angle)`` (period 2 pi) [rad], in blocks: the same numbers with few temporaries."""
    p = np.asarray(angle, dtype=float)
    out = np.array(p, copy=True)
    carry = 0.0
    for a in range(1, len(p), BLOCK):
        b = min(len(p), a + BLOCK)
        dd = p[a:b] - p[a - 1:b - 1]
        ph = np.mod(dd + np.pi, 2 * np.pi) - np.pi
        np.copyto(ph, np.pi, where=(ph == -np.pi) & (dd > 0))
        ph -= dd
        np.copyto(ph, 0, where=np.abs(dd) < np.pi)
        del dd
        ph[0] += carry
        np.cumsum(ph, out=ph)
        carry = ph[-1]
        np.add(p[a:b], ph, out=out[a:b])
    return out


def world_velocity(vx_body: np.ndarray, vy_body: np.ndarray, yaw: np.ndarray,
                   yaw_sign: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Body (yaw) frame velocity rotated into the world frame by J(psi) of eq. (1) [m/s]."""
    psi = yaw * yaw_sign
    c = np.cos(psi)
    s = np.sin(psi, out=psi)  # in place: long logs, few temporaries
    vxw = c * vx_body
    vxw -= s * vy_body
    vyw = s * vx_body
    vyw += c * vy_body
    return vxw, vyw


def cumulative_trapezoid(t: np.ndarray, v: np.ndarray, initial: float = 0.0) -> np.ndarray:
    """Running trapezoidal integral of samples v(t), starting at ``initial``."""
    out = np.empty(len(v))
    if len(v) == 0:
        return out
    out[0] = initial
    if len(v) > 1:
        np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t), out=out[1:])
        out[1:] += initial
    return out


def dead_reckon(t: np.ndarray, vx_body: np.ndarray, vy_body: np.ndarray, yaw: np.ndarray,
                vz: np.ndarray | None = None, altitude: np.ndarray | None = None,
                yaw_sign: float = 1.0, start=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Positions (N, 3) [m] reconstructed from body velocities [m/s] and yaw [rad] sampled at t [s].

    ``altitude`` (N values, [m]) gives z directly; otherwise ``vz`` is integrated from ``start[2]``; with
    neither, z stays at ``start[2]``. Non-finite velocity samples count as zero velocity (a dropout
    must not turn the whole track into NaN).
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    for name, a in (("vx_body", vx_body), ("vy_body", vy_body), ("yaw", yaw)):
        if len(a) != n:
            raise ValueError(f"{name} has {len(a)} samples, t has {n}")
    if n and np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing")
    pos = np.empty((n, 3))
    if n == 0:
        return pos
    integrate_z = altitude is None and vz is not None
    # In blocks of BLOCK samples (few temporaries on long logs), carrying the running sums so the result
    # equals cumulative_trapezoid over the whole log exactly (same additions in the same order).
    sums = [0.0, 0.0, 0.0]
    prev = None  # (world vx, world vy, vz) of the sample before the block
    for a in range(0, n, BLOCK):
        b = min(n, a + BLOCK)
        vxw, vyw = world_velocity(_finite(vx_body[a:b]), _finite(vy_body[a:b]), _finite(yaw[a:b]), yaw_sign)
        vs = [vxw, vyw]
        if integrate_z:
            vs.append(_finite(vz[a:b]))
        for k, v in enumerate(vs):
            if prev is None:
                inc = 0.5 * (v[1:] + v[:-1]) * np.diff(t[a:b])
                pos[a, k] = start[k]
                dst = pos[a + 1:b, k]
            else:
                vv = np.concatenate(([prev[k]], v))
                inc = 0.5 * (vv[1:] + vv[:-1]) * np.diff(t[a - 1:b])
                dst = pos[a:b, k]
            if len(inc):
                inc[0] += sums[k]
                np.cumsum(inc, out=inc)
                sums[k] = inc[-1]
                dst[:] = inc
                dst += start[k]
        prev = [v[-1] for v in vs]
    if altitude is not None:
        pos[:, 2] = altitude
    elif vz is None:
        pos[:, 2] = start[2]
    return pos


def _finite(a: np.ndarray) -> np.ndarray:
    """``a`` with NaN/inf as 0 (a copy only when needed)."""
    a = np.asarray(a, dtype=float)
    return a if np.isfinite(a).all() else np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0)


def drift(t_rec: np.ndarray, reconstructed: np.ndarray, t_log: np.ndarray, logged: np.ndarray) -> dict:
    """Horizontal drift between reconstructed and logged positions (logged interpolated at t_rec) [m]."""
    if len(t_rec) == 0 or len(t_log) < 2:
        return {}
    inside = (t_rec >= t_log[0]) & (t_rec <= t_log[-1])
    if not np.any(inside):
        return {}
    d = np.empty(np.count_nonzero(inside))
    j = 0
    for a in range(0, len(t_rec), BLOCK):  # in blocks: few temporaries on long logs
        m = inside[a:a + BLOCK]
        tr = t_rec[a:a + BLOCK][m]
        rec = reconstructed[a:a + BLOCK][m]
        k = j + len(tr)
        np.hypot(rec[:, 0] - np.interp(tr, t_log, logged[:, 0]), rec[:, 1] - np.interp(tr, t_log, logged[:, 1]),
                 out=d[j:k])
        j = k
    out = {"final_m": float(d[-1]), "max_m": float(d.max())}
    np.multiply(d, d, out=d)  # in place: the squares' mean, one array fewer
    out["rms_m"] = float(np.sqrt(np.mean(d)))
    return out
