"""The paper's experiments (Gandolfo et al. 2017, Tables I-IV) reproduced in simulation.

``quadpath-experiments table1|table2|table3|table4|all [--out DIR] [--quick]`` prints each table beside the
paper's own numbers (models.md section 1) and writes PNG figures like Figs. 5-8. Every energy figure comes from
the battery model integrating the simulated power draw; nothing is scaled to match the paper.

Exit codes: 0 = ran and every trend of the paper was reproduced; 1 = ran, but at least one trend was not
reproduced (the output says which); 2 = bad command line.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional

from . import paths
from .sim import FlightResult, simulate

__all__ = ["PAPER", "ExperimentSetup", "TableResult", "table1", "table2", "table3", "table4",
           "equal_rmse_speed", "main"]

# The paper's numbers, models.md section 1 (Tables I-IV). Energy = consumed SOC [%].
PAPER: dict[str, Any] = {
    "table1": [  # first experiment; the repeat gave 51 / 32 / 21 %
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


@dataclass
class ExperimentSetup:
    """How the paper's flights are simulated. The defaults stand for the paper's setup (Fig. 3): the
    controller on a PC talking to the AR.Drone over WiFi."""

    controller_rate: float = 30.0    # [Hz] estimate: MATLAB loop over WiFi (navdata 15-200 Hz, models.md section 2)
    command_delay: float = 0.1       # [s] estimate: PC -> WiFi -> AR.Drone dead time
    dynamics_rate: float = 1000.0    # [Hz]
    max_tracking_error: float = 0.75  # [m] estimate: "forced landing"; paper RMSE <= 0.31 m flew, 1.25 m failed
    vehicle: str = "ardrone2"        # models.md section 2
    battery: str = "3s1050"          # the paper's 3S 1050 mAh pack, models.md section 4
    vmax_ellipse: float = 2.0        # models.md section 1
    vmax_hyperellipse: float = 3.0   # models.md section 1
    time_scale: float = 1.0          # < 1 shortens every duration / distance (quick runs, tests)

    def fly(self, path, profile, **kw) -> FlightResult:
        options = dict(vehicle=self.vehicle, battery=self.battery, controller_rate=self.controller_rate,
                       command_delay=self.command_delay, dynamics_rate=self.dynamics_rate,
                       max_tracking_error=self.max_tracking_error)
        options.update(kw)
        return simulate(path, profile, **options)


@dataclass
class TableResult:
    """One reproduced table: rows (simulated), the paper's rows, trend checks and the flights."""

    name: str
    title: str
    rows: list[dict[str, Any]]
    paper: Any
    trends: list[dict[str, Any]]
    flights: dict[str, FlightResult] = field(default_factory=dict, repr=False)
    notes: list[str] = field(default_factory=list)

    @property
    def reproduced(self) -> bool:
        return all(t["ok"] for t in self.trends)


def _row(label: str, r: FlightResult, **extra) -> dict[str, Any]:
    m = r.metrics
    return {"vd": label, "rmse": m["rmse"], "max_error": m["max_error"], "td": m["distance"], "time": m["time"],
            "mean_speed": m["mean_speed"], "energy": m["consumed_soc_percent"], "wh": m["consumed_energy_wh"],
            "mah": m["consumed_charge_mah"], "mean_power": m["mean_power_w"], "stop": m["stop_reason"],
            "failed": r.failed, **extra}


def _rate_note(sim_rows: list[dict[str, Any]], paper_pairs: list[tuple[float, float]]) -> str:
    """Consumption rate [%/s] simulated vs the paper's (energy % / time s), to show how far magnitudes are."""
    sim = [r["energy"] / r["time"] for r in sim_rows if not r["failed"] and r["time"] > 0.0]
    paper = [e / t for e, t in paper_pairs]
    return (f"consumption rate: simulated {min(sim):.3f}-{max(sim):.3f} %/s, paper {min(paper):.3f}-{max(paper):.3f} %/s"
            " (the paper's rates differ between its tables: I 0.14-0.16, II 0.16-0.17, III 0.18-0.19, IV 0.22-0.24 %/s)")


