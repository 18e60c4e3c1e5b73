"""Chooses, once for all four tables, the estimates of the paper's set-up that the paper does not publish and
that set the tables' magnitudes; prints how, and the ratios simulated / paper they give.

    python calibration/calibrate_paper.py            # the full procedure (a few minutes)
    python calibration/calibrate_paper.py --check    # only step 4 with the values simulation_setup.cpp holds

The three estimates ([C] in the output of quadpath-experiments):

1. ``start_offset`` [m]: how far from the path the flight starts. The paper's radio control brought the vehicle to
   "a desired starting position" from which it converged ("once the quadrotor reaches the path", Section VI), and
   its RMSEs include that approach: Table II (80 s) and Table IV (the same ellipse and speeds, ~250-345 s) report
   0.30-0.31 m and 0.124-0.13 m, which no steady tracking error explains (a steady error would give the same RMSE
   for both) but a start transient diluted over the longer flight does. Chosen to minimise the largest
   |log(simulated RMSE / paper RMSE)| over the rows of Tables II-IV.
2. ``hover_overhead`` [s] and 3. the pack's usable capacity (ageing, as a fraction of 1050 mAh): the paper's
   consumed energy includes take-off, positioning and landing, and its packs had flown Table I before. Chosen
   together to minimise the largest |log(simulated energy / paper energy)| over every energy of Tables I-IV. The
   energy of a flight is its charge over the capacity, so the grid is evaluated from one run's charges (overhead
   charge = hover current x time) and the choice is then verified by flying every table again.

Nothing else is fitted: the vehicle model, the PID gains, the navdata figures, the rates and delays and the
forced-landing limit are the set-up's sourced values or engineering estimates (simulation_setup.cpp). The
estimates are the same for every table; there is no per-table factor anywhere.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import quadpath as qp
from quadpath.sim import experiments as ex

NOMINAL_CAPACITY = 1.05  # [Ah] the paper's pack (Section II)
TABLES = ("table1", "table2", "table3", "table4")


def make(start_offset=None, hover_overhead=None, retention=None):
    s = qp.simulation_setup("paper")
    if start_offset is not None:
        s.simulation.start_offset = start_offset
    if hover_overhead is not None:
        s.simulation.hover_overhead = hover_overhead
    if retention is not None:
        s.vehicle.battery.capacity = NOMINAL_CAPACITY * retention
    return s


def run(setup, names=TABLES):
    es = ex.ExperimentSetup(setup=setup)
    return {n: ex.RUNNERS[n](es) for n in names}


def ratios(results, key):
    """(table, row label, ratio) of every compared, non-information row."""
    out = []
    for name, r in results.items():
        for row in r.rows:
            if not row.get("info") and key in row.get("ratio", {}):
                out.append((name, row["vd"], row["ratio"][key]))
    return out


def worst(rs):
    return max(abs(math.log(q)) for _, _, q in rs) if rs else math.inf


def trends_ok(results):
    return all(r.reproduced for r in results.values())


def calibrate_offset(grid):
    print("1. start offset: largest |log(RMSE ratio)| over Tables II-IV (and whether every trend holds)")
    best = None
    for d0 in grid:
        res = run(make(start_offset=d0), ("table2", "table3", "table4"))
        rs = ratios(res, "rmse")
        w = worst(rs)
        ok = trends_ok(res)
        lo, hi = min(q for *_, q in rs), max(q for *_, q in rs)
        print(f"   start_offset {d0:5.3f} m: RMSE ratios {lo:.2f}-{hi:.2f}, worst factor {math.exp(w):.2f},"
              f" trends {'all' if ok else 'NOT all'} reproduced")
        if ok and (best is None or w < best[1] - 1e-3):  # a tie within 0.1 % keeps the smaller offset
            best = (d0, w)
    if best is None:
        raise SystemExit("no start offset of the grid keeps every trend")
    print(f"   -> start_offset = {best[0]:g} m (worst factor {math.exp(best[1]):.2f})")
    return best[0]


def calibrate_energy(d0, overheads, retentions):
    print("2-3. hover overhead and usable capacity: largest |log(energy ratio)| over Tables I-IV")
    base = run(make(start_offset=d0, hover_overhead=0.0, retention=1.0))
    # Hover current of the paper's vehicle on a full pack, from the battery model itself.
    s = make(start_offset=d0, hover_overhead=0.0, retention=1.0)
    sv = qp.SimulatedVehicle(s.vehicle)
    sv.reset([0.0, 0.0, 1.0, 0.0])
    _ = sv.drain_hover(10.0, 1e-3)
    hover_mah_per_s = sv.battery.state.consumed_charge / 10.0
    print(f"   hover draw {3.6 * hover_mah_per_s:.2f} A ({sv.battery.state.consumed_energy * 360:.1f} W)")
    entries = []  # (table, row, flight charge [mAh], paper energy [%])
    for name, r in base.items():
        for row in r.rows:
            if not row.get("info") and "energy" in row.get("ratio", {}):
                entries.append((name, row["vd"], row["mah"], row["paper"]["energy"]))
    best = None
    for t_o in overheads:
        for q in retentions:
            cap_mah = 1000.0 * NOMINAL_CAPACITY * q
            rs = [(n, v, 100.0 * (mah + hover_mah_per_s * t_o) / cap_mah / pe) for n, v, mah, pe in entries]
            w = worst(rs)
            if best is None or w < best[2] - 1e-12:
                best = (t_o, q, w)
    t_o, q, w = best
    print(f"   -> hover_overhead = {t_o:g} s, usable capacity = {q:.2f} x 1050 mAh = {1050 * q:.0f} mAh"
          f" (predicted worst factor {math.exp(w):.2f})")
    return t_o, q


def report(d0, t_o, q):
    print(f"4. verification: every table flown with start_offset {d0:g} m, hover_overhead {t_o:g} s,"
          f" capacity {1050 * q:.0f} mAh")
    res = run(make(d0, t_o, q))
    for name, r in res.items():
        print(f"   {name}: " + ex._summary_text(r))
    all_rs = ratios(res, "rmse") + ratios(res, "td") + ratios(res, "energy") + ratios(res, "time")
    print(f"   largest factor over every compared RMSE, TD, time and energy: {math.exp(worst(all_rs)):.2f}"
          f" (goal {ex.RATIO_GOAL:g}); every trend {'reproduced' if trends_ok(res) else 'NOT reproduced'}")
    print("   values for cpp/src/sim/simulation_setup.cpp:")
    print(f"     c.start_offset = {d0:g};  c.hover_overhead = {t_o:g};  v.battery.capacity = 1.05 * {q:.2f};")


def check() -> int:
    s = qp.simulation_setup("paper")
    q = s.vehicle.battery.capacity / NOMINAL_CAPACITY
    print(f"simulation_setup('paper') holds: start_offset {s.simulation.start_offset:g} m, hover_overhead"
          f" {s.simulation.hover_overhead:g} s, capacity {q:.2f} x 1050 mAh")
    report(s.simulation.start_offset, s.simulation.hover_overhead, q)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="fly every table with the values the C++ set-up holds and print the ratios")
    args = parser.parse_args(argv)
    if args.check:
        return check()
    t0 = time.perf_counter()
    d0 = calibrate_offset([1.5 + 0.125 * i for i in range(13)])
    t_o, q = calibrate_energy(d0, [2.5 * i for i in range(25)], [0.60 + 0.01 * i for i in range(41)])
    report(d0, t_o, q)
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
