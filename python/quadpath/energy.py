"""Speed profiles beyond eq. (22): V_d(s) tables and the energy-optimal profile (the paper's Section VII).

- ``speed_table(s, v)``, ``read_speed_table(file)``, ``write_speed_table(file, profile)``: a V_d(s) table as
  ``SpeedProfileParams(mode=SpeedMode.Table)``, from arrays or a CSV ``s,v`` (the core's one reader and writer,
  ``parse_speed_table_csv`` / ``format_speed_table_csv``), flown by the controller, ``quadpath.simulate`` and
  ``quadpath-node --speed-table FILE`` alike.
- ``optimal_profile(path, setup=..., ...)``: the energy-optimal profile for a set-up, never worse than eq. (22) in
  closed loop: candidates of the dynamic programme (energy_profile.hpp) and eq. (22) itself flown by the simulator,
  the least energy at no higher RMSE returned (a ClosedLoopProfile saying which and by how much it wins).
- ``steady_optimal_profile(path, setup=..., ...)``: the programme alone for a set-up's vehicle, power model and pack
  (``quadpath.optimal_speed_profile`` with the parts taken from the set-up), optimal under its steady models.
- ``lateral_acceleration_for_error(budget, ...)``: a lateral bound a_lat from a tracking-error budget, measured in
  closed loop on circles.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from . import _core, paths
from ._core import EnergyProfile, EnergyProfileParams, Path, PathOptions, SpeedMode, SpeedProfileParams
from .errors import SpeedTableError

__all__ = ["speed_table", "read_speed_table", "write_speed_table", "optimal_profile", "steady_optimal_profile",
           "ClosedLoopProfile", "ClosedLoopCandidate", "energy_params", "lateral_acceleration_for_error"]


def speed_table(s, v) -> SpeedProfileParams:
    """``SpeedProfileParams`` of SpeedMode.Table from knots: arc lengths ``s`` [m] (strictly increasing) and V_d ``v``
    [m/s] (> 0). Bad knots raise ValueError naming the knot."""
    s = np.asarray(s, dtype=float).reshape(-1)
    v = np.asarray(v, dtype=float).reshape(-1)
    if s.shape != v.shape:
        raise ValueError(f"speed_table: {s.size} arc lengths but {v.size} speeds")
    return SpeedProfileParams.table(s, v)


def read_speed_table(filename: Union[str, os.PathLike], max_bytes: Optional[int] = None) -> SpeedProfileParams:
    """A V_d(s) table from a CSV file ``s,v`` [m, m/s] (header optional, ``#`` comments): the format
    ``quadpath-plan --write-profile`` writes and ``quadpath-node --speed-table`` reads. A regular file of at most
    ``max_bytes`` (default PathOptions.max_file_bytes). Raises SpeedTableError naming the file (and line)."""
    limit = PathOptions().max_file_bytes if max_bytes is None else int(max_bytes)
    text = paths.read_path_file(filename, limit, what="speed table", error=SpeedTableError)
    try:
        s, v = _core.parse_speed_table_csv(text, os.fspath(filename))
    except ValueError as e:
        raise SpeedTableError(str(e)) from None
    return SpeedProfileParams.table(s, v)


def _knots(profile) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(profile, EnergyProfile):
        profile = profile.table()
    if isinstance(profile, SpeedProfileParams):
        if profile.mode != SpeedMode.Table:
            raise SpeedTableError(f"write_speed_table: {profile!r} is not a table (SpeedMode.Table); for eq. (22) "
                                  "tabulate it first: speed_table(path.arc_length, SpeedProfile(path, params).table)")
        return np.asarray(profile.table_s, dtype=float), np.asarray(profile.table_speed, dtype=float)
    s, v = profile
    return np.asarray(s, dtype=float), np.asarray(v, dtype=float)


def write_speed_table(filename: Union[str, os.PathLike], profile, comments: Sequence[str] = (),
                      overwrite: bool = False) -> str:
    """Writes a V_d(s) table (a Table SpeedProfileParams, an EnergyProfile or (s, v) arrays) as CSV ``s,v`` that
    ``read_speed_table`` and ``quadpath-node --speed-table`` read back exactly, with ``# `` comment lines first.
    The file is created exclusively (an existing file, or a symlink, is never written through) unless
    ``overwrite``; then an existing regular file is replaced. Returns the file name; SpeedTableError on failure."""
    s, v = _knots(profile)
    speed_table(s, v)  # validates the knots before anything is written
    text = _core.format_speed_table_csv(s, v, list(comments))
    filename = os.fspath(filename)
    flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    flags |= os.O_TRUNC if overwrite else os.O_EXCL
    try:
        fd = os.open(filename, flags | getattr(os, "O_NONBLOCK", 0), 0o644)
    except FileExistsError:
        raise SpeedTableError(f"speed table {filename!r} exists: not overwritten (overwrite=True / --force to "
                              "replace it)") from None
    except OSError as e:
        raise SpeedTableError(f"cannot write speed table {filename!r}: {e.strerror}") from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        import stat
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise SpeedTableError(f"cannot write speed table {filename!r}: not a regular file")
        f.write(text)
    return filename


def energy_params(params: Optional[EnergyProfileParams] = None, **fields) -> EnergyProfileParams:
    """A new EnergyProfileParams: ``params`` (copied) or the C++ defaults, with the given fields set (None = keep).
    Unknown fields raise ValueError naming them."""
    out = EnergyProfileParams()
    names = [n for n in dir(EnergyProfileParams) if not n.startswith("_")
             and isinstance(getattr(EnergyProfileParams, n), property)]
    if params is not None:
        for n in names:
            setattr(out, n, getattr(params, n))
    for name, value in fields.items():
        if value is None:
            continue
        if name not in names:
            raise ValueError(f"unknown energy-profile setting {name!r} (EnergyProfileParams has: {', '.join(names)})")
        setattr(out, name, value)
    out.validate()
    return out


def steady_optimal_profile(path: Path, setup="default", *, vehicle=None, battery=None, power=None,
                           params: Optional[EnergyProfileParams] = None, **fields) -> EnergyProfile:
    """The dynamic programme of energy_profile.hpp alone: the profile of ``path`` that is optimal under the steady
    models of the set-up's vehicle, power model and pack (``"default"``, ``"paper"`` or a SimulationSetup;
    ``vehicle`` / ``battery`` / ``power`` override its parts as in ``quadpath.simulate``), with EnergyProfileParams
    ``params`` and/or its fields as keywords (``vmax=``, ``max_acceleration=``, ``max_lateral_acceleration=``,
    ``tilt_fraction=``, ``time_weight=``, ...). Not checked in closed loop: ``optimal_profile`` is."""
    vcfg = _vehicle_config(setup, vehicle, battery, power)
    prm = energy_params(params, **fields)
    return _core.optimal_speed_profile(path, vcfg.vehicle, vcfg.power, vcfg.battery, prm)


def _vehicle_config(setup, vehicle, battery, power):
    from .sim.simulation import make_setup, make_vehicle_config

    chosen = make_setup(setup)
    if isinstance(setup, str) and setup == "default" and vehicle is None:
        return make_vehicle_config("ardrone2", battery, power)
    return make_vehicle_config(vehicle, battery, power, base=chosen.vehicle)


#: The programme's knobs that ``optimal_profile`` searches in closed loop when they are not given: the lateral bound
#: a_lat [m/s^2] (the tracking budget), then at the best a_lat the pair (max_acceleration [m/s^2], tilt_fraction)
#: and the time weight lambda [W] of energy + lambda time.
SEARCH_A_LAT = (0.45, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0)
SEARCH_ACCEL_TILT = ((1.0, 0.7), (1.5, 0.85), (2.0, 1.0))
SEARCH_TIME_WEIGHT = (0.0, 5.0, 20.0)
#: Bisection steps refining a_lat between the highest bound of SEARCH_A_LAT within eq. (22)'s RMSE and the next one.
SEARCH_BISECTIONS = 4
#: RMSE tolerance [m] of ``optimal_profile``: a candidate may track at most this much worse than eq. (22) (0: none).
RMSE_TOLERANCE = 0.0


@dataclass
class ClosedLoopCandidate:
    """One profile flown by ``optimal_profile``'s search: its label, knobs, and the closed-loop flight's electrical
    energy [Wh] (from the start, the set-up's overhead included), RMSE [m], stop reason and whether it failed."""

    label: str
    knobs: dict
    energy_wh: float
    rmse: float
    stop_reason: str
    failed: bool
    feasible: bool = False


class ClosedLoopProfile(SpeedProfileParams):
    """The profile ``optimal_profile`` returns: a V_d(s) table (SpeedMode.Table) that ``quadpath.simulate``,
    ``quadpath.plan``, ``write_speed_table`` and ``quadpath-node --speed-table`` take as any table, with what the
    closed-loop check found:

    - ``kind``: ``"optimal"`` (a profile of the dynamic programme won) or ``"eq22"`` (nothing beat eq. (22): its
      values, tabulated at the path's points, which fly eq. (22)'s flight);
    - ``knobs``: the winner's EnergyProfileParams settings (empty for eq. (22));
    - ``energy_wh``, ``rmse``: its closed-loop flight; ``eq22_energy_wh``, ``eq22_rmse``: eq. (22)'s (V_max,
      k_sc, k_c) on the same flight; ``saving_percent`` = 100 (1 - energy / eq. (22)'s) (0 for eq. (22));
    - ``steady``: the EnergyProfile of the winner under the steady models (for eq. (22): its evaluation,
      ``evaluate_speed_profile``); its fields (``speed``, ``time``, ``length``, ``electrical_energy``, ...) are read
      through this object too (not carried by a pickled or copied object: None there);
    - ``candidates``: every ClosedLoopCandidate tried; ``flights``: how many closed-loop flights that took (eq. (22)
      included); ``wall_time_s``: the search's cost; ``flight``: the
      keywords of the check flights (distance [m], duration [s]).
    """

    def __init__(self) -> None:
        super().__init__()
        self.kind = "eq22"
        self.knobs: dict = {}
        self.energy_wh = math.nan
        self.rmse = math.nan
        self.eq22_energy_wh = math.nan
        self.eq22_rmse = math.nan
        self.saving_percent = 0.0
        self.steady: Optional[EnergyProfile] = None
        self.candidates: list = []
        self.wall_time_s = 0.0
        self.flights = 0
        self.flight: dict = {}
        self.eq22: Optional[SpeedProfileParams] = None
        self.eq22_failed = ""  # eq. (22)'s stop reason when its flight failed ("" when it flew the mission)

    def __reduce__(self):
        # Pickled (process pools, quadpath.sweep) and copied as its table's fields and what it found; the steady
        # EnergyProfile (a C++ result) stays behind.
        fields = {n: getattr(self, n) for n in dir(SpeedProfileParams) if not n.startswith("_")
                  and isinstance(getattr(SpeedProfileParams, n), property)
                  and getattr(SpeedProfileParams, n).fset is not None}
        state = {k: v for k, v in self.__dict__.items() if k not in ("steady", "eq22")}
        eq22 = None if self.eq22 is None else (self.eq22.vmax, self.eq22.ksc, self.eq22.kc)
        return (_rebuild_closed_loop_profile, (fields, state, eq22))

    def __getattr__(self, name):  # only for what the table itself does not have: the steady EnergyProfile's fields
        steady = self.__dict__.get("steady")
        if steady is not None and not name.startswith("_"):
            return getattr(steady, name)
        raise AttributeError(name)

    def summary(self) -> str:
        """One line: which profile was returned and by how much it wins over eq. (22) in closed loop."""
        e22 = (f"eq. (22) (V_max {self.eq22.vmax:g}, k_sc {self.eq22.ksc:g}, k_c {self.eq22.kc:g})"
               if self.eq22 is not None else "eq. (22)")
        knobs = ", ".join(f"{k} {v:g}" for k, v in self.knobs.items())
        if self.kind == "optimal" and self.eq22_failed:
            return (f"optimal profile ({knobs}): {self.energy_wh:.4f} Wh, RMSE {self.rmse:.3f} m in closed loop, "
                    f"where {e22} fails ({self.eq22_failed}); {self.flights} closed-loop flights, "
                    f"{self.wall_time_s:.1f} s")
        if self.kind == "optimal":
            return (f"optimal profile ({knobs}): {self.energy_wh:.4f} Wh against {self.eq22_energy_wh:.4f} Wh of "
                    f"{e22} in closed loop ({self.saving_percent:.2f} % less), RMSE {self.rmse:.3f} m against "
                    f"{self.eq22_rmse:.3f} m; {self.flights} closed-loop flights, {self.wall_time_s:.1f} s")
        return (f"{e22}: no profile of the programme used less energy at no higher RMSE in closed loop "
                f"({self.eq22_energy_wh:.4f} Wh, RMSE {self.eq22_rmse:.3f} m); {self.flights} closed-loop flights, "
                f"{self.wall_time_s:.1f} s")


def _rebuild_closed_loop_profile(fields: dict, state: dict, eq22) -> ClosedLoopProfile:
    out = ClosedLoopProfile()
    for name, value in fields.items():
        setattr(out, name, value)
    out.__dict__.update(state)
    if eq22 is not None:
        out.eq22 = SpeedProfileParams(mode=SpeedMode.Curvature, vmax=eq22[0], ksc=eq22[1], kc=eq22[2])
    return out


def optimal_profile(path: Path, setup="default", *, vehicle=None, battery=None, power=None,
                    params: Optional[EnergyProfileParams] = None, closed_loop: bool = True,
                    ksc: Optional[float] = None, kc: Optional[float] = None, distance: Optional[float] = None,
                    rmse_tolerance: float = RMSE_TOLERANCE, simulate_kw: Optional[dict] = None, **fields):
    """The energy-optimal profile of ``path`` for a set-up (``"default"``, ``"paper"`` or a SimulationSetup;
    ``vehicle`` / ``battery`` / ``power`` override its parts as in ``quadpath.simulate``), never worse than eq. (22)
    in closed loop.

    The dynamic programme (energy_profile.hpp) is optimal under steady models; the tracking corrections and the
    inner loop cost energy it does not see. So candidates of the programme, its knobs searched where not given
    (``max_lateral_acceleration`` over SEARCH_A_LAT, refined by SEARCH_BISECTIONS bisections towards eq. (22)'s
    RMSE; then at the best one (``max_acceleration``, ``tilt_fraction``) over SEARCH_ACCEL_TILT and ``time_weight``
    over SEARCH_TIME_WEIGHT; knobs that give the same profile fly once), are each flown by the closed-loop
    simulator on the set-up, and so is eq. (22) at the same V_max and the paper's (k_sc, k_c) = (2, 0.8) unless
    ``ksc`` / ``kc`` are given. The least-energy candidate whose flight uses no more energy than eq. (22)'s, tracks
    no worse (RMSE <= eq. (22)'s + ``rmse_tolerance`` [m], default 0) and did not fail is returned; when none does,
    eq. (22) is (when eq. (22)'s own flight fails, the least-energy candidate that does not). The check flight:
    ``distance`` [m] (default one lap of a closed path, an open one to its end), ``simulate_kw`` passed to
    ``quadpath.simulate``. Returns a ClosedLoopProfile (a table that says which profile it is and by how much it
    wins: ``kind``, ``saving_percent``, ``summary()``). Cost: 10-17 closed-loop flights (one lap of the paper's
    ellipse: 2-7 s on a loaded 2-core machine: 13 flights).

    ``closed_loop=False``: the programme's own optimum at the given knobs, unchecked (``steady_optimal_profile``,
    an EnergyProfile), as Table V sweeps it."""
    if not closed_loop:
        return steady_optimal_profile(path, setup, vehicle=vehicle, battery=battery, power=power, params=params,
                                      **fields)
    import time as _time

    from .sim.simulation import simulate

    t0 = _time.perf_counter()
    vcfg = _vehicle_config(setup, vehicle, battery, power)
    base = energy_params(params, **fields)
    given = {k for k, v in fields.items() if v is not None}
    if params is not None:  # a params object pins every knob it holds
        given |= {"max_lateral_acceleration", "max_acceleration", "tilt_fraction", "time_weight"}
    ref = SpeedProfileParams(mode=SpeedMode.Curvature, vmax=float(base.vmax))
    if ksc is not None:
        ref.ksc = float(ksc)
    if kc is not None:
        ref.kc = float(kc)
    ref.validate()
    if not (math.isfinite(rmse_tolerance) and rmse_tolerance >= 0.0):
        raise ValueError(f"rmse_tolerance: expected a length >= 0 [m], got {rmse_tolerance!r}")
    if distance is None:
        distance = path.length if path.closed else None
    elif not (math.isfinite(distance) and distance > 0.0):
        raise ValueError(f"distance must be > 0 [m], got {distance!r}")
    eq22_table = speed_table(path.arc_length, _core.SpeedProfile(path, ref).table)
    slowest = float(np.min(eq22_table.table_speed))
    horizon = (distance if distance is not None else path.length) / max(min(slowest, 0.3), 0.05)
    flight_kw = dict(simulate_kw or {})
    flight_kw.setdefault("duration", 3.0 * horizon + 120.0)
    if distance is not None:
        flight_kw["distance"] = float(distance)

    def fly(profile) -> tuple[float, float, str, bool]:
        r = simulate(path, profile, setup=setup, vehicle=vcfg, **flight_kw)
        return r.metrics["consumed_energy_wh"], r.metrics["rmse"], r.stop_reason, bool(r.failed)

    e22, rmse22, stop22, failed22 = fly(ref)
    candidates = [ClosedLoopCandidate("eq22", {}, e22, rmse22, stop22, failed22, False)]
    seen: dict = {}

    flown: dict = {}  # the programme's table (bytes) -> its flight: knobs that give the same profile fly once

    def attempt(**knobs) -> Optional[ClosedLoopCandidate]:
        prm = energy_params(base, **knobs)
        key = tuple(float(getattr(prm, k)) for k in ("max_lateral_acceleration", "max_acceleration",
                                                     "tilt_fraction", "time_weight"))
        if key in seen:
            return seen[key][0]
        try:
            opt = _core.optimal_speed_profile(path, vcfg.vehicle, vcfg.power, vcfg.battery, prm)
        except ValueError:
            seen[key] = (None, None)
            return None
        speeds = np.asarray(opt.speed, dtype=float).tobytes()
        if speeds not in flown:
            flown[speeds] = fly(opt)
        e, rmse, stop, failed = flown[speeds]
        c = ClosedLoopCandidate("optimal", {k: float(getattr(prm, k)) for k in
                                            ("max_lateral_acceleration", "max_acceleration", "tilt_fraction",
                                             "time_weight")}, e, rmse, stop, failed)
        # A failed eq. (22) flight (forced landing, stall, end not reached) bounds nothing: then any candidate that
        # flies the mission is feasible.
        c.feasible = (not failed) and (failed22 or (e <= e22 and rmse <= rmse22 + rmse_tolerance))
        candidates.append(c)
        seen[key] = (c, opt)
        return c

    def better(c, best):
        return c is not None and c.feasible and (best is None or c.energy_wh < best.energy_wh)

    def knob_values(name, values):
        return [getattr(base, name)] if name in given else list(values)

    best = None
    lat = knob_values("max_lateral_acceleration", SEARCH_A_LAT)
    tried = []
    for a_lat in lat:
        c = attempt(max_lateral_acceleration=a_lat)
        tried.append((a_lat, c))
        if better(c, best):
            best = c
    # The energy falls and the RMSE grows with a_lat: refine it by bisection between the highest bound that tracks
    # no worse than eq. (22) and the next one up (as Table V does), keeping the best feasible one.
    ok = [a for a, c in tried if c is not None and not c.failed and (failed22 or c.rmse <= rmse22 + rmse_tolerance)]
    a_lo = max(ok) if ok else lat[0]
    above = [a for a in lat if a > a_lo]
    a_hi = above[0] if (ok and above) else None
    for _ in range(SEARCH_BISECTIONS if a_hi is not None else 0):
        a_mid = 0.5 * (a_lo + a_hi)
        c = attempt(max_lateral_acceleration=a_mid)
        if c is not None and not c.failed and (failed22 or c.rmse <= rmse22 + rmse_tolerance):
            a_lo = a_mid
            if better(c, best):
                best = c
        else:
            a_hi = a_mid
    # The other knobs at the best feasible a_lat, or at the highest one within eq. (22)'s RMSE.
    pin = {"max_lateral_acceleration": best.knobs["max_lateral_acceleration"] if best is not None else a_lo}
    accel = ([(base.max_acceleration, base.tilt_fraction)] if {"max_acceleration", "tilt_fraction"} & given
             else list(SEARCH_ACCEL_TILT))
    for a_max, tilt in accel:
        for w in knob_values("time_weight", SEARCH_TIME_WEIGHT):
            c = attempt(**pin, max_acceleration=a_max, tilt_fraction=tilt, time_weight=w)
            if better(c, best):
                best = c
    out = ClosedLoopProfile()
    out.eq22 = ref
    out.eq22_energy_wh, out.eq22_rmse = e22, rmse22
    out.eq22_failed = failed22 and stop22
    out.candidates = candidates
    out.flight = dict(flight_kw)
    if best is not None:
        opt = next(o for c, o in seen.values() if c is best)
        table = opt.table()
        out.kind, out.knobs = "optimal", dict(best.knobs)
        out.energy_wh, out.rmse = best.energy_wh, best.rmse
        out.saving_percent = 100.0 * (1.0 - best.energy_wh / e22) if e22 > 0 and not failed22 else 0.0
        out.steady = opt
    else:
        table = eq22_table
        out.kind = "eq22"
        out.energy_wh, out.rmse = e22, rmse22
        out.steady = _core.evaluate_speed_profile(path, np.asarray(eq22_table.table_speed), vcfg.vehicle,
                                                  vcfg.power, vcfg.battery, base)
    out.mode = SpeedMode.Table
    out.table_s = list(table.table_s)
    out.table_speed = list(table.table_speed)
    out.vmax = float(max(table.table_speed))
    out.flights = 1 + len(flown)
    out.wall_time_s = _time.perf_counter() - t0
    return out


def lateral_acceleration_for_error(budget: float, setup="default", radius: float = 4.0,
                                   speeds: Sequence[float] = (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0),
                                   laps: float = 3.0, **simulate_kw) -> dict:
    """The lateral bound a_lat that keeps the steady tracking error within ``budget`` [m]: constant-speed flights
    round a circle of ``radius`` [m] in closed loop (``quadpath.simulate`` with ``setup`` and ``simulate_kw``,
    started on the path), the RMS distance to the path over the laps after the first, against v^2 / radius; the
    a_lat where it reaches the budget, interpolated linearly. Returns {"a_lat": m/s^2 (inf if never reached,
    NaN if even the slowest flight exceeds it), "scan": [(a_n, rmse), ...]}."""
    from .sim.simulation import simulate

    if not (math.isfinite(budget) and budget > 0.0):
        raise ValueError(f"budget: expected a tracking error > 0 [m], got {budget!r}")
    circle = paths.ellipse(a=radius, b=radius)
    scan = []
    for v in speeds:
        lap = 2.0 * math.pi * radius / v
        r = simulate(circle, float(v), setup=setup, duration=lap * laps, start_offset=0.0, **simulate_kw)
        rec = r.record
        steady = rec[rec["time"] >= lap]
        rmse = float(np.sqrt(np.mean(np.square(steady["path_distance"])))) if len(steady) else math.inf
        if r.failed:
            rmse = math.inf
        scan.append((v * v / radius, rmse))
    a_lat = math.inf
    for (a0, e0), (a1, e1) in zip(scan, scan[1:]):
        if e0 <= budget < e1:
            a_lat = a0 + (a1 - a0) * ((budget - e0) / (e1 - e0) if math.isfinite(e1) else 0.0)
            break
    if scan and scan[0][1] > budget:
        a_lat = math.nan
    return {"a_lat": a_lat, "scan": scan}
