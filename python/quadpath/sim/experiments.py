"""The paper's experiments (Gandolfo et al. 2017, Tables I-IV) reproduced in simulation.

``quadpath-experiments table1|table2|table3|table4|all|table5 [--out DIR] [--quick] [--format text|json|markdown]``
prints each simulated row beside the paper's own numbers (models.md section 1) with the ratio simulated / paper,
and writes PNG figures named after the paper's Figs. 5-8. The flights use the paper's set-up
(``quadpath.simulation_setup("paper")``, defined once in C++, simulation_setup.hpp): the AR.Drone as the paper's
group identified it (Santana et al., ICUAS 2014), fed back and measured on the position dead-reckoned from
navdata-like body velocities as in Section V (the true error is printed beside it), a 30 Hz loop over a delayed
link, a start off the path, the take-off/landing overhead and an aged pack. What the paper does not publish is
an estimate, labelled in the output; the estimates that set the magnitudes were chosen once for all four tables
by ``calibration/calibrate_paper.py``. Every energy figure comes from the battery model integrating the
simulated power draw; nothing is scaled per table.

Exit codes: 0 = ran and every trend of the paper was reproduced; 1 = ran, but at least one trend was not
reproduced (the output says which); 2 = bad command line, or a figure's name in ``--out`` already taken (a file or
a symlink: refused, never written over or through).

``--dask`` runs the equal-RMSE scans on a Dask cluster. A Dask cluster runs code as the cluster decides: use only
your own cluster (quadpath.parallel.dask_client says what local, tcp:// and tls:// trust).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import json
import math
import os
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional, Sequence

from .. import paths
from ..parallel import add_dask_arguments, dask_argument_error
from .results import TableResult
from .simulation import FlightResult, make_setup, simulate

__all__ = ["PAPER", "RATIO_GOAL", "ExperimentSetup", "TableResult", "table1", "table2", "table3", "table4", "table5",
           "equal_rmse_speed", "ratio_summary", "format_table", "format_markdown", "to_json", "main"]

# The paper's numbers, models.md section 1 (Tables I-IV). Energy = consumed SOC [%].
PAPER: dict[str, Any] = {
    "table1": [  # first experiment; the repeat gave 51 / 32 / 21 % at 1.4 / 2.7 / 3.62 m/s
        {"speed": 1.38, "time": 360.0, "energy": 50.0},
        {"speed": 2.63, "time": 190.0, "energy": 30.0},
        {"speed": 3.57, "time": 140.0, "energy": 22.0},
    ],
    "table2": {"constant": {"vd": 1.5, "rmse": 0.31, "td": 116.0, "energy": 13.0},
               "profile": {"vd": "f(Vmax=2, Gamma)", "rmse": 0.30, "td": 160.0, "energy": 13.5}},
    "table3": {"constant": [{"vd": 1.0, "rmse": 0.19, "td": 176.0, "energy": 33.5},
                            {"vd": 2.0, "rmse": 0.25, "td": 340.0, "energy": 34.5},
                            {"vd": 3.0, "rmse": 1.25, "td": None, "energy": None, "failed": True}],
               "profile": {"vd": "f(Vmax=3, Gamma)", "rmse": 0.26, "td": 382.0, "energy": 33.0}},
    "table4": {"constant": {"vd": 1.5, "rmse": 0.124, "td": 500.0, "energy": 81.0},
               "profile": {"vd": "f(Vmax=2, Gamma)", "rmse": 0.13, "td": 500.0, "energy": 56.0}},
}

#: The issue's goal: every simulated RMSE, TD and energy within this factor of the paper's (either way).
RATIO_GOAL = 1.5

#: The quantities compared with the paper, per table, and their units.
_COMPARED = {"table1": ("time", "energy"), "table2": ("rmse", "td", "energy"), "table3": ("rmse", "td", "energy"),
             "table4": ("rmse", "energy")}
_UNITS = {"rmse": "m", "td": "m", "energy": "%", "time": "s"}


@dataclass
class ExperimentSetup:
    """How the paper's flights are simulated: a simulation set-up (``setup``, default ``"paper"``, see
    ``quadpath.simulation_setup``) and the experiments' own choices. Left at None, ``controller_rate`` [Hz],
    ``command_delay`` [s] and ``max_tracking_error`` [m] take the set-up's values (read from C++ when the object
    is made); given, they override them for every flight. ``vehicle`` (a preset name, e.g. "ardrone2" or
    "ardrone2_tum") replaces the set-up's vehicle model; None keeps it (the paper set-up's identified AR.Drone)."""

    setup: Any = "paper"  # a name in quadpath.sim.SETUPS or a SimulationSetup
    vehicle: Optional[str] = None
    controller_rate: Optional[float] = None
    command_delay: Optional[float] = None
    max_tracking_error: Optional[float] = None
    vmax_ellipse: float = 2.0        # models.md section 1 (the text of Section VI-A)
    vmax_hyperellipse: float = 3.0   # models.md section 1
    # < 1: a scaled-down experiment (quick runs, tests): every duration, distance and the start offset shrink by
    # this factor, so the start transient keeps its weight in the RMSE; not compared with the paper's figures.
    time_scale: float = 1.0
    # Where the equal-RMSE searches fly their scans (quadpath.sweep): None = serially here, or a
    # concurrent.futures.Executor / distributed.Client (quadpath-experiments --jobs / --dask).
    executor: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        base = make_setup(self.setup).simulation
        for name in ("controller_rate", "command_delay", "max_tracking_error"):
            if getattr(self, name) is None:
                setattr(self, name, float(getattr(base, name)))
        self._start_offset = float(base.start_offset)

    def fly(self, path, profile, **kw) -> FlightResult:
        return simulate(path, profile, **self.options(**kw))

    def options(self, **kw) -> dict[str, Any]:
        """The simulate() keywords of fly(), with ``kw`` on top."""
        options = dict(setup=self.setup, vehicle=self.vehicle, controller_rate=self.controller_rate,
                       command_delay=self.command_delay, max_tracking_error=self.max_tracking_error,
                       start_offset=self._start_offset * self.time_scale)
        options.update(kw)
        return options

    def rmse_scan(self, path, **kw) -> Callable[[list[float]], list[float]]:
        """For equal_rmse_speed(scan_many=...): the RMSE of a constant-speed flight at each speed (inf for a failed
        flight), flown as one quadpath.sweep on this set-up's executor; the same flights as fly(path, v, **kw)."""
        from .sweep import sweep

        def many(speeds: list[float]) -> list[float]:
            frame = sweep([{"profile": float(v)} for v in speeds], path, executor=self.executor,
                          **{k: v for k, v in self.options(**kw).items() if v is not None})
            bad = frame["error"].notna()
            if bad.any():
                raise ValueError(f"equal-RMSE scan: {frame.loc[bad, 'error'].iloc[0]}")
            return [math.inf if f else float(e) for f, e in zip(frame["failed"], frame["rmse"])]

        return many

    def describe(self) -> list[str]:
        """The set-up's figures, each with where it comes from ([S] sourced, [E] estimate, [C] estimate chosen
        once for all four tables by calibration/calibrate_paper.py)."""
        s = make_setup(self.setup)
        v, c = s.vehicle, s.simulation
        nav = v.navdata
        model = (self.vehicle or v.vehicle.model.name)
        out = [f"vehicle: {model} (Identified = Santana et al. ICUAS 2014, the paper's group, models.md section 2 [S]);"
               f" tilt clamp {v.adaptation.max_tilt:g} rad (the low end of the SDK defaults, 0.21-0.25 rad, models.md section 2 [E]);"
               f" PID adaptation kp {v.adaptation.x.kp:g}, ki {v.adaptation.x.ki:g}, kd {v.adaptation.x.kd:g} [E]",
               f"loop: controller {self.controller_rate:g} Hz [E], command delay {self.command_delay:g} s and navdata"
               f" latency {nav.latency:g} s (tum_ardrone's 100 ms control / 40 ms navdata delays [S])",
               f"measurement: {c.pose_feedback.name} pose fed back and measured (Section V); navdata {nav.rate:g} Hz"
               f" (cvdrone [S]), {1000 * nav.velocity_resolution:g} mm/s steps [S], noise {nav.velocity_noise_std:g} m/s,"
               f" bias {nav.velocity_bias_std:g} m/s, scale {100 * nav.velocity_scale_std:g} %, yaw drift"
               f" {math.degrees(nav.yaw_drift_std) * 60:g} deg/min (1-sigma per flight, seed {nav.seed}) [E]"]
        if c.start_offset or c.hover_overhead or v.battery.capacity != 1.05:
            out.append(f"start {c.start_offset:g} m off the path [C]; take-off/landing overhead {c.hover_overhead:g} s of"
                       f" hover [C]; pack capacity {1000 * v.battery.capacity:.0f} of 1050 mAh (ageing) [C]")
        out.append(f"forced landing: distance to the path above {self.max_tracking_error:g} m once the path is reached"
                   " [E: the paper gives no threshold]")
        return out


