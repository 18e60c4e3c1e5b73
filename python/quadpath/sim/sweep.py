"""Parameter sweeps: many simulated flights -> one DataFrame of metrics, serially or in parallel.

``quadpath.sweep(grid, path=..., executor=None)`` flies every run of ``grid`` with ``quadpath.simulate`` and
returns one row per run: ``run`` (its index), ``seed``, the run's parameters, the flight's metrics
(``FlightResult.metrics``: rmse, distance, consumed_soc_percent, ..., failed, stop_reason, wall_time_s) and
``error`` (None, or the message of the ValueError that refused the run's parameters: one bad run never loses the
others). Rows come in run order whatever the executor.

A run's parameters are ``quadpath.simulate`` keywords (``profile``, ``vmax``, ``gains``, ``vehicle``, ``battery``,
``power``, ``adaptation``, ``navdata``, ``controller``, ``duration``, ``distance``, ``controller_rate``,
``dynamics_rate``, ``command_delay``, ``max_tracking_error``, ``start_offset``, ``initial_pose``,
``hover_overhead``, ``pose_feedback``, ...) plus:

- ``setup``: ``"default"``, ``"paper"`` or a SimulationSetup (the base every other parameter modifies);
- ``wind``: the constant wind [x, y, z] [m/s] (``VehicleParams.wind_world``);
- ``seed``: the run's seed (see below);
- a dotted field of a part of the set-up: ``vehicle.mass``, ``battery.capacity``, ``power.avionics_power``,
  ``adaptation.x.kp``, ``navdata.velocity_noise_std``, ``simulation.command_delay``, ``controller.window_back``,
  ``controller.gains.k``, ``controller.profile.ksc`` (applied after the part's preset, so
  ``{"vehicle": "ardrone2_tum", "vehicle.mass": 0.42}`` works).

Seeds. ``seed=None`` (default) keeps the set-up's seeds (every run draws the same noise: runs differ only by their
parameters); ``seed=S`` gives run i the seed S + i. The seed goes to the navdata sensor (``NavdataParams.seed``)
and the vehicle's velocity noise (``VehicleParams.seed``) unless the run sets those itself; the ``seed`` column
records the navdata seed each run flew with.

Executors: ``None`` (serial, in this process), any ``concurrent.futures.Executor`` (e.g.
``ProcessPoolExecutor(2)``), or a Dask ``distributed.Client`` (``quadpath.parallel.dask_client("local:2")``,
``"tcp://HOST:PORT"`` or ``"tls://HOST:PORT"``; ``pip install "quadpath[dask]"``). Each task is a run's plain
parameters (the Path and the configuration structs are picklable) and returns a plain row; a worker keeps no state
between tasks. A Dask cluster runs code as the cluster decides: use only your own cluster (Dask pickles both ways).
"""
from __future__ import annotations

import itertools
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from .. import _core
from .._core import ControllerConfig, Path
from ..parallel import map_ordered
from .simulation import _copy_struct, make_profile, make_setup, make_vehicle_config, simulate

__all__ = ["sweep", "expand_grid", "SWEEP_PARTS"]

#: Roots of dotted parameters: the part of the set-up each names.
SWEEP_PARTS = ("vehicle", "battery", "power", "adaptation", "navdata", "simulation", "controller")
_VEHICLE_PARTS = ("vehicle", "battery", "power", "adaptation", "navdata")
_EXCLUDED_EQUAL = ("wall_time_s", "real_time_factor")  # what differs between two runs of the same flight
_NO_RECORD = 2 ** 30  # record_every of a sweep's flights: first and last rows only (the metrics are unaffected)