def equal_rmse_speed(fly_constant: Callable[[float], FlightResult], target_rmse: float, lo: float, hi: float,
                     tol: float = 0.01, max_iter: int = 30) -> tuple[float, FlightResult]:
    """The constant V_d whose flight has RMSE = target_rmse (bisection on V_d in [lo, hi] [m/s]; RMSE grows with
    V_d, a failed flight counts as too fast). What the paper searched by hand for Table II. Returns (V_d, flight)."""
    def rmse(v: float) -> tuple[float, FlightResult]:
        r = fly_constant(v)
        return (math.inf if r.failed else r.metrics["rmse"]), r

    best: Optional[tuple[float, FlightResult]] = None
    e_lo, r_lo = rmse(lo)
    if e_lo >= target_rmse:
        return lo, r_lo
    e_hi, r_hi = rmse(hi)
    if e_hi <= target_rmse:
        return hi, r_hi
    for _ in range(max_iter):
        mid = 0.5 * (lo + hi)
        e, r = rmse(mid)
        best = (mid, r)
        if abs(e - target_rmse) <= tol * target_rmse or hi - lo < 1e-3:
            break
        if e < target_rmse:
            lo = mid
        else:
            hi = mid
    assert best is not None
    return best


def table1(setup: ExperimentSetup = ExperimentSetup(), speeds=(1.38, 2.63, 3.57), distance: float = 500.0) -> TableResult:
    """Table I: a 500 m straight path at three speeds. The paper flew it with the maker's app (no path
    controller); here the same vehicle holds a constant V_d along a straight line (no link delay: the app)."""
    d = distance * setup.time_scale
    line = paths.line(end=(d + 50.0, 0.0, 1.0))
    app = replace(setup, command_delay=0.0)
    rows, flights = [], {}
    for v in speeds:
        r = app.fly(line, float(v), distance=d, duration=10.0 * d / v + 60.0, max_tracking_error=math.inf)
        flights[f"{v:g}"] = r
        rows.append(_row(f"{v:g}", r))
    e = [row["energy"] for row in rows]
    paper = PAPER["table1"]
    trends = [{
        "claim": "energy for the distance falls as speed rises (paper 50 / 30 / 22 %)",
        "ok": all(e[i] > e[i + 1] for i in range(len(e) - 1)),
        "sim": " / ".join(f"{x:.1f}" for x in e) + " %",
        "paper": " / ".join(f"{p['energy']:g}" for p in paper) + " %",
    }]
    if len(e) == 3:
        trends.append({"claim": "slowest / fastest energy ratio", "ok": e[0] / e[2] > 1.0,
                       "sim": f"{e[0] / e[2]:.2f}x", "paper": f"{50.0 / 22.0:.2f}x"})
    notes = [f"distance {d:g} m" + (" (shortened)" if setup.time_scale != 1.0 else ""),
             "power stays near hover (55 W) at these speeds, so energy ~ time aloft (models.md section 3);"
             " the paper's extra ~5 % (take-off, landing) is not simulated",
             _rate_note(rows, [(p["energy"], p["time"]) for p in paper])]
    return TableResult("table1", f"TABLE I - {d:g} m straight path", rows, paper, trends, flights, notes)


def table2(setup: ExperimentSetup = ExperimentSetup(), duration: float = 80.0) -> TableResult:
    """Table II: ellipse (a = 8, b = 4, z = 1 m) for a fixed time; the curvature profile (V_max = 2) against the
    constant V_d of equal RMSE, found automatically, and against the paper's 1.5 m/s."""
    t = duration * setup.time_scale
    path = paths.ellipse()
    prof = setup.fly(path, None, vmax=setup.vmax_ellipse, duration=t)
    v_eq, const = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), prof.metrics["rmse"], 0.3,
                                   setup.vmax_ellipse)
    paper_const = setup.fly(path, 1.5, duration=t)
    rows = [_row(f"{v_eq:.2f} (equal RMSE)", const), _row("1.5 (paper's)", paper_const),
            _row(f"f(Vmax={setup.vmax_ellipse:g}, Gamma)", prof)]
    gain = 100.0 * (prof.metrics["distance"] / const.metrics["distance"] - 1.0)
    trends = [{"claim": "at equal RMSE the profile covers more distance in the same time (paper +36 %)",
               "ok": gain > 0.0, "sim": f"{gain:+.1f} %", "paper": "+37.9 % (160 vs 116 m)"},
              {"claim": "energy about the same at fixed time (paper 13 vs 13.5 %)",
               "ok": abs(prof.metrics["consumed_soc_percent"] - const.metrics["consumed_soc_percent"]) <
               0.1 * const.metrics["consumed_soc_percent"],
               "sim": f"{const.metrics['consumed_soc_percent']:.1f} vs {prof.metrics['consumed_soc_percent']:.1f} %",
               "paper": "13 vs 13.5 %"}]
    notes = [f"fixed time {t:g} s" + (" (shortened)" if setup.time_scale != 1.0 else ""),
             f"equal-RMSE constant speed found by bisection: {v_eq:.3f} m/s (paper, by hand: 1.5 m/s)",
             _rate_note(rows, [(13.0, 80.0), (13.5, 80.0)]),
             f"RMSE: simulated {prof.metrics['rmse']:.3f} m vs paper 0.30 m (the simulated loop tracks tighter than"
             " the real AR.Drone: no dead-reckoning drift, no sensor noise by default)"]
    return TableResult("table2", f"TABLE II - elliptical path and {t:g} s of navigation", rows, PAPER["table2"],
                       trends, {"profile": prof, "constant": const, "paper_constant": paper_const}, notes)