def _ratio(sim: Optional[float], paper: Optional[float]) -> Optional[float]:
    if sim is None or paper is None or not math.isfinite(sim) or paper == 0:
        return None
    return sim / paper


def _row(label: str, r: FlightResult, paper: Optional[dict[str, Any]] = None, paper_label: str = "",
         info: bool = False, **extra) -> dict[str, Any]:
    m = r.metrics
    row = {"vd": label, "rmse": m["rmse"], "true_rmse": m["true_rmse"], "max_error": m["max_error"],
           "td": m["distance"], "time": m["time"], "mean_speed": m["mean_speed"],
           "energy": m["consumed_soc_percent"], "overhead": m["overhead_soc_percent"],
           "wh": m["consumed_energy_wh"], "mah": m["consumed_charge_mah"], "mean_power": m["mean_power_w"],
           "stop": m["stop_reason"], "failed": r.failed, "info": info, **extra}
    row["paper"] = dict(paper) if paper is not None else None
    row["paper_row"] = paper_label
    row["ratio"] = {}
    if paper is not None:
        for key in ("rmse", "td", "energy", "time", "mean_speed"):
            if key in paper and not (r.failed and key in ("td", "energy")):
                q = _ratio(row[key], paper[key])
                if q is not None:
                    row["ratio"][key] = q
    return row


def _rate_note(sim_rows: list[dict[str, Any]], paper_pairs: list[tuple[float, float]]) -> str:
    """Consumption rate [%/s] simulated vs the paper's (energy % / time s), overhead included on both sides."""
    sim = [r["energy"] / r["time"] for r in sim_rows if not r["failed"] and r["time"] > 0.0]
    paper = [e / t for e, t in paper_pairs]
    return (f"consumption rate (overhead included): simulated {min(sim):.3f}-{max(sim):.3f} %/s, paper"
            f" {min(paper):.3f}-{max(paper):.3f} %/s (the paper's rates differ between its tables: I 0.14-0.16,"
            " II 0.16-0.17, III 0.18-0.19, IV 0.22-0.24 %/s)")


def equal_rmse_speed(fly_constant: Callable[[float], FlightResult], target_rmse: float, lo: float, hi: float,
                     tol: float = 0.01, max_iter: int = 30, scan_points: int = 8,
                     scan: Optional[list] = None, speed_tol: float = 0.01,
                     scan_many: Optional[Callable[[list[float]], list[float]]] = None) -> tuple[float, FlightResult]:
    """The constant V_d whose flight has RMSE = target_rmse, searched in [lo, hi] [m/s]: what the paper did by
    hand for Table II. A failed flight counts as too fast. RMSE(V_d) need not be monotonic (a start transient
    flattens it, as the paper's own Tables II and IV imply), so the speeds are first scanned at ``scan_points``
    points and the *fastest* crossing is refined by bisection: the fastest constant speed as accurate as the
    target, the strongest rival of the profile. The bisection stops once the RMSE is within ``tol`` (relative) of
    the target *and* the bracket is narrower than ``speed_tol`` [m/s] (a flat RMSE curve needs both), or after
    ``max_iter`` steps. ``scan`` (a list) receives the (V_d, RMSE) pairs flown. ``scan_many`` (speeds -> RMSEs,
    inf when failed; e.g. ExperimentSetup.rmse_scan, a quadpath.sweep on an executor) flies the scan's
    independent flights at once; the chosen speed is then flown again here for its FlightResult (the same
    deterministic flight). Returns (V_d, flight)."""
    def rmse(v: float) -> tuple[float, FlightResult]:
        r = fly_constant(v)
        e = math.inf if r.failed else r.metrics["rmse"]
        if scan is not None:
            scan.append((v, e))
        return e, r

    grid = [lo + (hi - lo) * i / (scan_points - 1) for i in range(scan_points)] if scan_points >= 2 else [lo, hi]
    if scan_many is None:
        flown = [rmse(v) for v in grid]
        errors = [e for e, _ in flown]

        def flight(i: int) -> FlightResult:
            return flown[i][1]
    else:
        errors = list(scan_many(grid))
        if scan is not None:
            scan.extend(zip(grid, errors))

        def flight(i: int) -> FlightResult:
            return fly_constant(grid[i])
    below = [i for i, e in enumerate(errors) if e <= target_rmse]
    if not below:
        return lo, flight(0)
    i = max(below)
    if i == len(grid) - 1:
        return hi, flight(len(grid) - 1)
    a, b = grid[i], grid[i + 1]
    best = (a, flight(i))
    for _ in range(max_iter):
        mid = 0.5 * (a + b)
        e, r = rmse(mid)
        best = (mid, r)
        if e <= target_rmse:
            a = mid
        else:
            b = mid
        if (abs(e - target_rmse) <= tol * target_rmse and b - a < speed_tol) or b - a < 1e-3:
            break
    return best


def table1(setup: ExperimentSetup = ExperimentSetup(), speeds=(1.38, 2.63, 3.57), distance: float = 500.0) -> TableResult:
    """Table I: a 500 m straight path at three speeds. The paper flew it with the maker's app (no path
    controller, GPS recorded): here the same vehicle holds a constant V_d along a straight line, with no link
    delay, the true pose and no forced landing; the take-off/landing overhead and the pack are the set-up's."""
    d = distance * setup.time_scale
    line = paths.line(end=(d + 50.0, 0.0, 1.0))
    app = replace(setup, command_delay=0.0)
    rows, flights = [], {}
    paper = PAPER["table1"]
    for i, v in enumerate(speeds):
        r = app.fly(line, float(v), distance=d, duration=10.0 * d / v + 60.0, max_tracking_error=math.inf,
                    pose_feedback="Truth", start_offset=0.0)
        flights[f"{v:g}"] = r
        p = paper[i] if i < len(paper) and setup.time_scale == 1.0 else None
        ref = {"time": p["time"], "mean_speed": p["speed"], "energy": p["energy"]} if p else None
        rows.append(_row(f"{v:g}", r, ref, f"{p['speed']:g} m/s" if p else ""))
    e = [row["energy"] for row in rows]
    trends = [{
        "claim": "energy for the distance falls as speed rises (paper 50 / 30 / 22 %)",
        "ok": all(e[i] > e[i + 1] for i in range(len(e) - 1)),
        "sim": " / ".join(f"{x:.1f}" for x in e) + " %",
        "paper": " / ".join(f"{p['energy']:g}" for p in paper) + " %",
    }]
    if len(e) == 3:
        trends.append({"claim": "slowest / fastest energy ratio", "ok": e[0] / e[2] > 1.0,
                       "sim": f"{e[0] / e[2]:.2f}x", "paper": f"{50.0 / 22.0:.2f}x"})
    headline = (f"energy for {d:g} m: {' / '.join(f'{x:.1f}' for x in e)} % at "
                f"{' / '.join(f'{v:g}' for v in speeds)} m/s (paper 50 / 30 / 22 %)")
    notes = [f"distance {d:g} m" + (" (shortened: not compared with the paper)" if setup.time_scale != 1.0 else ""),
             "power stays near hover (~55 W) at these speeds, so the energy follows the time aloft plus the fixed"
             " take-off/landing overhead (models.md section 3)",
             _rate_note(rows, [(p["energy"], p["time"]) for p in paper])]
    return TableResult("table1", f"TABLE I - {d:g} m straight path", rows, paper, trends, flights, notes, headline)


