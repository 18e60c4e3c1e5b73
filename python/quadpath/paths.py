"""Reference paths: the paper's ellipse and hyperellipse, plus lines, lemniscates, helices and CSV files.

Every function returns a :class:`quadpath.Path` (equidistant points at ``spacing`` [m]).
"""
from __future__ import annotations

import csv
import math
import numbers
import os
from typing import Optional

import numpy as np

from ._core import Path
from .errors import PathFileError

__all__ = ["line", "ellipse", "hyperellipse", "lemniscate", "helix", "from_csv", "from_spec", "SPECS"]

# Dense samples taken from an analytic curve before the equidistant resampling.
_SAMPLES = 4000


def line(start=(0.0, 0.0, 1.0), end=(500.0, 0.0, 1.0), spacing: float = 0.05) -> Path:
    """Straight line from ``start`` to ``end`` [m] (Table I: a 500 m straight path)."""
    return Path(np.array([start, end], dtype=float), spacing=spacing, closed=False)


def ellipse(a: float = 8.0, b: float = 4.0, z: float = 1.0, center=(0.0, 0.0),
            spacing: float = 0.05, samples: int = _SAMPLES) -> Path:
    """The paper's elliptical path (Section VI-A): semi-axes a = 8 m, b = 4 m at z = 1 m (models.md section 1)."""
    _check_positive(a=a, b=b)
    def f(t):
        return np.column_stack([center[0] + a * np.cos(t), center[1] + b * np.sin(t), np.full_like(t, z)])

    return _arc_uniform(f, 0.0, 2.0 * math.pi, spacing, True, samples)


def hyperellipse(a: float = 6.0, b: float = 6.0, n: float = 4.0, z: float = 1.8,
                 spacing: float = 0.05, samples: int = _SAMPLES) -> Path:
    """The paper's hyperellipse x = ±a cos^(2/n)θ, y = ±b sin^(2/n)θ, z = c (Section VI-A):
    a = b = 6 m, n = 4, c = 1.8 m (models.md section 1); the signs follow the quadrant of θ."""
    _check_positive(a=a, b=b, n=n)
    def f(t):
        c, s = np.cos(t), np.sin(t)
        return np.column_stack([a * np.sign(c) * np.abs(c) ** (2.0 / n), b * np.sign(s) * np.abs(s) ** (2.0 / n),
                                np.full_like(t, z)])

    return _arc_uniform(f, 0.0, 2.0 * math.pi, spacing, True, samples)


def lemniscate(a: float = 6.0, z: float = 1.5, spacing: float = 0.05, samples: int = _SAMPLES) -> Path:
    """Figure-eight (lemniscate of Gerono, x = a cos t, y = a sin t cos t): a closed path that crosses itself."""
    _check_positive(a=a)
    def f(t):
        return np.column_stack([a * np.cos(t), a * np.sin(t) * np.cos(t), np.full_like(t, z)])

    return _arc_uniform(f, 0.0, 2.0 * math.pi, spacing, True, samples)


def helix(radius: float = 3.0, pitch: float = 1.0, turns: float = 3.0, z0: float = 1.0,
          spacing: float = 0.05, samples_per_turn: int = 400) -> Path:
    """Helix climbing ``pitch`` [m] per turn: an open 3-D path with constant curvature and elevation φ_r."""
    _check_positive(radius=radius, turns=turns)
    def f(t):
        return np.column_stack([radius * np.cos(t), radius * np.sin(t), z0 + pitch * t / (2.0 * math.pi)])

    return _arc_uniform(f, 0.0, 2.0 * math.pi * turns, spacing, False, max(2, int(samples_per_turn * turns)))


