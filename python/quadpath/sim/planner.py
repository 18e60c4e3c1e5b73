"""Will this mission fit in my battery, with what reserve? ``quadpath.plan(...)`` and ``quadpath-plan MISSION``.

A mission (any path spec, a CSV or QGroundControl ``.plan`` waypoint file: ``quadpath.paths.from_spec``), a vehicle,
its pack and the charge it starts with (a SOC, or the resting voltage before take-off) go in; the profile it would
fly (eq. (22), the energy-optimal profile of energy_profile.hpp, a constant speed, or a V_d(s) table file) is flown
by the closed-loop simulator (``quadpath.simulate``: controller, inner loop, vehicle, power model, battery, and the
set-up's take-off/landing overhead), optionally in a constant wind (an estimate-labelled disturbance: the simulator
blows it on the vehicle, the optimiser plans in still air). Out come the predicted time, distance, Wh, mAh, final
SOC and voltage, the reserve against a minimum SOC and a minimum voltage under load, and the verdict: fits (by how
much) or does not (where along the path the reserve is crossed, short by how much). The profile flown is written as
a CSV ``s,v`` that ``quadpath-node --speed-table`` flies.

``quadpath-plan`` exit codes: 0 the mission fits with the reserve; 1 it does not (reserve crossed, battery empty,
or the flight failed: forced landing, stall, end not reached); 2 bad command line or input (unknown preset, bad
mission file, an existing output file without --force).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Union

import numpy as np

from .. import _core, energy, paths
from .._core import EnergyProfile, Path, SpeedMode, SpeedProfile, SpeedProfileParams
from ..errors import PlanError, QuadpathError
from .simulation import FlightResult, make_setup, make_vehicle_config, simulate

__all__ = ["MissionPlan", "plan", "soc_from_voltage", "format_plan", "main", "PROFILES", "DEFAULT_MIN_SOC"]

#: Profile kinds ``plan(profile=...)`` and ``--profile`` take by name (a file name is a V_d(s) table).
PROFILES = ("optimal", "eq22", "constant")

#: Reserve kept by default: land with at least this SOC [0-1] (a common LiPo practice, an estimate [E]).
DEFAULT_MIN_SOC = 0.2

#: The optimal profile's closed-loop check (energy.optimal_profile) flies the mission's distance up to this [m]
#: (or one lap of a longer closed path): a long mission is checked on its first CHECK_DISTANCE_MAX metres.
CHECK_DISTANCE_MAX = 500.0


def soc_from_voltage(battery, voltage: float) -> float:
    """The SOC [0-1] whose resting pack voltage N_s OCV(SOC) is ``voltage`` [V] (the battery model's OCV curve,
    inverted on its monotonic part by bisection). ValueError outside the curve's range."""
    b = battery
    full = b.series_cells * _core.cell_open_circuit_voltage(b, 1.0)
    empty = b.series_cells * _core.cell_open_circuit_voltage(b, 0.0)
    if not (math.isfinite(voltage) and empty <= voltage <= full):
        raise ValueError(f"start voltage {voltage!r} V is outside the pack's resting range {empty:.3f}-{full:.3f} V "
                         f"({b.series_cells} cells)")
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if b.series_cells * _core.cell_open_circuit_voltage(b, mid) < voltage:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass
class MissionPlan:
    """What ``plan`` predicts for a mission. Energies count from the start (the set-up's take-off/landing overhead
    included), as the paper's "consumed energy" does. ``crossing`` (None when the reserve holds) says where the
    reserve was first crossed: time [s], travelled distance [m], the progress s along the path [m], the lap (closed
    path), the position [m] and which limit (SOC or voltage)."""

    mission: str
    path: Path = field(repr=False)
    profile_kind: str
    profile: SpeedProfileParams = field(repr=False)
    flight: FlightResult = field(repr=False)
    optimum: Optional[EnergyProfile] = field(default=None, repr=False)
    setup: str = "paper"
    start_soc: float = 1.0
    start_voltage: float = 0.0
    min_soc: float = DEFAULT_MIN_SOC
    min_voltage: float = 0.0
    target_distance: Optional[float] = None
    wind: tuple = (0.0, 0.0, 0.0)
    time: float = 0.0
    distance: float = 0.0
    energy_wh: float = 0.0
    charge_mah: float = 0.0
    consumed_soc: float = 0.0
    final_soc: float = 0.0
    final_voltage: float = 0.0
    lowest_voltage: float = 0.0
    completed: bool = False
    fits: bool = False
    reserve_soc: float = 0.0
    reserve_mah: float = 0.0
    reserve_minutes: float = 0.0
    crossing: Optional[dict] = None
    verdict: str = ""
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data (non-finite numbers as None)."""
        d = {k: getattr(self, k) for k in ("mission", "profile_kind", "setup", "start_soc", "start_voltage", "min_soc",
                                           "min_voltage", "target_distance", "time", "distance", "energy_wh",
                                           "charge_mah", "consumed_soc", "final_soc", "final_voltage",
                                           "lowest_voltage", "completed", "fits", "reserve_soc", "reserve_mah",
                                           "reserve_minutes", "crossing", "verdict", "notes")}
        d["wind"] = list(self.wind)
        d["path"] = {"length": self.path.length, "closed": self.path.closed, "points": self.path.size,
                     "stops": len(self.path.stops)}
        d["flight"] = {k: v for k, v in self.flight.metrics.items() if k not in ("wall_time_s", "real_time_factor")}
        if isinstance(self.optimum, energy.ClosedLoopProfile):
            o = self.optimum
            d["closed_loop_check"] = {"returned": o.kind, "knobs": o.knobs, "energy_wh": o.energy_wh,
                                      "rmse": o.rmse, "eq22_energy_wh": o.eq22_energy_wh, "eq22_rmse": o.eq22_rmse,
                                      "saving_percent": o.saving_percent, "flights": o.flights,
                                      "wall_time_s": o.wall_time_s, "distance": o.flight.get("distance"),
                                      "summary": o.summary()}
        if self.optimum is not None:
            o = self.optimum
            d["optimiser"] = {"time": o.time, "length": o.length, "electrical_energy_wh": o.electrical_energy,
                              "battery_energy_wh": o.battery_energy, "charge_mah": o.charge,
                              "lateral_limit": o.lateral_limit, "tilt_limit": o.tilt_limit, "levels": o.levels}
        return _json_safe(d)


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return _json_safe(x.item())
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def vehicle_spec(spec: str):
    """(VehicleParams, PowerParams) of a vehicle spec: a preset and FIELD=VALUE items (the core's one parser,
    ``quadpath.vehicle_from_spec`` / ``power_from_spec``), or ``@FILE``, a spec file (one item per line, ``#``
    comments: what ``quadpath-fit --out`` writes), read bounded. ValueError naming the problem."""
    if spec.startswith("@"):
        from ..errors import LimitExceeded, UnreadableLogError
        from ..io.files import read_limited

        try:
            text = read_limited(spec[1:], 64 * 1024, "vehicle spec file").decode("utf-8", "replace")
        except (UnreadableLogError, LimitExceeded) as e:
            raise ValueError(f"{spec!r}: {e}") from None
        spec = _core.spec_from_text(text)
    return _core.vehicle_from_spec(spec), _core.power_from_spec(spec)


def _mission_path(mission, spacing: Optional[float], closed: Optional[bool]) -> tuple[Path, str]:
    if isinstance(mission, Path):
        return mission, "<Path>"
    try:
        return paths.from_spec(str(mission), spacing=spacing, closed=closed), str(mission)
    except (ValueError, OSError) as e:
        raise PlanError(f"mission {mission!r}: {e}") from None


def _profile(kind, path: Path, vcfg, *, vmax, speed, ksc, kc, energy_fields, setup=None, distance=None,
             simulate_kw=None) -> tuple[str, SpeedProfileParams, Optional[EnergyProfile]]:
    if isinstance(kind, energy.ClosedLoopProfile):
        return "optimal", kind, kind
    if isinstance(kind, SpeedProfileParams):
        return {SpeedMode.Constant: "constant", SpeedMode.Curvature: "eq22"}.get(kind.mode, "table"), kind, None
    if isinstance(kind, EnergyProfile):
        return "optimal", kind.table(), kind
    if kind == "eq22":
        p = SpeedProfileParams(mode=SpeedMode.Curvature)
        if vmax is not None:
            p.vmax = float(vmax)
        if ksc is not None:
            p.ksc = float(ksc)
        if kc is not None:
            p.kc = float(kc)
        p.validate()
        return "eq22", p, None
    if kind == "constant":
        v = speed if speed is not None else (vmax if vmax is not None else SpeedProfileParams().vmax)
        p = SpeedProfileParams.constant(float(v))
        p.validate()
        return "constant", p, None
    if kind == "optimal":
        # The programme's candidates and eq. (22) (the same V_max, k_sc, k_c) flown in closed loop on this set-up
        # and vehicle (wind included): the least energy at no higher RMSE (energy.optimal_profile).
        fields = dict(energy_fields)
        if vmax is not None:
            fields["vmax"] = float(vmax)
        check = None if distance is None else min(float(distance), max(CHECK_DISTANCE_MAX, path.length))
        opt = energy.optimal_profile(path, setup, vehicle=vcfg, ksc=ksc, kc=kc, distance=check,
                                     simulate_kw=simulate_kw, **fields)
        return "optimal", opt, opt
    try:
        return "table", energy.read_speed_table(kind), None
    except QuadpathError as e:
        raise PlanError(f"profile {kind!r}: not one of {', '.join(PROFILES)}, and not a readable speed table: {e}") \
            from None


def _crossing(flight: FlightResult, path: Path, min_soc: float, min_voltage: float) -> Optional[dict]:
    rec = flight.record
    soc = rec["soc"].to_numpy()
    volt = rec["voltage_v"].to_numpy()
    low = (soc < min_soc) | (volt < min_voltage)
    if not low.any():
        return None
    i = int(np.argmax(low))
    row = rec.iloc[i]
    travelled = float(row["travelled"])
    lap = int(travelled // path.length) + 1 if path.closed else None
    return {"time": float(row["time"]), "travelled": travelled, "s": float(row["progress"]), "lap": lap,
            "position": [float(row["x"]), float(row["y"]), float(row["z"])],
            "limit": "soc" if soc[i] < min_soc else "voltage", "soc": float(soc[i]), "voltage": float(volt[i])}


def plan(mission: Union[str, Path], *, profile: Union[str, SpeedProfileParams, EnergyProfile] = "optimal",
         setup: Union[str, Any] = "paper", vehicle=None, battery=None, power=None,
         start_soc: Optional[float] = None, start_voltage: Optional[float] = None,
         min_soc: float = DEFAULT_MIN_SOC, min_voltage: Optional[float] = None,
         wind: Optional[Sequence[float]] = None, distance: Optional[float] = None, laps: Optional[float] = None,
         vmax: Optional[float] = None, speed: Optional[float] = None, ksc: Optional[float] = None,
         kc: Optional[float] = None, max_acceleration: Optional[float] = None,
         max_lateral_acceleration: Optional[float] = None, time_weight: Optional[float] = None,
         spacing: Optional[float] = None, closed: Optional[bool] = None, max_duration: float = 7200.0,
         **simulate_kw) -> MissionPlan:
    """Predicts a mission in closed loop and says whether it fits in the battery with the reserve.

    mission: a path spec, a CSV / ``.plan`` waypoint file (``quadpath.paths.from_spec``) or a Path. A closed path is
    flown ``laps`` times (default 1) or for ``distance`` [m]; an open one to its end (or ``distance``).
    profile: ``"optimal"`` (``quadpath.energy.optimal_profile``: the programme of energy_profile.hpp, V_max ``vmax``,
    its knobs ``max_acceleration``, ``max_lateral_acceleration``, ``time_weight`` searched in closed loop where not
    given, against eq. (22) at the same V_max and ``ksc`` / ``kc`` (default the paper's 2, 0.8) on this set-up and
    vehicle over the mission's first CHECK_DISTANCE_MAX m: eq. (22) itself when nothing uses less energy at no
    higher RMSE; a note says which was returned and by how much it wins), ``"eq22"`` (``vmax``, ``ksc``, ``kc``;
    the C++ defaults otherwise),
    ``"constant"`` (``speed``, else ``vmax``), a speed-table file, a SpeedProfileParams or an EnergyProfile.
    setup: ``"paper"`` (default: the paper's AR.Drone set-up, take-off/landing overhead and aged pack included),
    ``"default"`` or a SimulationSetup; ``vehicle`` / ``battery`` / ``power`` replace its parts (preset names,
    params objects or dicts, as in ``quadpath.simulate``; a vehicle preset name brings the power preset of the same
    name when there is one, so a new airframe's presets plug in by name). The pack starts at ``start_soc`` [0-1], or at the SOC
    whose resting voltage is ``start_voltage`` [V], else its own initial_soc. The reserve: ``min_soc`` [0-1]
    (default 0.2 [E]) and ``min_voltage`` under load [V] (default the pack's cut-off, N_s x cutoff_cell_voltage).
    wind: constant wind [vx, vy(, vz)] world ENU [m/s] (where the air goes), an estimate-labelled disturbance.
    Other keywords go to ``quadpath.simulate``. Raises PlanError (a ValueError) for bad input."""
    path, name = _mission_path(mission, spacing, closed)
    if isinstance(vehicle, str) and (vehicle.startswith("@") or "=" in vehicle):
        # A vehicle spec (FIELD=VALUE items over a preset) or a spec file (quadpath-fit --out): its VehicleParams,
        # and its PowerParams unless power is given.
        try:
            vehicle, spec_power = vehicle_spec(vehicle)
        except ValueError as e:
            raise PlanError(f"vehicle: {e}") from None
        if power is None:
            power = spec_power
    if isinstance(vehicle, str) and power is None:
        try:  # the power model follows the airframe: a vehicle preset's own power preset when there is one
            _core.power_preset(vehicle)
            power = vehicle
        except ValueError:
            pass
    try:
        chosen = make_setup(setup)
    except ValueError as e:
        raise PlanError(str(e)) from None
    setup_name = setup if isinstance(setup, str) else "custom"
    try:
        if isinstance(setup, str) and setup == "default" and vehicle is None:
            vcfg = make_vehicle_config("ardrone2", battery, power)
        else:
            vcfg = make_vehicle_config(vehicle, battery, power, base=chosen.vehicle)
    except ValueError as e:
        raise PlanError(f"vehicle/battery/power: {e}") from None
    b = vcfg.battery
    if start_soc is not None and start_voltage is not None:
        raise PlanError("give start_soc or start_voltage, not both")
    try:
        if start_voltage is not None:
            soc0 = soc_from_voltage(b, float(start_voltage))
        else:
            soc0 = float(b.initial_soc if start_soc is None else start_soc)
        if not (0.0 <= soc0 <= 1.0):
            raise ValueError(f"start SOC must be in [0, 1], got {soc0!r}")
    except ValueError as e:
        raise PlanError(str(e)) from None
    b.initial_soc = soc0
    vcfg.battery = b
    if not (0.0 <= min_soc < 1.0):
        raise PlanError(f"min_soc must be in [0, 1), got {min_soc!r}")
    v_floor = b.series_cells * b.cutoff_cell_voltage if min_voltage is None else float(min_voltage)
    wind_v = (0.0, 0.0, 0.0)
    notes: list[str] = []
    if wind is not None:
        w = [float(x) for x in wind]
        if len(w) not in (2, 3) or not all(math.isfinite(x) for x in w):
            raise PlanError(f"wind: expected vx,vy[,vz] [m/s], got {wind!r}")
        wind_v = tuple(w + [0.0] * (3 - len(w)))
        veh = vcfg.vehicle
        veh.wind_world = np.array(wind_v)
        vcfg.vehicle = veh
        notes.append(f"wind {wind_v[0]:g},{wind_v[1]:g},{wind_v[2]:g} m/s: a constant disturbance in the simulator "
                     "[E]; the optimiser plans in still air")
    energy_fields = dict(max_acceleration=max_acceleration, max_lateral_acceleration=max_lateral_acceleration,
                         time_weight=time_weight, initial_soc=soc0)
    if distance is not None and laps is not None:
        raise PlanError("give distance or laps, not both")
    if distance is None:
        if path.closed:
            distance = (1.0 if laps is None else float(laps)) * path.length
        elif laps is not None:
            raise PlanError("laps: the mission is an open path (flown once, to its end)")
    if distance is not None and not (math.isfinite(distance) and distance > 0.0):
        raise PlanError(f"distance must be > 0 [m], got {distance!r}")
    try:
        kind, prof, opt = _profile(profile, path, vcfg, vmax=vmax, speed=speed, ksc=ksc, kc=kc,
                                   energy_fields=energy_fields, setup=chosen, distance=distance,
                                   simulate_kw=dict(simulate_kw, stop_when_battery_empty=True))
    except ValueError as e:
        raise PlanError(f"profile: {e}") from None
    slowest = SpeedProfile(path, prof).table.min()
    horizon = (distance if distance is not None else path.length) / max(slowest, 0.05)
    duration = min(max_duration, 3.0 * horizon + 120.0)
    try:
        flight = simulate(path, prof, setup=chosen, vehicle=vcfg, distance=distance, duration=duration,
                          stop_when_battery_empty=True, **simulate_kw)
    except ValueError as e:
        raise PlanError(f"simulation: {e}") from None
    m = flight.metrics
    rec = flight.record
    plan_ = MissionPlan(mission=name, path=path, profile_kind=kind, profile=prof, flight=flight, optimum=opt,
                        setup=setup_name, start_soc=soc0,
                        start_voltage=b.series_cells * _core.cell_open_circuit_voltage(b, soc0),
                        min_soc=float(min_soc), min_voltage=v_floor, target_distance=distance, wind=wind_v,
                        notes=notes)
    plan_.time = m["time"]
    plan_.distance = m["distance"]
    plan_.energy_wh = m["consumed_energy_wh"]
    plan_.charge_mah = m["consumed_charge_mah"]
    plan_.consumed_soc = m["consumed_soc_percent"] / 100.0
    plan_.final_soc = m["final_soc_percent"] / 100.0
    plan_.final_voltage = float(rec["voltage_v"].iloc[-1]) if len(rec) else plan_.start_voltage
    plan_.lowest_voltage = float(rec["voltage_v"].min()) if len(rec) else plan_.start_voltage
    stop = m["stop_reason"]
    plan_.completed = stop in ("Distance", "EndOfPath") or (distance is None and path.closed and stop == "Duration")
    plan_.crossing = _crossing(flight, path, plan_.min_soc, v_floor)
    capacity_mah = 1000.0 * b.capacity
    plan_.reserve_soc = plan_.final_soc - plan_.min_soc
    plan_.reserve_mah = plan_.reserve_soc * capacity_mah
    mean_current = plan_.charge_mah / max(plan_.time, 1e-9) * 60.0  # mAh per minute
    plan_.reserve_minutes = plan_.reserve_mah / mean_current if mean_current > 0 else math.inf
    plan_.fits = plan_.completed and plan_.crossing is None
    plan_.verdict = _verdict(plan_, stop)
    if isinstance(opt, energy.ClosedLoopProfile):
        plan_.notes.append("closed-loop check: " + opt.summary() + f" (over {_check_label(opt, path)})")
    if kind == "optimal" and opt is not None:
        plan_.notes.append(f"optimiser (still air, steady models): {opt.time:.1f} s, {opt.battery_energy:.2f} Wh "
                           f"from the cells, {opt.charge:.0f} mAh for one pass of {opt.length:.1f} m"
                           + (" (eq. (22)'s profile evaluated)" if getattr(opt, "kind", "") == "eq22" else ""))
    if chosen.simulation.hover_overhead > 0.0:
        plan_.notes.append(f"includes {chosen.simulation.hover_overhead:g} s of hover for take-off and landing (the "
                           "set-up's overhead, drawn before the flight)")
    return plan_


def _check_label(opt, path: Path) -> str:
    d = opt.flight.get("distance")
    return f"{d:.1f} m" if d is not None else f"the path to its end, {path.length:.1f} m"


def _verdict(p: MissionPlan, stop: str) -> str:
    soc_pct = 100.0 * p.reserve_soc
    want = f"{100 * p.min_soc:g} % SOC and {p.min_voltage:.2f} V"
    if p.fits:
        return (f"FITS: lands with {100 * p.final_soc:.1f} % SOC ({p.final_voltage:.2f} V), {soc_pct:.1f} % "
                f"({p.reserve_mah:.0f} mAh, ~{p.reserve_minutes:.1f} min at this flight's mean draw) above the reserve "
                f"of {want}")
    where = ""
    if p.crossing is not None:
        c = p.crossing
        total = p.target_distance if p.target_distance is not None else p.path.length
        lap = f", lap {c['lap']}" if c["lap"] is not None else ""
        where = (f"the reserve ({c['limit']}) is crossed at {c['time']:.1f} s, {c['travelled']:.1f} m flown of "
                 f"{total:.1f} m ({100 * c['travelled'] / total:.0f} %), s = {c['s']:.1f} m along the path{lap}, at "
                 f"({c['position'][0]:.1f}, {c['position'][1]:.1f}, {c['position'][2]:.1f}) m")
    if not p.completed:
        if stop in ("BatteryEmpty", "BatteryOverload"):
            total = p.target_distance if p.target_distance is not None else p.path.length
            left = max(total - p.distance, 0.0)
            per_m = p.charge_mah / max(p.distance, 1e-9)
            short = left * per_m + p.min_soc * 1000.0 * p.flight.vehicle.battery.capacity
            return (f"DOES NOT FIT: the battery is empty ({stop}) after {p.distance:.1f} m of {total:.1f} m; "
                    + (where + "; " if where else "") +
                    f"short by ~{short:.0f} mAh (the {left:.0f} m left at this flight's {per_m:.2f} mAh/m, plus the "
                    "reserve)")
        return (f"CANNOT BE FLOWN: the flight stopped ({stop}) after {p.distance:.1f} m" +
                ("; " + where if where else ""))
    return (f"DOES NOT FIT: lands with {100 * p.final_soc:.1f} % SOC ({p.final_voltage:.2f} V, lowest "
            f"{p.lowest_voltage:.2f} V under load), short by {-soc_pct:.1f} % SOC ({-p.reserve_mah:.0f} mAh) of the "
            f"reserve of {want}; {where}")


def format_plan(p: MissionPlan, fmt: str = "table") -> str:
    """The plan as text (``table``) or markdown."""
    rows = [("mission", f"{p.mission} ({'closed' if p.path.closed else 'open'}, {p.path.length:.1f} m, "
                        f"{len(p.path.stops)} stops)"),
            ("set-up", p.setup),
            ("profile", p.profile_kind + _profile_summary(p)),
            ("start", f"{100 * p.start_soc:.1f} % SOC, {p.start_voltage:.2f} V at rest"),
            ("reserve", f"{100 * p.min_soc:g} % SOC, {p.min_voltage:.2f} V under load"),
            ("wind", f"{p.wind[0]:g}, {p.wind[1]:g}, {p.wind[2]:g} m/s" + (" [E]" if any(p.wind) else "")),
            ("time", f"{p.time:.1f} s ({p.time / 60:.1f} min)"),
            ("distance", f"{p.distance:.1f} m" + (f" of {p.target_distance:.1f} m" if p.target_distance else "")),
            ("energy", f"{p.energy_wh:.2f} Wh, {p.charge_mah:.0f} mAh, {100 * p.consumed_soc:.1f} % SOC"),
            ("final", f"{100 * p.final_soc:.1f} % SOC, {p.final_voltage:.2f} V (lowest {p.lowest_voltage:.2f} V)"),
            ("RMSE", f"{p.flight.metrics['rmse']:.3f} m"),
            ("stop", p.flight.metrics["stop_reason"])]
    if fmt == "markdown":
        out = ["| quantity | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows]
        out += ["", f"**{p.verdict}**"] + [f"- {n}" for n in p.notes]
        return "\n".join(out)
    width = max(len(k) for k, _ in rows)
    out = [f"{k:>{width}}  {v}" for k, v in rows] + ["", p.verdict] + [f"  note: {n}" for n in p.notes]
    return "\n".join(out)


def _profile_summary(p: MissionPlan) -> str:
    prof = p.profile
    if prof.mode == SpeedMode.Curvature:
        return f" (eq. (22): V_max {prof.vmax:g} m/s, k_sc {prof.ksc:g}, k_c {prof.kc:g})"
    if prof.mode == SpeedMode.Constant:
        return f" ({prof.vmax:g} m/s)"
    v = np.asarray(prof.table_speed)
    knots = f"V_d {v.min():.2f}-{v.max():.2f} m/s over {len(v)} knots"
    if isinstance(prof, energy.ClosedLoopProfile):
        if prof.kind == "optimal":
            return f" (the programme's, {prof.saving_percent:.2f} % less energy than eq. (22) in closed loop; {knots})"
        return f" (returned eq. (22): nothing used less energy at no higher RMSE in closed loop; {knots})"
    return f" ({knots})"


def _vector(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected vx,vy[,vz] [m/s], got {text!r}")
    return vals


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog="quadpath-plan",
        description="Will this mission fit in the battery? Flies it in closed-loop simulation and prints time, "
                    "distance, Wh, mAh, final SOC and voltage, the reserve and a verdict. Exit codes: 0 fits, "
                    "1 does not fit (or cannot be flown), 2 bad input.")
    parser.add_argument("mission", help="path spec, CSV or .plan waypoint file (see quadpath-node --help)")
    parser.add_argument("--profile", default="optimal",
                        help="optimal (default: the energy-optimal profile checked in closed loop against eq. "
                             "(22) at the same V_max, k_sc, k_c; eq. (22) itself when nothing beats it), eq22, "
                             "constant, or a CSV s,v speed table")
    parser.add_argument("--setup", choices=["paper", "default"], default="paper",
                        help="simulation set-up (default: %(default)s)")
    parser.add_argument("--vehicle", default=None,
                        help="vehicle replacing the set-up's: a preset, a spec (preset,FIELD=VALUE,...) or @FILE "
                             "(a spec file, e.g. what quadpath-fit --out writes; its power-model fields too)")
    parser.add_argument("--battery", default=None, help="battery preset replacing the set-up's")
    parser.add_argument("--power", default=None, help="power preset replacing the set-up's")
    start = parser.add_mutually_exclusive_group()
    start.add_argument("--start-soc", type=float, default=None, help="start SOC [%%] (default: the pack's, full)")
    start.add_argument("--start-voltage", type=float, default=None, help="resting pack voltage at take-off [V]")
    parser.add_argument("--min-soc", type=float, default=100 * DEFAULT_MIN_SOC,
                        help="reserve: land with at least this SOC [%%] (default %(default)g)")
    parser.add_argument("--min-voltage", type=float, default=None,
                        help="reserve: never below this pack voltage under load [V] (default: the cut-off)")
    parser.add_argument("--wind", type=_vector, default=None, help="constant wind vx,vy[,vz] [m/s] world ENU [E]")
    how_far = parser.add_mutually_exclusive_group()
    how_far.add_argument("--distance", type=float, default=None, help="fly this far [m] (closed path: laps)")
    how_far.add_argument("--laps", type=float, default=None, help="closed path: laps (default 1)")
    parser.add_argument("--vmax", type=float, default=None, help="V_max [m/s] (optimal, eq22; constant speed)")
    parser.add_argument("--speed", type=float, default=None, help="constant speed [m/s]")
    parser.add_argument("--ksc", type=float, default=None, help="k_sc of eq. (22)")
    parser.add_argument("--kc", type=float, default=None, help="k_c of eq. (22) [m]")
    parser.add_argument("--max-acceleration", type=float, default=None, help="optimal: |dV/dt| bound [m/s^2]")
    parser.add_argument("--max-lateral-acceleration", type=float, default=None,
                        help="optimal: v^2 kappa bound [m/s^2] (default: the tilt limit)")
    parser.add_argument("--time-weight", type=float, default=None, help="optimal: lambda of energy + lambda time [W]")
    parser.add_argument("--spacing", type=float, default=None, help="path spacing [m] (default 0.05)")
    parser.add_argument("--write-profile", default=None, metavar="FILE",
                        help="write the profile flown as CSV s,v (quadpath-node --speed-table FILE)")
    parser.add_argument("--force", action="store_true", help="replace an existing --write-profile file")
    parser.add_argument("--format", choices=["table", "markdown", "json"], default="table")
    parser.add_argument("--report", default=None, metavar="FILE.html",
                        help="write the planned flight's interactive HTML report (trajectory, speed, battery); "
                             "never over an existing file")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    if args.report:
        from ..io.files import check_new_output

        try:
            check_new_output(args.report)  # fail now, not after the simulation
        except FileExistsError as e:
            print(f"quadpath-plan: --report {e}", file=sys.stderr)
            return 2
    try:
        p = plan(args.mission, profile=args.profile, setup=args.setup, vehicle=args.vehicle, battery=args.battery,
                 power=args.power,
                 start_soc=None if args.start_soc is None else args.start_soc / 100.0,
                 start_voltage=args.start_voltage, min_soc=args.min_soc / 100.0, min_voltage=args.min_voltage,
                 wind=args.wind, distance=args.distance, laps=args.laps, vmax=args.vmax, speed=args.speed,
                 ksc=args.ksc, kc=args.kc, max_acceleration=args.max_acceleration,
                 max_lateral_acceleration=args.max_lateral_acceleration, time_weight=args.time_weight,
                 spacing=args.spacing)
        written = None
        if args.write_profile:
            prof = p.profile
            if prof.mode != SpeedMode.Table:  # eq. (22) or constant: its V_d at the path's points
                prof = energy.speed_table(p.path.arc_length, SpeedProfile(p.path, prof).table)
            written = energy.write_speed_table(
                args.write_profile, prof, overwrite=args.force,
                comments=[f"quadpath-plan {p.mission}: profile {p.profile_kind}, set-up {p.setup}",
                          "columns: s = arc length along the path [m], v = V_d [m/s]; "
                          "fly it with quadpath-node --path <the same mission> --speed-table <this file>"])
    except (QuadpathError, ValueError) as e:
        print(f"quadpath-plan: {e}", file=sys.stderr)
        return 2
    if args.report:
        from ..report import plan_report

        try:
            print(f"wrote {plan_report(p).write(args.report)}", file=sys.stderr)
        except OSError as e:
            print(f"quadpath-plan: --report: {e}", file=sys.stderr)
            return 2
    if args.format == "json":
        d = p.to_dict()
        d["profile_file"] = written
        print(json.dumps(d, indent=2))
    else:
        print(format_plan(p, "markdown" if args.format == "markdown" else "table"))
        if written:
            print(("" if args.format == "table" else "\n") + f"wrote {written}")
    return 0 if p.fits else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