def _ellipse_rows(setup: ExperimentSetup, paper: Optional[dict[str, Any]], v_eq: float, const: FlightResult,
                  paper_const: FlightResult, prof: FlightResult, prof3: FlightResult) -> list[dict[str, Any]]:
    """The rows of Tables II and IV: equal-RMSE constant, the paper's 1.5 m/s, the profile, and V_max = 3 (info);
    ``paper`` is the paper's table, or None for a shortened run."""
    pc = paper["constant"] if paper else None
    pp = paper["profile"] if paper else None
    return [_row(f"{v_eq:.2f} (equal RMSE)", const, pc, "1.5 (the paper's equal-RMSE speed)"),
            _row("1.5 (paper's)", paper_const, pc, "1.5"),
            _row(f"f(Vmax={setup.vmax_ellipse:g}, Gamma)", prof, pp, "f(Vmax=2, Gamma)"),
            _row("f(Vmax=3, Gamma) [Fig. 6]", prof3, pp, "f(Vmax=2, Gamma)", info=True)]


def table2(setup: ExperimentSetup = ExperimentSetup(), duration: float = 80.0) -> TableResult:
    """Table II: ellipse (a = 8, b = 4, z = 1 m) for a fixed time; the curvature profile (V_max = 2) against the
    constant V_d of equal RMSE, found automatically, and against the paper's 1.5 m/s. A row flies V_max = 3 too
    (info): Fig. 6's caption says V_max = 3 m/s for the ellipse, and the paper's 160 m in 80 s (2.0 m/s on
    average) is above what V_d <= 2 m/s allows."""
    t = duration * setup.time_scale
    full = setup.time_scale == 1.0
    path = paths.ellipse()
    p = PAPER["table2"]
    prof = setup.fly(path, None, vmax=setup.vmax_ellipse, duration=t)
    prof3 = setup.fly(path, None, vmax=3.0, duration=t)
    scan: list = []
    v_eq, const = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), prof.metrics["rmse"], 0.3,
                                   setup.vmax_ellipse, scan=scan, scan_many=setup.rmse_scan(path, duration=t))
    paper_const = setup.fly(path, 1.5, duration=t)
    rows = _ellipse_rows(setup, p if full else None, v_eq, const, paper_const, prof, prof3)
    gain = 100.0 * (prof.metrics["distance"] / const.metrics["distance"] - 1.0)
    gain15 = 100.0 * (prof.metrics["distance"] / paper_const.metrics["distance"] - 1.0)
    e_c, e_p = const.metrics["consumed_soc_percent"], prof.metrics["consumed_soc_percent"]
    trends = [{"claim": "at equal RMSE the profile covers more distance in the same time (paper +36 %)",
               "ok": gain > 0.0, "sim": f"{gain:+.1f} % (against {v_eq:.2f} m/s)", "paper": "+37.9 % (160 vs 116 m)"},
              {"claim": "... and against the paper's 1.5 m/s", "ok": gain15 > 0.0, "sim": f"{gain15:+.1f} %",
               "paper": "+37.9 %"},
              {"claim": "energy about the same at fixed time (paper 13 vs 13.5 %)",
               "ok": abs(e_p - e_c) < 0.1 * e_c, "sim": f"{e_c:.1f} vs {e_p:.1f} %", "paper": "13 vs 13.5 %"}]
    headline = (f"the profile covers {gain:+.1f} % distance against the equal-RMSE constant {v_eq:.2f} m/s and"
                f" {gain15:+.1f} % against the paper's 1.5 m/s (paper: +37.9 % against 1.5 m/s)")
    notes = [f"fixed time {t:g} s" + ("" if full else " (shortened: not compared with the paper)"),
             f"equal-RMSE constant speed: {v_eq:.3f} m/s, the fastest constant as accurate as the profile"
             f" (paper, by hand: 1.5 m/s); RMSE by V_d: " + ", ".join(f"{v:.2f}: {e:.3f}" for v, e in sorted(scan)[:12]),
             _rate_note(rows, [(13.0, 80.0), (13.5, 80.0)]),
             "the V_max = 3 row [Fig. 6] is information: the caption of Fig. 6 gives V_max = 3 m/s for the ellipse, the"
             " text V_max = 2 m/s; the trends use the text's"]
    return TableResult("table2", f"TABLE II - elliptical path and {t:g} s of navigation", rows, p, trends,
                       {"profile": prof, "constant": const, "paper_constant": paper_const, "profile_vmax3": prof3},
                       notes, headline, scan)