def table3(setup: ExperimentSetup = ExperimentSetup(), duration: float = 180.0, speeds=(1.0, 2.0, 3.0)) -> TableResult:
    """Table III: hyperellipse (a = b = 6 m, n = 4, z = 1.8 m) for a fixed time at constant 1, 2, 3 m/s and with
    the curvature profile (V_max = 3); plus the constant V_d of equal RMSE."""
    t = duration * setup.time_scale
    path = paths.hyperellipse()
    rows, flights = [], {}
    for v in speeds:
        r = setup.fly(path, float(v), duration=t)
        flights[f"{v:g}"] = r
        rows.append(_row(f"{v:g}", r))
    prof = setup.fly(path, None, vmax=setup.vmax_hyperellipse, duration=t)
    flights["profile"] = prof
    v_eq, const = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), prof.metrics["rmse"], 0.3,
                                   setup.vmax_hyperellipse)
    flights["equal_rmse"] = const
    rows.append(_row(f"{v_eq:.2f} (equal RMSE)", const))
    rows.append(_row(f"f(Vmax={setup.vmax_hyperellipse:g}, Gamma)", prof))
    gain = 100.0 * (prof.metrics["distance"] / const.metrics["distance"] - 1.0)
    fast = flights.get("3")
    trends = [{"claim": "at equal RMSE the profile covers more distance (paper +12.5 %)", "ok": gain > 0.0,
               "sim": f"{gain:+.1f} %", "paper": "+12.4 % (382 vs 340 m)"}]
    if fast is not None:
        trends.append({"claim": "constant 3 m/s fails: error above the limit (forced landing)",
                       "ok": fast.metrics["stop_reason"] == "TrackingError",
                       "sim": f"{fast.metrics['stop_reason']} at {fast.metrics['time']:.1f} s, "
                              f"max error {fast.metrics['max_error']:.2f} m", "paper": "forced landing, RMSE 1.25 m"})
    if fast is not None:
        free = setup.fly(path, 3.0, duration=t, max_tracking_error=math.inf)
        flights["3_unlimited"] = free
        trends.append({"claim": "3 m/s without the limit: tracking error (paper's failed run: RMSE 1.25 m)",
                       "ok": True, "info": True,
                       "sim": f"RMSE {free.metrics['rmse']:.2f} m, max {free.metrics['max_error']:.2f} m over "
                              f"{free.metrics['time']:.0f} s", "paper": "RMSE 1.25 m"})
    trends.append({"claim": "the profile does not fail", "ok": not prof.failed,
                   "sim": prof.metrics["stop_reason"], "paper": "382 m flown"})
    notes = [f"fixed time {t:g} s" + (" (shortened)" if setup.time_scale != 1.0 else ""),
             f"forced landing = distance to the path above {setup.max_tracking_error:g} m",
             f"equal-RMSE constant speed found by bisection: {v_eq:.3f} m/s (paper compared with 2 m/s)",
             _rate_note(rows, [(33.5, 180.0), (34.5, 180.0), (33.0, 180.0)])]
    return TableResult("table3", f"TABLE III - hyperelliptical path and {t:g} s of navigation", rows,
                       PAPER["table3"], trends, flights, notes)