def expand_grid(grid: Union[Mapping[str, Sequence[Any]], Iterable[Mapping[str, Any]]]) -> list[dict[str, Any]]:
    """The runs of a grid: a mapping {name: [values]} gives its Cartesian product (the first name varies
    slowest), a sequence of mappings is taken as the list of runs. A scalar value in a mapping is one value."""
    if isinstance(grid, Mapping):
        names = list(grid)
        values = []
        for n in names:
            v = grid[n]
            if isinstance(v, (str, bytes)) or not isinstance(v, Iterable):
                v = [v]
            values.append(list(v))
        return [dict(zip(names, combo)) for combo in itertools.product(*values)]
    runs = []
    for i, run in enumerate(grid):
        if not isinstance(run, Mapping):
            raise ValueError(f"grid: run {i} is {type(run).__name__}, expected a mapping of parameters")
        runs.append(dict(run))
    return runs


def _set_dotted(obj: Any, parts: list[str], value: Any, full: str) -> None:
    """Sets the field named by ``parts`` (a path through nested structs) of ``obj`` to ``value``."""
    name = parts[0]
    if name.startswith("_") or not hasattr(obj, name):
        raise ValueError(f"{full}: {type(obj).__name__} has no field {name!r}")
    try:
        if len(parts) == 1:
            setattr(obj, name, value)
        else:
            child = getattr(obj, name)
            _set_dotted(child, parts[1:], value, full)
            setattr(obj, name, child)  # write the changed nested struct back (it may be a copy)
    except TypeError as e:
        raise ValueError(f"{full}={value!r}: {e}") from None


def _fly_chunk(task: tuple) -> list[dict[str, Any]]:
    """A chunk of runs on one worker (a picklable top-level function): (path, fixed parameters,
    [(index, run parameters, seed)]) -> rows. The path and the fixed parameters cross once per chunk."""
    path, fixed, runs = task
    return [_fly_run((i, path, params, fixed, seed)) for i, params, seed in runs]


def _fly_run(task: tuple) -> dict[str, Any]:
    """One run: (index, path, run parameters, fixed parameters, seed) -> row."""
    index, path, params, fixed, seed = task
    row: dict[str, Any] = {"run": index}
    try:
        kw = {"record_every": _NO_RECORD}  # the metrics cover every controller step whatever the record holds
        kw.update(fixed)
        kw.update(params)
        kw.pop("seed", None)
        dotted = {k: kw.pop(k) for k in list(kw) if "." in k}
        wind = kw.pop("wind", None)
        if dotted or wind is not None or seed is not None:
            # Build the set-up here: its parts with the run's replacements (presets, structs, dicts), then the
            # dotted fields, the wind and the seed. Otherwise simulate() gets the keywords as a user would pass them.
            kw["setup"] = _modified_setup(kw, dotted, wind, seed)
        row["seed"] = int(make_setup(kw.get("setup", "default")).vehicle.navdata.seed)  # the seed flown
        result = simulate(path, **kw)
        row.update(result.metrics)
        row["error"] = None
    except ValueError as e:
        row.setdefault("seed", None if seed is None else int(seed))
        row["error"] = str(e)
    return row


def _modified_setup(kw: dict[str, Any], dotted: dict[str, Any], wind: Any, seed: Optional[int]):
    """The SimulationSetup of a run; pops the part keywords it consumes from ``kw`` (and sets kw["controller"]
    when a dotted controller field is given)."""
    setup = make_setup(kw.pop("setup", "default"))
    parts = {p: kw.pop(p) for p in _VEHICLE_PARTS if p in kw}
    if parts:
        setup.vehicle = make_vehicle_config(parts.get("vehicle"), parts.get("battery"), parts.get("power"),
                                            parts.get("adaptation"), parts.get("navdata"), base=setup.vehicle)
    controller = kw.pop("controller", None)
    controller = _copy_struct(controller) if controller is not None else None
    for name, value in dotted.items():
        root, rest = name.split(".", 1)
        if root in _VEHICLE_PARTS:
            part = getattr(setup.vehicle, root)
            _set_dotted(part, rest.split("."), value, name)
            setattr(setup.vehicle, root, part)
        elif root == "simulation":
            sim = setup.simulation
            _set_dotted(sim, rest.split("."), value, name)
            setup.simulation = sim
        elif root == "controller":
            if controller is None:
                controller = ControllerConfig(gains=kw.pop("gains", None) or _core.ControllerGains(),
                                              profile=make_profile(kw.pop("profile", None), kw.pop("vmax", None)))
            _set_dotted(controller, rest.split("."), value, name)
        else:
            raise ValueError(f"{name}: unknown part {root!r} (known: {', '.join(SWEEP_PARTS)})")
    if controller is not None:
        kw["controller"] = controller
    if wind is not None:
        w = np.asarray(wind, dtype=float).reshape(-1)
        if w.shape != (3,):
            raise ValueError(f"wind: expected [x, y, z] [m/s], got {wind!r}")
        v = setup.vehicle.vehicle
        v.wind_world = w
        setup.vehicle.vehicle = v
    if seed is not None:
        if "navdata.seed" not in dotted:
            nav = setup.vehicle.navdata
            nav.seed = int(seed)
            setup.vehicle.navdata = nav
        if "vehicle.seed" not in dotted:
            v = setup.vehicle.vehicle
            v.seed = int(seed)
            setup.vehicle.vehicle = v
    return setup