def table3(setup: ExperimentSetup = ExperimentSetup(), duration: float = 180.0, speeds=(1.0, 2.0, 3.0)) -> TableResult:
    """Table III: hyperellipse (a = b = 6 m, n = 4, z = 1.8 m) for a fixed time at constant 1, 2, 3 m/s and with
    the curvature profile (V_max = 3); plus the constant V_d of equal RMSE."""
    t = duration * setup.time_scale
    full = setup.time_scale == 1.0
    path = paths.hyperellipse()
    p = PAPER["table3"]
    paper_by_speed = {c["vd"]: c for c in p["constant"]}
    rows, flights = [], {}
    for v in speeds:
        r = setup.fly(path, float(v), duration=t)
        flights[f"{v:g}"] = r
        pc = paper_by_speed.get(float(v)) if full else None
        rows.append(_row(f"{v:g}", r, pc, f"{v:g}" if pc else ""))
    prof = setup.fly(path, None, vmax=setup.vmax_hyperellipse, duration=t)
    flights["profile"] = prof
    scan: list = []
    v_eq, const = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), prof.metrics["rmse"], 0.3,
                                   setup.vmax_hyperellipse, scan=scan, scan_many=setup.rmse_scan(path, duration=t))
    flights["equal_rmse"] = const
    p2 = paper_by_speed.get(2.0) if full else None
    rows.append(_row(f"{v_eq:.2f} (equal RMSE)", const, p2, "2 (the paper's equal-RMSE speed)"))
    rows.append(_row(f"f(Vmax={setup.vmax_hyperellipse:g}, Gamma)", prof, p["profile"] if full else None,
                     "f(Vmax=3, Gamma)"))
    gain = 100.0 * (prof.metrics["distance"] / const.metrics["distance"] - 1.0)
    two = flights.get("2")
    gain2 = 100.0 * (prof.metrics["distance"] / two.metrics["distance"] - 1.0) if two is not None else None
    fast = flights.get("3")
    trends = [{"claim": "at equal RMSE the profile covers more distance (paper +12.5 %)", "ok": gain > 0.0,
               "sim": f"{gain:+.1f} % (against {v_eq:.2f} m/s)", "paper": "+12.4 % (382 vs 340 m)"}]
    if gain2 is not None:
        trends.append({"claim": "... and against the paper's 2 m/s", "ok": gain2 > 0.0, "sim": f"{gain2:+.1f} %",
                       "paper": "+12.4 %"})
    limit = setup.max_tracking_error
    if fast is not None:
        trends.append({"claim": f"constant 3 m/s fails: distance to the path above the {limit:g} m forced-landing "
                                "limit (the limit is an estimate, not the paper's; this verdict depends on it)",
                       "ok": fast.metrics["stop_reason"] == "TrackingError",
                       "sim": f"{fast.metrics['stop_reason']} at {fast.metrics['time']:.1f} s, "
                              f"max error {fast.metrics['max_error']:.2f} m", "paper": "forced landing, RMSE 1.25 m"})
        free = setup.fly(path, 3.0, duration=t, max_tracking_error=math.inf)
        flights["3_unlimited"] = free
        fm = free.metrics
        trends.append({"claim": "3 m/s with no limit, the figures to set beside the paper's failed run",
                       "ok": True, "info": True,
                       "sim": f"RMSE {fm['rmse']:.2f} m (paper 1.25 m), max error {fm['max_error']:.2f} m, "
                              f"{fm['stop_reason']} after {fm['time']:.0f} s",
                       "paper": "RMSE 1.25 m, forced landing"})
        # The verdict "3 m/s fails, every other flight flies" holds for limits in [lo, hi): above the largest
        # distance to the path of the other flights once the check was armed (from their closest approach, with
        # the paper's set-up), below the largest one of the unlimited 3 m/s flight once armed.
        others = [r for k, r in flights.items() if k not in ("3", "3_unlimited")]
        lo = max(_max_error_after_reaching(r) for r in others)
        hi = _max_error_after_reaching(free)
        if lo < hi:
            window = (f"holds only for a limit in [{lo:.2f}, {hi:.2f}) m: at {hi:.2f} m or more (e.g. the paper's "
                      f"1.25 m, which is an RMSE, not a distance limit) 3 m/s would fly the whole {t:g} s here, "
                      f"below {lo:.2f} m another flight would fail too")
        else:
            window = (f"holds for no limit: 3 m/s never gets farther from the path ({hi:.2f} m) than another flight "
                      f"({lo:.2f} m)")
        trends.append({"claim": "the forced-landing verdict depends on the limit", "ok": True, "info": True,
                       "sim": f"limit {limit:g} m; the verdict {window}",
                       "paper": "no limit given (RMSE 1.25 m reported)", "limit_window": (lo, hi)})
    trends.append({"claim": "the profile does not fail", "ok": not prof.failed,
                   "sim": prof.metrics["stop_reason"], "paper": "382 m flown"})
    headline = (f"the profile covers {gain:+.1f} % distance against the equal-RMSE constant {v_eq:.2f} m/s"
                + (f" and {gain2:+.1f} % against the paper's 2 m/s" if gain2 is not None else "")
                + " (paper: +12.4 % against 2 m/s); constant 3 m/s "
                + (fast.metrics["stop_reason"] if fast is not None else "not flown"))
    notes = [f"fixed time {t:g} s" + ("" if full else " (shortened: not compared with the paper)"),
             f"forced landing = distance to the path (dead-reckoned, the paper's measure) above {limit:g} m once the"
             " path has been reached (an estimate; the paper reports RMSEs only)",
             f"equal-RMSE constant speed: {v_eq:.3f} m/s (paper compared with 2 m/s); RMSE by V_d: "
             + ", ".join(f"{v:.2f}: {e:.3f}" for v, e in sorted(scan)[:12]),
             _rate_note(rows, [(33.5, 180.0), (34.5, 180.0), (33.0, 180.0)])]
    return TableResult("table3", f"TABLE III - hyperelliptical path and {t:g} s of navigation", rows,
                       p, trends, flights, notes, headline, scan)


def _max_error_after_reaching(r: FlightResult) -> float:
    """Largest distance to the path (the pose fed back) once the forced-landing check was armed: from the start,
    or from the vehicle's closest approach to the path (SimulationConfig.error_check_after_reaching_path)."""
    return float(r.metrics["max_error_on_path"])


def table4(setup: ExperimentSetup = ExperimentSetup(), distance: float = 500.0,
           constant_speed: Optional[float] = None, rmse_duration: float = 80.0) -> TableResult:
    """Table IV: ellipse until a fixed travelled distance of 500 m; the curvature profile against the constant
    V_d of equal RMSE (Table II's speed, found again here unless given) and the paper's 1.5 m/s, both in the
    headline."""
    d = distance * setup.time_scale
    full = setup.time_scale == 1.0
    path = paths.ellipse()
    p = PAPER["table4"]
    scan: list = []
    if constant_speed is None:
        t = rmse_duration * setup.time_scale
        target = setup.fly(path, None, vmax=setup.vmax_ellipse, duration=t).metrics["rmse"]
        constant_speed, _ = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), target, 0.3,
                                             setup.vmax_ellipse, scan=scan,
                                             scan_many=setup.rmse_scan(path, duration=t))
    limit = 4.0 * d + 600.0  # generous time limit [s]
    prof = setup.fly(path, None, vmax=setup.vmax_ellipse, distance=d, duration=limit)
    prof3 = setup.fly(path, None, vmax=3.0, distance=d, duration=limit)
    const = setup.fly(path, float(constant_speed), distance=d, duration=limit)
    paper_const = setup.fly(path, 1.5, distance=d, duration=limit)
    rows = _ellipse_rows(setup, p if full else None, constant_speed, const, paper_const, prof, prof3)
    e_prof = prof.metrics["consumed_soc_percent"]
    saving = 100.0 * (1.0 - e_prof / const.metrics["consumed_soc_percent"])
    saving_15 = 100.0 * (1.0 - e_prof / paper_const.metrics["consumed_soc_percent"])
    trends = [{"claim": "at fixed distance the profile uses less energy than the equal-RMSE constant (paper 25 % less)",
               "ok": saving > 0.0, "sim": f"{saving:.1f} % less (against {constant_speed:.2f} m/s)",
               "paper": "25 % less (56 vs 81 %)"},
              {"claim": "... and than the paper's 1.5 m/s", "ok": saving_15 > 0.0, "sim": f"{saving_15:.1f} % less",
               "paper": "25 % less (56 vs 81 %)"}]
    headline = (f"the profile uses {saving:.1f} % less energy than the equal-RMSE constant {constant_speed:.2f} m/s"
                f" and {saving_15:.1f} % less than the paper's 1.5 m/s (paper: 25 % less than 1.5 m/s)")
    tp = [prof.metrics["time"], paper_const.metrics["time"]]
    notes = [f"distance {d:g} m" + ("" if full else " (shortened: not compared with the paper)"),
             f"energy ~ time aloft at near-constant power: the saving is the time saved (profile {tp[0]:.0f} s,"
             f" 1.5 m/s {tp[1]:.0f} s); the paper's 25 % needs the profile to fly ~2 m/s on average, as Table II's"
             " 160 m in 80 s does (see the V_max = 3 row [Fig. 6], information only)",
             _rate_note(rows, [(81.0, 500.0 / 1.45), (56.0, 500.0 / 2.0)]) +
             " [the paper's Table IV times inferred from Table II's mean speeds, 1.45 and 2.0 m/s]"]
    return TableResult("table4", f"TABLE IV - elliptical path and a fixed distance of {d:g} m", rows, p, trends,
                       {"profile": prof, "constant": const, "paper_constant": paper_const, "profile_vmax3": prof3},
                       notes, headline, scan)


# ---------------------------------------------------------------- beyond the paper: Table V

#: The waypoint mission of Table V: a real Crazyflie flight plan (shared/samples/crazyflie/planned, MANIFEST.md),
#: raised by MISSION_LIFT [m] so its lowest waypoint (z = -0.21 m in the lab's frame) is above the simulator's ground.
MISSION_FILE = "crazyflie/planned/Trajectories_4.csv"
MISSION_LIFT = 1.0