def from_csv(filename: str | os.PathLike, spacing: float = 0.05, closed: Optional[bool] = None) -> Path:
    """Path from a CSV file of waypoints: columns x, y, z and optionally yaw [m, rad]. A header row naming the
    columns is optional (without one the columns are x, y, z[, yaw]); lines starting with '#' are comments.
    ``closed`` defaults to a '# closed' comment line being present. Raises PathFileError naming the problem."""
    filename = os.fspath(filename)
    try:
        with open(filename, newline="") as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise PathFileError(f"cannot read path file {filename!r}: {e.strerror}") from None
    comments = [ln.strip().lower() for ln in lines if ln.strip().startswith("#")]
    rows = [r for r in csv.reader(ln for ln in lines if ln.strip() and not ln.strip().startswith("#"))]
    if not rows:
        raise PathFileError(f"path file {filename!r} has no waypoints")
    header = None
    try:
        [float(v) for v in rows[0]]
    except ValueError:
        header = [h.strip().lower() for h in rows[0]]
        rows = rows[1:]
    cols = header or ["x", "y", "z", "yaw"][: len(rows[0]) if rows else 3]
    for need in ("x", "y", "z"):
        if need not in cols:
            raise PathFileError(f"path file {filename!r}: missing column {need!r} (columns: {cols})")
    data = []
    for i, r in enumerate(rows):
        if len(r) != len(cols):
            raise PathFileError(f"path file {filename!r}: row {i + 1} has {len(r)} fields, expected {len(cols)}")
        try:
            data.append([float(v) for v in r])
        except ValueError:
            raise PathFileError(f"path file {filename!r}: row {i + 1} is not numeric: {r}") from None
    arr = np.array(data, dtype=float).reshape(-1, len(cols))
    xyz = arr[:, [cols.index("x"), cols.index("y"), cols.index("z")]]
    yaw = arr[:, cols.index("yaw")].tolist() if "yaw" in cols else None
    if closed is None:
        closed = any(c.lstrip("#").strip() == "closed" for c in comments)
    try:
        return Path(xyz, spacing=spacing, closed=closed, yaw=yaw)
    except ValueError as e:
        raise PathFileError(f"path file {filename!r}: {e}") from None


SPECS = {
    "ellipse": ellipse,
    "hyperellipse": hyperellipse,
    "lemniscate": lemniscate,
    "helix": helix,
    "line": line,
}


def from_spec(spec: str, spacing: float = 0.05) -> Path:
    """A built-in path by name, with optional parameters: ``"ellipse"``, ``"ellipse:a=8,b=4,z=1"``,
    ``"hyperellipse:n=4"``, ``"lemniscate"``, ``"helix:turns=2"``, ``"line"``; else a CSV file name."""
    name, _, args = spec.partition(":")
    if name not in SPECS:
        if os.path.exists(spec):
            return from_csv(spec, spacing=spacing)
        raise PathFileError(f"unknown path {spec!r}: expected one of {sorted(SPECS)} or a CSV file")
    kwargs = {}
    for item in filter(None, args.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise PathFileError(f"path spec {spec!r}: parameter {item!r} is not key=value")
        try:
            kwargs[key.strip()] = float(value)
        except ValueError:
            raise PathFileError(f"path spec {spec!r}: {key}={value!r} is not a number") from None
    try:
        return SPECS[name](spacing=spacing, **kwargs)
    except TypeError as e:
        raise PathFileError(f"path spec {spec!r}: {e}") from None


def _arc_uniform(f, t0: float, t1: float, spacing: float, closed: bool, samples: int) -> Path:
    """Points of the curve f(t) at equal arc-length steps (f evaluated at the inverted arc length, so the points
    lie on the curve, not on the chords of a dense polyline), then a Path."""
    if not (isinstance(spacing, numbers.Real) and math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive finite number [m], got {spacing!r}")
    t = np.linspace(t0, t1, max(int(samples), 2) * 8 + 1)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(f(t), axis=0), axis=1))])
    length = cum[-1]
    steps = max(3 if closed else 1, int(math.ceil(length / spacing - 1e-9)))
    s = length * np.arange(steps if closed else steps + 1) / steps
    return Path(f(np.interp(s, cum, t)), spacing=spacing, closed=closed)


def _check_positive(**kw) -> None:
    for k, v in kw.items():
        if not (isinstance(v, numbers.Real) and math.isfinite(v) and v > 0):
            raise ValueError(f"{k} must be a positive finite number, got {v!r}")