def table4(setup: ExperimentSetup = ExperimentSetup(), distance: float = 500.0,
           constant_speed: Optional[float] = None, rmse_duration: float = 80.0) -> TableResult:
    """Table IV: ellipse until a fixed travelled distance of 500 m; the curvature profile against the constant
    V_d of equal RMSE (Table II's speed, found again here unless given) and the paper's 1.5 m/s."""
    d = distance * setup.time_scale
    path = paths.ellipse()
    if constant_speed is None:
        t = rmse_duration * setup.time_scale
        target = setup.fly(path, None, vmax=setup.vmax_ellipse, duration=t).metrics["rmse"]
        constant_speed, _ = equal_rmse_speed(lambda v: setup.fly(path, v, duration=t), target, 0.3,
                                             setup.vmax_ellipse)
    limit = 4.0 * d + 600.0  # generous time limit [s]
    prof = setup.fly(path, None, vmax=setup.vmax_ellipse, distance=d, duration=limit)
    const = setup.fly(path, float(constant_speed), distance=d, duration=limit)
    paper_const = setup.fly(path, 1.5, distance=d, duration=limit)
    rows = [_row(f"{constant_speed:.2f} (equal RMSE)", const), _row("1.5 (paper's)", paper_const),
            _row(f"f(Vmax={setup.vmax_ellipse:g}, Gamma)", prof)]
    saving = 100.0 * (1.0 - prof.metrics["consumed_soc_percent"] / const.metrics["consumed_soc_percent"])
    saving_15 = 100.0 * (1.0 - prof.metrics["consumed_soc_percent"] / paper_const.metrics["consumed_soc_percent"])
    trends = [{"claim": "at fixed distance the profile uses less energy than the equal-RMSE constant (paper 25 % less)",
               "ok": saving > 0.0, "sim": f"{saving:.1f} % less", "paper": "25 % less (56 vs 81 %)"},
              {"claim": "... and against the paper's 1.5 m/s", "ok": True, "sim": f"{saving_15:.1f} % less",
               "paper": "25 % less", "info": True}]
    notes = [f"distance {d:g} m" + (" (shortened)" if setup.time_scale != 1.0 else ""),
             "energy ~ time aloft at near-constant power: the saving is the time saved",
             _rate_note(rows, [(81.0, 500.0 / 1.5), (56.0, 500.0 / 2.0)]) +
             " [paper's Table IV times inferred from Table II's mean speeds, 1.5 and 2.0 m/s]"]
    return TableResult("table4", f"TABLE IV - elliptical path and a fixed distance of {d:g} m", rows,
                       PAPER["table4"], trends, {"profile": prof, "constant": const, "paper_constant": paper_const},
                       notes)


# ---------------------------------------------------------------- output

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


def format_table(result: TableResult) -> str:
    """The table in the paper's columns (V_d, RMSE, TD, consumed energy) plus time, mean speed, Wh and mAh,
    followed by the paper's rows and the trend checks."""
    out = [result.title + "  (simulated)"]
    if result.name == "table1":
        head = f"{'V_d [m/s]':>22} {'Time [s]':>9} {'Mean speed [m/s]':>17} {'Energy [%]':>11} {'[Wh]':>6} {'[mAh]':>6} {'P [W]':>6}"
        out.append(head)
        for r in result.rows:
            out.append(f"{r['vd']:>22} {_fmt(r['time'], '.1f'):>9} {_fmt(r['mean_speed']):>17} "
                       f"{_fmt(r['energy'], '.1f'):>11} {_fmt(r['wh']):>6} {_fmt(r['mah'], '.0f'):>6} "
                       f"{_fmt(r['mean_power'], '.1f'):>6}")
        out.append("paper (Table I, first experiment):")
        for r in _paper_rows(result):
            out.append(f"{r['vd']:>22} {_fmt(r['time'], '.0f'):>9} {_fmt(r['mean_speed']):>17} {_fmt(r['energy'], '.0f'):>11}")
    else:
        head = (f"{'V_d [m/s]':>22} {'RMSE [m]':>9} {'TD [m]':>8} {'Energy [%]':>11} {'[Wh]':>6} {'[mAh]':>6} "
                f"{'Time [s]':>9} {'Mean [m/s]':>10} {'max err [m]':>11}  stop")
        out.append(head)
        for r in result.rows:
            failed = r["failed"]
            out.append(f"{r['vd']:>22} {_fmt(r['rmse'], '.3f'):>9} {(_fmt(r['td'], '.1f') if not failed else '-'):>8} "
                       f"{(_fmt(r['energy'], '.1f') if not failed else '-'):>11} {_fmt(r['wh']):>6} "
                       f"{_fmt(r['mah'], '.0f'):>6} {_fmt(r['time'], '.1f'):>9} {_fmt(r['mean_speed']):>10} "
                       f"{_fmt(r['max_error']):>11}  {r['stop']}{' (FAILED)' if failed else ''}")
        roman = {"table2": "II", "table3": "III", "table4": "IV"}[result.name]
        out.append(f"paper (Table {roman}):")
        for r in _paper_rows(result):
            out.append(f"{r['vd']:>22} {_fmt(r['rmse'], '.3g'):>9} {_fmt(r['td'], '.0f'):>8} {_fmt(r['energy'], '.1f'):>11}"
                       f"{'   (failed: forced landing)' if r.get('failed') else ''}")
    out.append("trends:")
    for t in result.trends:
        mark = "info" if t.get("info") else ("OK  " if t["ok"] else "MISS")
        out.append(f"  [{mark}] {t['claim']}: simulated {t['sim']}; paper {t['paper']}")
    for n in result.notes:
        out.append(f"  note: {n}")
    return "\n".join(out)