#: The (k_sc, k_c) grid searched for eq. (22) at its best, and the optimiser's bounds swept: the lateral bound a_lat
#: [m/s^2] and the pair (longitudinal bound [m/s^2], share of the tilt limit): how much of the vehicle the profile
#: may use, the tracking budget that trades RMSE for energy as (k_sc, k_c) do for eq. (22).
EQ22_GRID = {"ksc": (0.5, 1.0, 2.0, 3.0, 4.0), "kc": (0.2, 0.4, 0.8, 1.6, 3.2)}
A_LAT_SWEEP = (0.45, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0)
ACCEL_SWEEP = ((1.0, 0.7), (1.5, 0.85), (2.0, 1.0))


def _samples_dir() -> Optional[str]:
    """shared/samples beside the repository (or $QUADPATH_SAMPLES), if present."""
    env = os.environ.get("QUADPATH_SAMPLES")
    if env:
        return env if os.path.isdir(env) else None
    here = os.path.dirname(os.path.abspath(__file__))
    for up in range(2, 8):
        cand = os.path.normpath(os.path.join(here, *[".."] * up, "shared", "samples"))
        if os.path.isdir(cand):
            return cand
    cand = os.path.normpath(os.path.join(os.getcwd(), "..", "shared", "samples"))
    return cand if os.path.isdir(cand) else None


def mission_path(filename: Optional[str] = None):
    """Table V's waypoint mission: ``filename`` (a CSV or .plan) as it is, or the Crazyflie plan MISSION_FILE of
    shared/samples raised by MISSION_LIFT; None when no file is found."""
    if filename is not None:
        return paths.from_spec(filename)
    root = _samples_dir()
    if root is None or not os.path.isfile(os.path.join(root, MISSION_FILE)):
        return None
    w = paths.read_waypoints(os.path.join(root, MISSION_FILE))
    pts = [(float(x), float(y), float(z) + MISSION_LIFT) for x, y, z in w.xyz]
    return paths.polyline(pts)


def _energy_per(r: FlightResult) -> float:
    return r.metrics["consumed_soc_percent"]


def table5(setup: ExperimentSetup = ExperimentSetup(), distance: float = 500.0,
           times: Optional[dict[str, float]] = None, mission: Optional[str] = None,
           eq22_grid: Optional[dict] = None, a_lat_sweep: Sequence[float] = A_LAT_SWEEP,
           accel_sweep: Sequence[tuple[float, float]] = ACCEL_SWEEP) -> TableResult:
    """Table V (beyond the paper, its Section VII's next step): on the ellipse and the hyperellipse (energy for
    ``distance`` m, distance in 80 s / 180 s) and on a waypoint mission (energy to its end), three profiles at equal
    RMSE: the energy-optimal profile (energy_profile.hpp, its lateral bound a_lat swept), eq. (22) at its best
    ((k_sc, k_c) searched on a grid at the paper's V_max) and the fastest constant speed, each the least energy whose
    RMSE is no worse than eq. (22) with the paper's (k_sc, k_c) = (2, 0.8) on the same flight. Energies come from
    the battery model in closed loop, on the paper's set-up."""
    from .. import energy as qe

    grid = eq22_grid or EQ22_GRID
    times = times or {"ellipse": 80.0, "hyperellipse": 180.0}
    d = distance * setup.time_scale
    cases = [("ellipse", paths.ellipse(), setup.vmax_ellipse, times["ellipse"] * setup.time_scale),
             ("hyperellipse", paths.hyperellipse(), setup.vmax_hyperellipse, times["hyperellipse"] * setup.time_scale)]
    wp = mission_path(mission)
    if wp is not None:
        cases.append(("mission", wp, setup.vmax_ellipse, None))
    rows, flights, trends, scans = [], {}, [], {}
    notes = [f"equal RMSE: each profile's least-energy member whose RMSE is at most that of eq. (22) with the "
             f"paper's (k_sc, k_c) = (2, 0.8) on the same flight; eq. (22) searched over k_sc in {grid['ksc']}, "
             f"k_c in {grid['kc']}; the optimum over a_lat in {tuple(a_lat_sweep)} m/s^2 and (max_acceleration "
             f"[m/s^2], tilt_fraction) in {tuple(accel_sweep)}, its row named (a_lat, max_acceleration, "
             "tilt_fraction), a_lat then refined by bisection towards the target; the constant speed by a scan and "
             "bisection (equal_rmse_speed)",
             "the optimiser minimises the energy the cells give up (E I, I^2 R losses included) with steady models of "
             "the vehicle's power at the tilt each speed, acceleration and curvature needs; the table's energies "
             "are the closed-loop simulator's"]
    base = make_setup(setup.setup)
    for name, path, vmax, t_fixed in cases:
        fly_d = (lambda prof, **kw: setup.fly(path, prof, distance=d, duration=4.0 * d + 600.0, **kw)) \
            if path.closed else (lambda prof, **kw: setup.fly(path, prof, duration=10.0 * path.length + 300.0, **kw))
        ref = fly_d(_core_profile(vmax, 2.0, 0.8))
        target = ref.metrics["rmse"]
        scan = {"eq22": [], "optimal": [], "constant": []}
        best22 = (None, None, None)
        for ksc in grid["ksc"]:
            for kc in grid["kc"]:
                r = ref if (ksc, kc) == (2.0, 0.8) else fly_d(_core_profile(vmax, ksc, kc))
                scan["eq22"].append((ksc, kc, r.metrics["rmse"], _energy_per(r), r.failed))
                if not r.failed and r.metrics["rmse"] <= target and (best22[2] is None or
                                                                      _energy_per(r) < _energy_per(best22[2])):
                    best22 = (ksc, kc, r)
        best_opt = (None, None, None)
        for a_max, tilt in accel_sweep:
            for a_lat in a_lat_sweep:
                prof = qe.optimal_profile(path, setup=setup.setup, vehicle=setup.vehicle, vmax=vmax,
                                          max_lateral_acceleration=a_lat, max_acceleration=a_max, tilt_fraction=tilt,
                                          closed_loop=False)  # Table V sweeps the knobs and flies them itself
                r = fly_d(prof)
                scan["optimal"].append((a_lat, a_max, tilt, r.metrics["rmse"], _energy_per(r), r.failed))
                if not r.failed and r.metrics["rmse"] <= target and (best_opt[2] is None or
                                                                      _energy_per(r) < _energy_per(best_opt[2])):
                    best_opt = ((a_lat, a_max, tilt), prof, r)
        if best_opt[2] is not None:
            # Refine a_lat towards the RMSE target between the best bound and the next one up (bisection).
            (a_lo, a_max, tilt), _, _ = best_opt
            above = [a for a in a_lat_sweep if a > a_lo]
            a_hi = above[0] if above else None
            for _ in range(5 if a_hi is not None else 0):
                a_mid = 0.5 * (a_lo + a_hi)
                prof = qe.optimal_profile(path, setup=setup.setup, vehicle=setup.vehicle, vmax=vmax,
                                          max_lateral_acceleration=a_mid, max_acceleration=a_max, tilt_fraction=tilt,
                                          closed_loop=False)
                r = fly_d(prof)
                scan["optimal"].append((a_mid, a_max, tilt, r.metrics["rmse"], _energy_per(r), r.failed))
                if not r.failed and r.metrics["rmse"] <= target:
                    a_lo = a_mid
                    if _energy_per(r) < _energy_per(best_opt[2]):
                        best_opt = ((a_mid, a_max, tilt), prof, r)
                else:
                    a_hi = a_mid
        const_flown: list = []

        def fly_constant(v: float) -> FlightResult:
            r = fly_d(float(v))
            const_flown.append((float(v), r.metrics["rmse"], _energy_per(r), r.failed))
            return r

        v_eq, const = equal_rmse_speed(fly_constant, target, 0.3, vmax)
        scan["constant"] = const_flown
        scans[name] = scan
        entries = [("eq. (22) paper (2, 0.8)", ref, None, (2.0, 0.8)),
                   (f"eq. (22) best ({best22[0]:g}, {best22[1]:g})" if best22[2] is not None else "eq. (22) best (none)",
                    best22[2] or ref, None, best22[:2]),
                   (f"optimal ({best_opt[0][0]:.3g}, {best_opt[0][1]:g}, {best_opt[0][2]:g})" if best_opt[2] is not None
                    else "optimal (none within RMSE)",
                    best_opt[2], best_opt[1], None),
                   (f"constant {v_eq:.2f} (equal RMSE)", const, float(v_eq), None)]
        fixed = {}
        for label, r, prof_obj, _ in entries:
            if r is None:
                continue
            flights[f"{name}:{label}"] = r
            if t_fixed is not None:
                if label.startswith("eq. (22) paper"):
                    prof_t = _core_profile(vmax, 2.0, 0.8)
                elif label.startswith("eq. (22) best"):
                    prof_t = _core_profile(vmax, best22[0] or 2.0, best22[1] or 0.8)
                elif label.startswith("optimal"):
                    prof_t = prof_obj
                else:
                    prof_t = float(v_eq)
                fixed[label] = setup.fly(path, prof_t, duration=t_fixed)
        e22 = _energy_per(best22[2] or ref)
        for label, r, _, _ in entries:
            if r is None:
                continue
            ft = fixed.get(label)
            kind = ("eq22_paper" if label.startswith("eq. (22) paper") else "eq22_best"
                    if label.startswith("eq. (22) best") else label.split(" ")[0])
            row = {"case": name, "kind": kind, "profile": label, "rmse": r.metrics["rmse"], "energy": _energy_per(r),
                   "wh": r.metrics["consumed_energy_wh"], "mah": r.metrics["consumed_charge_mah"],
                   "time": r.metrics["time"], "mean_speed": r.metrics["mean_speed"], "stop": r.metrics["stop_reason"],
                   "failed": r.failed, "target_rmse": target,
                   "saving_vs_eq22_best": 100.0 * (1.0 - _energy_per(r) / e22),
                   "td_fixed": ft.metrics["distance"] if ft is not None else None,
                   "rmse_fixed": ft.metrics["rmse"] if ft is not None else None,
                   "t_fixed": t_fixed}
            rows.append(row)
        if best_opt[2] is not None and best22[2] is not None:
            gain = 100.0 * (1.0 - _energy_per(best_opt[2]) / e22)
            what = f"energy for {d:g} m" if path.closed else "energy for the mission"
            more_less = f"{gain:.1f} % less" if gain >= 0.0 else f"{-gain:.1f} % more"
            trends.append({"claim": f"{name}: the optimum's {what} against eq. (22) at its best, at equal RMSE",
                           "ok": True, "info": True, "sim": f"{more_less} energy "
                           f"({_energy_per(best_opt[2]):.1f} vs {e22:.1f} % SOC)", "paper": "not in the paper",
                           "gain": gain})
            if t_fixed is not None:
                o = [v for k, v in fixed.items() if k.startswith("optimal")]
                b = [v for k, v in fixed.items() if k.startswith("eq. (22) best")]
                if o and b:
                    dg = 100.0 * (o[0].metrics["distance"] / b[0].metrics["distance"] - 1.0)
                    trends.append({"claim": f"{name}: distance in {t_fixed:g} s, optimum against eq. (22) at its best",
                                   "ok": True, "info": True, "sim": f"{dg:+.1f} %", "paper": "not in the paper",
                                   "gain": dg})
        trends.append({"claim": f"{name}: an optimal profile within the RMSE of eq. (22) (2, 0.8) exists",
                       "ok": best_opt[2] is not None, "sim": "yes" if best_opt[2] is not None else "no",
                       "paper": "-"})
    headline = "; ".join(t["claim"].split(":")[0] + " " + t["sim"] for t in trends if "gain" in t
                         and "energy" in t["claim"])
    notes.append(f"mission: {MISSION_FILE} of shared/samples (a real Crazyflie plan), z + {MISSION_LIFT:g} m, flown "
                 "by the AR.Drone of the paper's set-up, stop-and-turn at its sharp corners"
                 if wp is not None and mission is None else
                 (f"mission: {mission}" if mission else "mission: shared/samples not found, no mission row"))
    notes.append("the AR.Drone's power is nearly flat in speed below ~5 m/s (models.md section 3): energy follows the "
                 "time aloft, so the optimum is close to the fastest profile the bounds and the RMSE allow")
    res = TableResult("table5", f"TABLE V (beyond the paper) - energy-optimal V_d(s), eq. (22) at its best and "
                      f"constant speed at equal RMSE", rows, None, trends, flights, notes, headline)
    res.scan = scans  # type: ignore[assignment]
    return res


