"""Reference paths: one grammar, one implementation. The shapes, the spec parser and the waypoint-file parsers are
the C++ core's (``cpp/include/quadpath/core/path_spec.hpp``, ``waypoints.hpp``), the same that ``quadpath-node --path``
uses; this module only reads files (the core reads none) and maps errors to :class:`PathFileError`.

Specs: ``SHAPE[:KEY=VALUE,...]`` where a point's numbers follow its key (``"line:start=0,0,1,end=10,0,1"``),
``csv:FILE``, ``plan:FILE`` (QGroundControl), or a file name. ``print(quadpath.paths.help())`` lists every shape
with its defaults. Every function returns a :class:`quadpath.Path`; keyword ``spacing`` and the other
:class:`quadpath.PathOptions` fields (``corner_radius``, ``corner_tolerance``, ``stop_angle``, ``max_points``,
``max_file_bytes``) are passed through, their defaults being the C++ struct's.
"""
from __future__ import annotations

import os
import stat
import warnings
from typing import Any, Optional, Sequence

import numpy as np

from . import _core
from ._core import Path, PathOptions, PathSource
from .errors import PathFileError

__all__ = ["line", "ellipse", "hyperellipse", "lemniscate", "helix", "polyline", "from_csv", "from_plan",
           "from_spec", "from_points", "read_waypoints", "read_path_file", "path_options", "help", "SPECS"]

#: The built-in shapes: {name: {"doc": str, "params": {key: {"count", "default", "doc"}}}}, from the C++ table.
SPECS: dict[str, dict[str, Any]] = _core.path_shapes()


def help() -> str:  # noqa: A001 (the grammar's help text, as quadpath-node --help prints it)
    """The path grammar and every built-in shape with its defaults."""
    return _core.path_spec_help()


def path_options(spacing: Optional[float] = None, options: Optional[PathOptions] = None, **fields) -> PathOptions:
    """A new PathOptions: ``options`` (copied) or the C++ defaults, with ``spacing`` and any other field set.
    Unknown fields raise ValueError naming them."""
    o = PathOptions()
    if options is not None:
        for name in dir(PathOptions):  # every read-write field, whatever the struct holds
            attr = getattr(PathOptions, name)
            if not name.startswith("_") and isinstance(attr, property) and attr.fset is not None:
                setattr(o, name, getattr(options, name))
    if spacing is not None:
        fields["spacing"] = spacing
    for name, value in fields.items():
        if name.startswith("_") or not hasattr(o, name):
            raise ValueError(f"unknown path option {name!r} (PathOptions has: spacing, corner_radius, "
                             "corner_tolerance, stop_angle, max_points, max_file_bytes)")
        try:
            setattr(o, name, value)
        except TypeError as e:
            raise ValueError(f"path option {name}={value!r}: {e}") from None
    return o