def to_json(result: TableResult) -> dict[str, Any]:
    return {"name": result.name, "title": result.title, "rows": result.rows, "paper": result.paper,
            "trends": result.trends, "notes": result.notes, "reproduced": result.reproduced}


RUNNERS = {"table1": table1, "table2": table2, "table3": table3, "table4": table4}


def main(argv: Optional[list[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="quadpath-experiments",
                                     description="Reproduce Tables I-IV of Gandolfo et al. (2017) in simulation.")
    parser.add_argument("tables", nargs="*", default=["all"], metavar="TABLE",
                        help="table1, table2, table3, table4 or all (default: all)")
    parser.add_argument("--out", default="experiments_out", help="directory for the PNG figures (default: %(default)s)")
    parser.add_argument("--no-plots", action="store_true", help="do not write figures")
    parser.add_argument("--quick", action="store_true", help="shortened runs (1/4 of the durations and distances)")
    parser.add_argument("--format", choices=["text", "json"], default="text")
    parser.add_argument("--controller-rate", type=float, default=ExperimentSetup.controller_rate, help="[Hz]")
    parser.add_argument("--command-delay", type=float, default=ExperimentSetup.command_delay, help="[s]")
    parser.add_argument("--max-error", type=float, default=ExperimentSetup.max_tracking_error,
                        help="forced-landing distance to the path [m]")
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:
        return 0 if e.code == 0 else 2
    names = []
    for t in args.tables:
        if t == "all":
            names.extend(RUNNERS)
        elif t in RUNNERS:
            names.append(t)
        else:
            print(f"quadpath-experiments: unknown table {t!r} (choose from table1, table2, table3, table4, all)",
                  file=sys.stderr)
            return 2
    if not args.no_plots:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("quadpath-experiments: the figures need matplotlib (pip install matplotlib), or use --no-plots",
                  file=sys.stderr)
            return 2
    setup = ExperimentSetup(controller_rate=args.controller_rate, command_delay=args.command_delay,
                            max_tracking_error=args.max_error, time_scale=0.25 if args.quick else 1.0)
    try:
        setup.fly(paths.line(), 1.0, duration=0.1)  # validates the setup once, before any table runs
    except ValueError as e:
        print(f"quadpath-experiments: {e}", file=sys.stderr)
        return 2
    results = []
    for name in dict.fromkeys(names):
        r = RUNNERS[name](setup)
        results.append(r)
        if args.format == "text":
            print(format_table(r))
            print()
        if not args.no_plots:
            from . import plotting
            os.makedirs(args.out, exist_ok=True)
            for f in plotting.table_figures(r, args.out):
                if args.format == "text":
                    print(f"  wrote {f}")
            if args.format == "text":
                print()
    if args.format == "json":
        print(json.dumps([to_json(r) for r in results], indent=2, default=str))
    ok = all(r.reproduced for r in results)
    if args.format == "text":
        print("all trends reproduced" if ok else "some trends NOT reproduced (see [MISS] above)")
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