def _core_profile(vmax: float, ksc: float, kc: float):
    from .._core import SpeedMode, SpeedProfileParams
    return SpeedProfileParams(mode=SpeedMode.Curvature, vmax=vmax, ksc=ksc, kc=kc)


def format_table5(result: TableResult, markdown: bool = False) -> str:
    """Table V as text or markdown."""
    head = ["case", "profile", "RMSE [m]", "energy [%]", "[Wh]", "[mAh]", "time [s]", "mean [m/s]",
            "vs eq22 best", "TD fixed-time [m]", "RMSE fixed [m]", "stop"]
    lines = []
    cells = []
    for r in result.rows:
        cells.append([r["case"], r["profile"], f"{r['rmse']:.3f}", f"{r['energy']:.1f}", f"{r['wh']:.2f}",
                      f"{r['mah']:.0f}", f"{r['time']:.0f}", f"{r['mean_speed']:.2f}",
                      f"{r['saving_vs_eq22_best']:+.1f} %",
                      "-" if r["td_fixed"] is None else f"{r['td_fixed']:.1f} in {r['t_fixed']:g} s",
                      "-" if r["rmse_fixed"] is None else f"{r['rmse_fixed']:.3f}",
                      r["stop"] + (" (FAILED)" if r["failed"] else "")])
    if markdown:
        lines += [f"### {result.title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(c) + " |" for c in cells]
        lines += ["", f"**Headline:** {result.headline}.", ""]
        lines += [f"- [{'info' if t.get('info') else ('OK' if t['ok'] else 'MISS')}] {t['claim']}: {t['sim']}"
                  for t in result.trends]
        lines += [f"- {n}" for n in result.notes]
        return "\n".join(lines)
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(head)]
    lines.append(result.title)
    lines.append("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for c in cells:
        lines.append("  ".join(x.rjust(w) for x, w in zip(c, widths)))
    lines.append("  headline: " + result.headline)
    lines += _trend_lines(result, with_paper=False)
    return "\n".join(lines)


# ---------------------------------------------------------------- comparison and output

def ratio_summary(result: TableResult) -> dict[str, Any]:
    """Per compared quantity, the ratios simulated / paper of the table's rows (information rows left out), their
    range, and the entries outside RATIO_GOAL."""
    out: dict[str, Any] = {"quantities": {}, "misses": []}
    for key in _COMPARED.get(result.name, ()):
        vals = [(r["vd"], r["ratio"][key]) for r in result.rows if not r.get("info") and key in r.get("ratio", {})]
        if not vals:
            continue
        qs = [q for _, q in vals]
        out["quantities"][key] = {"min": min(qs), "max": max(qs), "ratios": vals}
        for label, q in vals:
            if not (1.0 / RATIO_GOAL <= q <= RATIO_GOAL):
                out["misses"].append({"row": label, "quantity": key, "ratio": q})
    out["within_goal"] = not out["misses"]
    return out


def _trend_lines(result: TableResult, with_paper: bool) -> list[str]:
    """The "trends:" block of a table's text (each claim's mark and figures) and its notes."""
    lines = ["trends:"]
    for t in result.trends:
        mark = "info" if t.get("info") else ("OK  " if t["ok"] else "MISS")
        figures = f"simulated {t['sim']}; paper {t['paper']}" if with_paper else f"{t['sim']}"
        lines.append(f"  [{mark}] {t['claim']}: {figures}")
    lines += [f"  note: {n}" for n in result.notes]
    return lines


def _fmt(x, spec=".2f", missing="-"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return missing
    return format(x, spec) if isinstance(x, (int, float)) else str(x)


def _paper_rows(result: TableResult) -> list[dict[str, Any]]:
    p = result.paper
    if result.name == "table1":
        return [{"vd": f"{r['speed']:g}", "time": r["time"], "mean_speed": r["speed"], "energy": r["energy"]} for r in p]
    rows = []
    consts = p["constant"] if isinstance(p["constant"], list) else [p["constant"]]
    for c in consts:
        rows.append({"vd": f"{c['vd']:g}", "rmse": c["rmse"], "td": c["td"], "energy": c["energy"],
                     "failed": c.get("failed", False)})
    rows.append({"vd": p["profile"]["vd"], "rmse": p["profile"]["rmse"], "td": p["profile"]["td"],
                 "energy": p["profile"]["energy"]})
    return rows


_SPECS = {"rmse": ".3f", "td": ".1f", "energy": ".1f", "time": ".0f", "mean_speed": ".2f"}
_HEADS = {"rmse": "RMSE [m]", "td": "TD [m]", "energy": "Energy [%]", "time": "Time [s]", "mean_speed": "Mean [m/s]"}


def _columns(result: TableResult) -> tuple[list[str], list[str]]:
    """(compared quantities, extra simulated-only columns) of the table."""
    if result.name == "table1":
        return ["time", "energy"], ["mean_speed", "wh", "mah", "mean_power", "overhead"]
    return ["rmse", "td", "energy"], ["true_rmse", "max_error", "time", "mean_speed", "overhead", "wh"]


_EXTRA = {"mean_speed": ("Mean [m/s]", ".2f"), "wh": ("[Wh]", ".2f"), "mah": ("[mAh]", ".0f"),
          "mean_power": ("P [W]", ".1f"), "overhead": ("ovh [%]", ".1f"), "true_rmse": ("true RMSE", ".3f"),
          "max_error": ("max err", ".2f"), "time": ("Time [s]", ".1f")}


def _cells(row: dict[str, Any], key: str) -> tuple[str, str, str]:
    """(simulated, paper, ratio) cells of one compared quantity."""
    failed = row["failed"] and key in ("td", "energy")
    sim = "-" if failed else _fmt(row[key], _SPECS[key])
    paper = row.get("paper") or {}
    pv = paper.get(key)
    ratio = row.get("ratio", {}).get(key)
    return sim, _fmt(pv, _SPECS[key]) if pv is not None else "-", _fmt(ratio, ".2f")


def _summary_text(result: TableResult) -> str:
    s = ratio_summary(result)
    if not s["quantities"]:
        return "ratios simulated / paper: none (shortened run)"
    parts = [f"{key} {q['min']:.2f}-{q['max']:.2f}" for key, q in s["quantities"].items()]
    verdict = (f"all within x{RATIO_GOAL:g}" if s["within_goal"] else
               "outside x%g: %s" % (RATIO_GOAL, ", ".join(f"{m['quantity']} of {m['row']} ({m['ratio']:.2f})"
                                                         for m in s["misses"])))
    return "ratios simulated / paper: " + "; ".join(parts) + f" ({verdict})"


def format_table(result: TableResult) -> str:
    """The table as text: each simulated row with the paper's value and the ratio beside it (the paper's row it is
    compared with named at the end), simulated-only columns after; the paper's own rows; the ratio summary, the
    headline, the trend checks and the notes."""
    if result.name == "table5":
        return format_table5(result)
    cmp_keys, extra = _columns(result)
    out = [result.title + "  (simulated | paper | ratio)"]
    head = f"{'V_d [m/s]':>27}"
    for k in cmp_keys:
        head += f" | {_HEADS[k]:>10} {'paper':>7} {'ratio':>5}"
    head += " |" + "".join(f" {_EXTRA[k][0]:>9}" for k in extra) + "  stop  (compared with)"
    out.append(head)
    for r in result.rows:
        line = f"{r['vd']:>27}"
        for k in cmp_keys:
            sim, pv, q = _cells(r, k)
            line += f" | {sim:>10} {pv:>7} {q:>5}"
        line += " |" + "".join(f" {_fmt(r.get(k), _EXTRA[k][1]):>9}" for k in extra)
        line += f"  {r['stop']}{' (FAILED)' if r['failed'] else ''}"
        if r.get("paper_row"):
            line += f"  (paper {r['paper_row']})"
        if r.get("info"):
            line += "  [info]"
        out.append(line)
    roman = {"table1": "I, first experiment", "table2": "II", "table3": "III", "table4": "IV"}[result.name]
    out.append(f"paper (Table {roman}):")
    for r in _paper_rows(result):
        line = f"{r['vd']:>27}"
        for k in cmp_keys:
            line += f" | {_fmt(r.get(k), _SPECS[k]):>10} {'':>7} {'':>5}"
        if r.get("failed"):
            line += " |  (failed: forced landing)"
        out.append(line)
    out.append("  " + _summary_text(result))
    if result.headline:
        out.append("  headline: " + result.headline)
    out += _trend_lines(result, with_paper=True)
    return "\n".join(out)


def format_markdown(result: TableResult) -> str:
    """The same table as a GitHub-flavoured markdown table plus the summary, headline, trends and notes."""
    if result.name == "table5":
        return format_table5(result, markdown=True)
    cmp_keys, extra = _columns(result)
    head = ["V_d [m/s]"]
    for k in cmp_keys:
        head += [_HEADS[k], "paper", "ratio"]
    head += [_EXTRA[k][0] for k in extra] + ["stop", "compared with"]
    lines = [f"### {result.title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in result.rows:
        cells = [str(r["vd"]) + (" *(info)*" if r.get("info") else "")]
        for k in cmp_keys:
            cells += list(_cells(r, k))
        cells += [_fmt(r.get(k), _EXTRA[k][1]) for k in extra]
        cells += [r["stop"] + (" (FAILED)" if r["failed"] else ""), r.get("paper_row") or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", _summary_text(result) + "."]
    if result.headline:
        lines += ["", f"**Headline:** {result.headline}."]
    lines += ["", "| trend | | simulated | paper |", "|---|---|---|---|"]
    for t in result.trends:
        mark = "info" if t.get("info") else ("OK" if t["ok"] else "**MISS**")
        lines.append(f"| {t['claim']} | {mark} | {t['sim']} | {t['paper']} |")
    lines.append("")
    lines += [f"- {n}" for n in result.notes]
    return "\n".join(lines)


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def to_json(result: TableResult) -> dict[str, Any]:
    """The table as plain JSON-able data (non-finite numbers as null)."""
    return _json_safe({"name": result.name, "title": result.title, "headline": result.headline, "rows": result.rows,
                       "paper": result.paper, "ratios": ratio_summary(result), "trends": result.trends,
                       "notes": result.notes, "equal_rmse_scan": result.scan, "reproduced": result.reproduced})


#: The paper's four tables, what "all" runs.
RUNNERS = {"table1": table1, "table2": table2, "table3": table3, "table4": table4}
#: Tables beyond the paper, run by name (table5: the energy-optimal profile against eq. (22) at its best).
BEYOND = {"table5": table5}


class _Output:
    """Writes to stdout; a closed pipe (``quadpath-experiments --format json | head``) ends the output quietly."""

    def __init__(self) -> None:
        self.closed = False

    def write(self, text: str = "") -> None:
        if self.closed:
            return
        try:
            sys.stdout.write(text + "\n")
            sys.stdout.flush()
        except BrokenPipeError:
            self.closed = True
            # Python flushes stdout again at exit: point it at /dev/null so that flush cannot fail either.
            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
                os.close(devnull)
            except (OSError, ValueError):
                pass


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="quadpath-experiments",
                                     description="Reproduce Tables I-IV of Gandolfo et al. (2017) in simulation, "
                                                 "each row beside the paper's with the ratio simulated / paper.")
    parser.add_argument("tables", nargs="*", default=["all"], metavar="TABLE",
                        help="table1, table2, table3, table4, all (the paper's four; default) or table5 (beyond "
                             "the paper: the energy-optimal profile against eq. (22) at its best)")
    parser.add_argument("--out", default="experiments_out",
                        help="directory for the PNG figures (default: %(default)s); each file is created new: a name "
                             "already taken there (a file, a symlink) is refused before anything flies, never "
                             "overwritten")
    parser.add_argument("--no-plots", action="store_true", help="do not write figures")
    parser.add_argument("--quick", action="store_true",
                        help="shortened runs (1/4 of the durations and distances; not compared with the paper)")
    parser.add_argument("--format", choices=["text", "json", "markdown"], default="text")
    parser.add_argument("--setup", choices=["paper", "default"], default="paper",
                        help="simulation set-up (quadpath.simulation_setup; default: %(default)s)")
    parser.add_argument("--vehicle", default=None,
                        help="vehicle preset replacing the set-up's (ardrone2, ardrone2_identified, ardrone2_tum)")
    parser.add_argument("--controller-rate", type=float, default=None, help="[Hz] (default: the set-up's)")
    parser.add_argument("--command-delay", type=float, default=None, help="[s] (default: the set-up's)")
    parser.add_argument("--max-error", type=float, default=None,
                        help="forced-landing distance to the path [m] (default: the set-up's)")
    parser.add_argument("--jobs", "-j", type=int, default=1,
                        help="fly the equal-RMSE scans on N local processes (default: 1, serially)")
    add_dask_arguments(parser, "fly the equal-RMSE scans on Dask: local[:N] (a LocalCluster of N workers, default "
                               "2, on 127.0.0.1 over TLS with credentials made for this run), tcp://HOST:PORT (a "
                               "running scheduler, unauthenticated) or tls://HOST:PORT (with --dask-security)")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    if args.jobs < 1:
        print(f"quadpath-experiments: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    dask_error = dask_argument_error(args)
    if dask_error:
        print(f"quadpath-experiments: {dask_error}", file=sys.stderr)
        return 2
    if args.dask is not None and args.jobs > 1:
        print("quadpath-experiments: give --jobs or --dask, not both", file=sys.stderr)
        return 2
    with _executor(args) as executor:
        if executor is False:
            return 2
        return _run(args, executor)


@contextlib.contextmanager
def _executor(args):
    """The executor of --jobs / --dask (None: serial; False: an error was printed)."""
    if args.dask is not None:
        from ..parallel import dask_client
        try:
            client = dask_client(args.dask, security=args.dask_security)
        except (ImportError, ValueError, OSError, TimeoutError) as e:
            print(f"quadpath-experiments: --dask {args.dask}: {e}", file=sys.stderr)
            yield False
            return
        try:
            yield client
        finally:
            client.close()
    elif args.jobs > 1:
        with concurrent.futures.ProcessPoolExecutor(args.jobs) as pool:
            yield pool
    else:
        yield None


def _run(args, executor) -> int:
    names = []
    for t in args.tables:
        if t == "all":
            names.extend(RUNNERS)
        elif t in RUNNERS or t in BEYOND:
            names.append(t)
        else:
            print(f"quadpath-experiments: unknown table {t!r} (choose from table1, table2, table3, table4, all, table5)",
                  file=sys.stderr)
            return 2
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("quadpath-experiments: the figures need the matplotlib package: pip install matplotlib "
                  "(or use --no-plots)",
                  file=sys.stderr)
            return 2
    if not args.no_plots:  # every figure's name is free before anything flies (each is still created exclusively)
        from ..io.files import check_new_output
        from ..plotting import TABLE_FIGURES

        try:
            if os.path.lexists(args.out) and not os.path.isdir(args.out):
                raise FileExistsError(f"{args.out}: exists and is not a folder")
            for name in dict.fromkeys(names):
                for f in TABLE_FIGURES.get(name, ()):
                    check_new_output(os.path.join(args.out, f))
        except FileExistsError as e:
            print(f"quadpath-experiments: --out {args.out}: {e}; remove it or choose another --out",
                  file=sys.stderr)
            return 2
    try:
        setup = ExperimentSetup(setup=args.setup, vehicle=args.vehicle, controller_rate=args.controller_rate,
                                command_delay=args.command_delay, max_tracking_error=args.max_error,
                                time_scale=0.25 if args.quick else 1.0, executor=executor)
        setup.fly(paths.line(), 1.0, duration=0.1)  # validates the setup once, before any table runs
    except ValueError as e:
        print(f"quadpath-experiments: {e}", file=sys.stderr)
        return 2
    out = _Output()
    if args.format == "text":
        out.write("set-up ([S] sourced, [E] estimate, [C] estimate chosen once for all tables by "
                  "calibration/calibrate_paper.py):")
        for line in setup.describe():
            out.write("  " + line)
        out.write()
    elif args.format == "markdown":
        out.write("## Set-up\n")
        for line in setup.describe():
            out.write("- " + line)
        out.write()
    results = []
    for name in dict.fromkeys(names):
        if out.closed:
            break  # nobody reads any more (`| head`): stop flying
        r = {**RUNNERS, **BEYOND}[name](setup)
        results.append(r)
        if args.format == "text":
            out.write(format_table(r))
        elif args.format == "markdown":
            out.write(format_markdown(r))
        if not args.no_plots:
            from .. import plotting
            try:
                os.makedirs(args.out, exist_ok=True)
                written = plotting.table_figures(r, args.out)
            except OSError as e:  # a name taken since the check above (a file, a symlink): refused, never written
                print(f"quadpath-experiments: --out {args.out}: {e}", file=sys.stderr)
                return 2
            for f in written:
                if args.format == "text":
                    out.write(f"  wrote {f}")
        if args.format != "json":
            out.write()
    if args.format == "json":
        out.write(json.dumps([to_json(r) for r in results], indent=2, default=str))
    ok = all(r.reproduced for r in results)
    if args.format != "json":
        summary = []
        worst = None
        for r in results:
            for key, q in ratio_summary(r)["quantities"].items():
                summary.append(f"{r.name} {key} {q['min']:.2f}-{q['max']:.2f}")
                for label, ratio in q["ratios"]:
                    far = max(ratio, 1.0 / ratio) if ratio > 0 else math.inf
                    if worst is None or far > worst[0]:
                        worst = (far, f"{r.name} {key} at V_d {label}: {ratio:.2f}")
        if summary:
            out.write("ratios simulated / paper: " + "; ".join(summary))
            out.write(f"farthest from the paper: {worst[1]} (goal within x{RATIO_GOAL:g} either way)")
        out.write("all trends reproduced" if ok else "some trends NOT reproduced (see [MISS] above)")
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