def read_path_file(filename: str | os.PathLike, max_bytes: int, what: str = "path file",
                   error: type = PathFileError) -> str:
    """The text of a path file: a regular file of at most ``max_bytes``, UTF-8. The edge's part of the grammar
    (the core reads no file). Raises PathFileError (or ``error``) naming the file as ``what``."""
    filename = os.fspath(filename)
    try:
        # O_NONBLOCK: a FIFO opens without waiting for a writer, and is then refused as not a regular file.
        fd = os.open(filename, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise error(f"cannot read {what} {filename!r}: {e.strerror}") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise error(f"cannot read {what} {filename!r}: not a regular file")
        if st.st_size > max_bytes:
            raise error(f"{what} {filename!r} is {st.st_size} bytes, more than "
                        f"PathOptions.max_file_bytes = {max_bytes}")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise error(f"{what} {filename!r} is larger than PathOptions.max_file_bytes = {max_bytes}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{what} {filename!r} is not UTF-8 text: {e}") from None


def _shape(name: str, spacing, options, given: dict) -> Path:
    params = {k: v for k, v in given.items() if v is not None}
    try:
        return _core.make_shape(name, params, path_options(spacing, **options))
    except PathFileError:
        raise
    except ValueError as e:
        raise PathFileError(str(e)) from None


def _shape_doc(name: str) -> str:
    info = SPECS[name]
    keys = ", ".join(f"{k}={','.join(f'{x:g}' for x in p['default']) or '(required)'}"
                     for k, p in info["params"].items() if p["default"] or p["count"] == -3)
    return f"{info['doc']}. Defaults (the C++ shape table's): {keys}."


def line(start: Optional[Sequence[float]] = None, end: Optional[Sequence[float]] = None,
         spacing: Optional[float] = None, **options) -> Path:
    return _shape("line", spacing, options, {"start": start, "end": end})


def ellipse(a: Optional[float] = None, b: Optional[float] = None, z: Optional[float] = None,
            center: Optional[Sequence[float]] = None, spacing: Optional[float] = None, **options) -> Path:
    return _shape("ellipse", spacing, options, {"a": a, "b": b, "z": z, "center": center})


def hyperellipse(a: Optional[float] = None, b: Optional[float] = None, n: Optional[float] = None,
                 z: Optional[float] = None, center: Optional[Sequence[float]] = None,
                 spacing: Optional[float] = None, **options) -> Path:
    return _shape("hyperellipse", spacing, options, {"a": a, "b": b, "n": n, "z": z, "center": center})


def lemniscate(a: Optional[float] = None, z: Optional[float] = None, center: Optional[Sequence[float]] = None,
               spacing: Optional[float] = None, **options) -> Path:
    return _shape("lemniscate", spacing, options, {"a": a, "z": z, "center": center})


def helix(radius: Optional[float] = None, pitch: Optional[float] = None, turns: Optional[float] = None,
          z0: Optional[float] = None, center: Optional[Sequence[float]] = None, spacing: Optional[float] = None,
          **options) -> Path:
    return _shape("helix", spacing, options, {"radius": radius, "pitch": pitch, "turns": turns, "z0": z0,
                                              "center": center})


def polyline(points, closed: bool = False, spacing: Optional[float] = None, **options) -> Path:
    return _shape("polyline", spacing, options, {"points": np.asarray(points, dtype=float).reshape(-1),
                                                 "closed": 1.0 if closed else 0.0})


for _f in (line, ellipse, hyperellipse, lemniscate, helix, polyline):
    _f.__doc__ = _shape_doc(_f.__name__)
del _f


def read_waypoints(spec: str | os.PathLike, **options) -> _core.Waypoints:
    """The waypoints of a waypoint file (``csv:FILE``, ``plan:FILE`` or a file name), before resampling; their
    ``notes`` say what the reader skipped or merged. Raises PathFileError."""
    spec = os.fspath(spec)
    try:
        ps = _core.parse_path_spec(spec)
        if ps.source == PathSource.Shape:
            raise PathFileError(f"path {spec!r} is a shape, not a waypoint file")
        return _core.read_waypoints(ps, path_options(**options), read_path_file)
    except PathFileError:
        raise
    except ValueError as e:
        raise PathFileError(str(e)) from None


def from_spec(spec: str | os.PathLike, spacing: Optional[float] = None, closed: Optional[bool] = None,
              **options) -> Path:
    """The path a spec names, exactly as ``quadpath-node --path SPEC`` builds it: a shape with parameters or a
    waypoint file (``closed`` forces a file's path closed / open; None: as the file says). A plan's skipped items
    are warned about. Raises PathFileError naming the problem."""
    spec = os.fspath(spec)
    opts = path_options(spacing, **options)
    try:
        ps = _core.parse_path_spec(spec)
        if ps.source == PathSource.Shape:
            if closed is not None:
                raise PathFileError(f"closed= applies to waypoint files; the shape {ps.name!r} decides "
                                    "(a closed polyline: polyline:points=...,closed=1)")
            return _core.make_shape(ps.name, ps.params, opts)
        w = _core.read_waypoints(ps, opts, read_path_file)
        for note in w.notes:
            warnings.warn(note, stacklevel=2)
        return _core.path_from_waypoints(w, opts, -1 if closed is None else int(bool(closed)),
                                         f"path file {ps.file!r}")
    except PathFileError:
        raise
    except ValueError as e:
        raise PathFileError(str(e)) from None


def from_csv(filename: str | os.PathLike, spacing: Optional[float] = None, closed: Optional[bool] = None,
             **options) -> Path:
    """Path from a CSV waypoint file: columns x, y, z [m] and optionally yaw [rad] or yaw_deg [deg] and speed
    [m/s] (the limit from that waypoint on). A header naming the columns is optional (without one: x, y, z[, yaw
    [, speed]]); '#' lines are comments; ``closed`` defaults to a '# closed' line being present."""
    return from_spec("csv:" + os.fspath(filename), spacing=spacing, closed=closed, **options)


def from_plan(filename: str | os.PathLike, spacing: Optional[float] = None, **options) -> Path:
    """Path from a QGroundControl ``.plan`` mission: its positional SimpleItems as waypoints in local ENU metres
    around the first one (the WGS-84 tangent plane there), z the altitude above home, headings as per-waypoint
    yaw, DO_CHANGE_SPEED as speed limits."""
    return from_spec("plan:" + os.fspath(filename), spacing=spacing, **options)


def from_points(points, closed: bool = False, spacing: Optional[float] = None, **options) -> Path:
    """A path through points that already are a path (a logged ``path_t``, a path's own ``points``): its corners
    are not rounded again (``corner_radius=0``), so the geometry is kept; sharp turns are still stop points."""
    options.setdefault("corner_radius", 0.0)
    o = path_options(spacing, **options)
    o.closed = bool(closed)
    return Path(np.asarray(points, dtype=float), options=o)