def _param_column(value: Any) -> Any:
    """A parameter as a DataFrame cell: numbers, strings, bools and None as they are, arrays as tuples, structs
    as their repr."""
    if value is None or isinstance(value, (bool, int, float, str, np.floating, np.integer)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(np.asarray(value).reshape(-1).tolist())
    return repr(value)


def sweep(grid: Union[Mapping[str, Sequence[Any]], Iterable[Mapping[str, Any]]], path: Union[Path, str], *,
          executor: Any = None, seed: Optional[int] = None, progress: Optional[Callable[[int, int], None]] = None,
          chunksize: Optional[int] = None, **fixed: Any):
    """Flies every run of ``grid`` on ``path`` and returns a pandas DataFrame, one row per run (see the module
    docstring for the parameters, seeds and executors). ``path``: a quadpath.Path or a path spec
    (``quadpath.paths.from_spec``). ``fixed``: parameters shared by every run (a run's own value wins).
    ``progress(done, total)`` is called as runs finish. On an executor the runs go in chunks of ``chunksize``
    (default: about 32 chunks in all) so that a task's overhead is shared. ValueError for a malformed grid; a
    run whose parameters are refused gets its message in the ``error`` column."""
    import pandas as pd

    from .. import paths as _paths

    if isinstance(path, str):
        path = _paths.from_spec(path)
    if not isinstance(path, Path):
        raise ValueError(f"path: expected a quadpath.Path or a path spec, got {type(path).__name__}")
    runs = expand_grid(grid)
    if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed: expected None or an integer >= 0, got {seed!r}")
    specs = [(i, run, run.get("seed", None if seed is None else int(seed) + i)) for i, run in enumerate(runs)]
    if chunksize is None:
        chunksize = 1 if executor is None else max(1, -(-len(specs) // 32))
    if chunksize < 1:
        raise ValueError(f"chunksize: expected >= 1, got {chunksize}")
    chunks = [specs[k:k + chunksize] for k in range(0, len(specs), chunksize)]
    tasks = [(path, dict(fixed), chunk) for chunk in chunks]
    done = map_ordered(_fly_chunk, tasks, executor=executor, progress=progress, sizes=[len(c) for c in chunks])
    rows = [row for chunk in done for row in chunk]
    names = list(dict.fromkeys(k for run in runs for k in run))
    out = []
    for run, row in zip(runs, rows):
        r = {"run": row["run"], "seed": row.get("seed")}
        for n in names:
            if n != "seed":
                r[n] = _param_column(run.get(n))
        r.update({k: v for k, v in row.items() if k not in ("run", "seed")})
        out.append(r)
    frame = pd.DataFrame(out)
    if "error" not in frame:
        frame["error"] = None
    return frame


def comparable(frame) -> Any:
    """The sweep's frame without the columns that differ between two runs of the same flights (wall time)."""
    return frame.drop(columns=[c for c in _EXCLUDED_EQUAL if c in frame.columns])

