"""The battery model of issue 20 on the 20 real Crazyflie 2.0 flights of shared/samples/crazyflie/flown: what it
identifies per flight, what it fits once for the pack, and how well its two prediction modes predict the landing
voltage beside the straight-line baselines, at take-off and at 25, 50 and 75 % of each flight, in sample and
leave-one-flight-out; then quadpath-plan's verdict on the 20 missions.

    python calibration/predict_crazyflie.py            # steps 1-5 (a minute on a 2-core machine)
    python calibration/predict_crazyflie.py --no-plan  # steps 1-4

The pack is the "crazyflie2_fw" preset (battery.hpp crazyflie2_fw_battery_params): 1S, 240 mAh (no fade: stated),
the Crazyflie firmware's own OCV table (bat671723HS25C of bitcraze/crazyflie-firmware src/hal/src/pm_stm32f4.c,
4.20 V at 100 % added [E]), no temperature term. The power is the crazyflie2_decks power model (vehicle.hpp,
power.hpp; calibration/calibrate_crazyflie.py step 1) along the flown trajectory (quadpath.analysis.voltage).
The resting voltage is read with the avionics on: it is the OCV less the avionics' current (their motors-off power,
Bitcraze's thrust-stand table, over the voltage) through R0 + R_1.

1. R0 per flight, from the sag when the power steps to hover at take-off (voltage.take_off_resistance: the mean
   voltage of the first TAKEOFF_WINDOW_S airborne against the OCV at rest, over the current then).
2. The RC branch (R_1, tau_1) of the pack, once for all flights: on a grid, the before-flight forecast of each
   flight with its own R0 of step 1, minimising the mean over flights of the trace MAE (the whole discharge, not
   the landing voltage step 4 judges).
3. The before-flight prior on R0: the mean, spread and 10-90 % range of the flights' R0.
4. The horizon table. Before flight: the trajectory and the resting voltage only, R0 = the prior's mean (the
   interval: its 10-90 % R0), against the straight line in time "V_landing = V_rest - a - b x airborne time" fitted
   on the calibration flights. In flight, at take-off + TAKEOFF_WINDOW_S (the sag seen) and at 25, 50, 75 % of the
   airborne time: the core's BatteryEstimator (EKF over SOC, R0, V_1) fed the voltage logged so far, then its
   forecast over the rest of the trajectory, against the straight line through the voltage logged so far. The
   landing voltage is the mean of the last LANDING_WINDOW_S airborne. A forecast that reaches the cut-off is a
   verdict, "empty"; for the MAE it counts as landing at the cut-off voltage, and the verdicts are counted.
   Leave-one-flight-out: steps 1-3 and the line's (a, b) refitted on the other 19, the held-out flight predicted.
5. quadpath-plan (quadpath.plan) on each flight's mission (shared/samples/crazyflie/planned/Trajectories_N.csv), at
   a constant speed = the mission's length over the flight's airborne time (the drone's own controller flew it, at
   its own pace: the plan takes as long), from its resting voltage (the SOC of the estimator's
   reset_from_rest, with the prior's R0), the reserve being the cut-off only (min_soc 0): FITS / DOES NOT FIT and
   the predicted landing voltage beside the logged one.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

import quadpath as qp
from quadpath import _core
from quadpath.analysis import voltage as pv
from quadpath.analysis.energy import vehicle_params

HERE = os.path.dirname(os.path.abspath(__file__))
SAMPLES = os.path.join(HERE, "..", "..", "shared", "samples", "crazyflie")
FLOWN = os.path.join(SAMPLES, "flown")
PLANNED = os.path.join(SAMPLES, "planned")
RATE_HZ = 100.0  # MANIFEST.md: one row every 10 ms
VEHICLE = "crazyflie2_decks"
BATTERY = "crazyflie2_fw"
HORIZONS = (0.25, 0.50, 0.75)
R1_GRID = np.round(np.arange(0.0, 0.5001, 0.025), 3)
TAU1_GRID = np.array([10.0, 30.0, 60.0, 120.0, 200.0, 300.0, 500.0, 800.0, 1200.0, 2000.0])
#: The estimator's noise figures (stated, not fitted): one 50 ms step's voltage [V] (the Crazyflie's reading
#: scatters +-50 mV under load, and the power along the trajectory is a model), R0 drift [Ohm/sqrt(s)].
NOISE = dict(voltage_noise=0.05, r0_random_walk=1e-3, soc_std=0.05)


def load_flights(vehicle, power):
    files = sorted((f for f in os.listdir(FLOWN) if f.startswith("Real_path_") and f.endswith(".csv")),
                   key=lambda f: int(f[len("Real_path_"):-4]))
    if not files:
        raise SystemExit(f"no flights in {FLOWN}")
    out = []
    for f in files:
        fi = pv.flight_inputs(os.path.join(FLOWN, f), vehicle, power, rate_hz=RATE_HZ)
        out.append((f, fi, pv.model_grid(fi)))
    return out


def with_rc(battery, r1, tau1, r0=None):
    b = qp.battery_preset(BATTERY)
    b.rc_resistance = [float(r1), 0.0]
    b.rc_time_constant = [float(tau1), 100.0]
    if r0 is not None:
        b.r0 = float(r0)
    return b


def trace_mae(fi, g, battery, r0, avionics):
    prior = pv.ResistancePrior(r0, 0.01, r0, r0)
    bf = pv.before_flight(fi, battery, prior, avionics_power=avionics, grid=g)
    ok = np.isfinite(g.voltage)
    pred = np.where(np.isfinite(bf.predicted), bf.predicted, battery.cutoff_cell_voltage)
    return float(np.mean(np.abs(pred[ok] - g.voltage[ok])))


def grid_fit(flights, avionics):
    """R0 of every flight (step 1) and its trace MAE (step 2) for every (R_1, tau_1) of the grid."""
    n = len(flights)
    r0 = np.empty((len(R1_GRID), len(TAU1_GRID), n))
    mae = np.empty_like(r0)
    for i, r1 in enumerate(R1_GRID):
        for j, tau in enumerate(TAU1_GRID):
            b = with_rc(None, r1, tau)
            for k, (_, fi, g) in enumerate(flights):
                i_rest = pv.rest_current(fi, avionics)
                try:
                    r0[i, j, k] = pv.take_off_resistance(fi, b, i_rest)
                except pv.PredictionError:  # no take-off in the log (airborne from its start)
                    r0[i, j, k] = math.nan
            known = r0[i, j][np.isfinite(r0[i, j])]
            for k, (_, fi, g) in enumerate(flights):
                rk = r0[i, j, k] if math.isfinite(r0[i, j, k]) else float(np.mean(known))
                mae[i, j, k] = trace_mae(fi, g, b, rk, avionics)
    return r0, mae


def pick(mae, use):
    obj = mae[:, :, use].mean(axis=2)
    i, j = np.unravel_index(int(np.argmin(obj)), obj.shape)
    return int(i), int(j), float(obj[i, j])


def line_fit(flights, use):
    x = np.array([[1.0, fi.landing_s - fi.takeoff_s] for _, fi, _ in flights])
    y = np.array([fi.start_voltage - pv._logged_landing(fi) for _, fi, _ in flights])
    a, b = np.linalg.lstsq(x[use], y[use], rcond=None)[0]
    return float(a), float(b)


def predict_all(fi, g, battery, prior, line, avionics, cutoff):
    """Landing-voltage predictions of one flight: {horizon: (model, model_empty, in-flight line, before line)}."""
    out = {}
    bf = pv.before_flight(fi, battery, prior, avionics_power=avionics, grid=g, **NOISE)
    before_line = pv.line_before_flight(fi, line)
    out["before"] = (bf.landing_v, bf, math.nan, before_line)
    air = fi.landing_s - fi.takeoff_s
    for name, at in [("takeoff", fi.takeoff_s + pv.TAKEOFF_WINDOW_S)] + [
            (f"{int(100 * h)}%", fi.takeoff_s + h * air) for h in HORIZONS]:
        r = pv.in_flight(fi, battery, at, prior, avionics_power=avionics, grid=g, **NOISE)
        out[name] = (r.landing_v, r, r.line_landing_v, before_line)
    return out


def err(pred, logged, cutoff):
    """|error| with an empty verdict counted as landing at the cut-off."""
    return abs((pred if math.isfinite(pred) else cutoff) - logged)


def run(flights, avionics, r0g, maeg, use_all=True):
    n = len(flights)
    cutoff = qp.battery_preset(BATTERY).cutoff_cell_voltage
    results = {"in": [], "loo": []}
    for mode in ("in", "loo"):
        for k in range(n):
            use = np.arange(n) if mode == "in" else np.flatnonzero(np.arange(n) != k)
            i, j, _ = pick(maeg, use)
            b = with_rc(None, R1_GRID[i], TAU1_GRID[j])
            rs = r0g[i, j, use]
            prior = pv.ResistancePrior.from_flights(rs[np.isfinite(rs)], "calibration flights")
            b.r0 = prior.mean
            line = line_fit(flights, use)
            _, fi, g = flights[k]
            results[mode].append(predict_all(fi, g, b, prior, line, avionics, cutoff))
    return results


def table(flights, results, cutoff):
    logged = np.array([pv._logged_landing(fi) for _, fi, _ in flights])
    rows = [("before flight (take-off)", "before"), (f"take-off + {pv.TAKEOFF_WINDOW_S:g} s (sag seen)", "takeoff")] + [
        (f"{int(100 * h)} % of the flight", f"{int(100 * h)}%") for h in HORIZONS]
    print("   landing-voltage MAE [mV]       model   baseline: before-flight line   in-flight line   model "
          "empty   (in sample | leave-one-flight-out)")
    figures = {}
    for label, key in rows:
        cells = []
        for mode in ("in", "loo"):
            r = results[mode]
            m = np.mean([err(r[k][key][0], logged[k], cutoff) for k in range(len(logged))])
            bl = np.mean([err(r[k][key][3], logged[k], cutoff) for k in range(len(logged))])
            il = [r[k][key][2] for k in range(len(logged))]
            il = np.mean([err(x, logged[k], cutoff) for k, x in enumerate(il)]) if all(
                math.isfinite(x) for x in il) else math.nan
            empty = sum(not math.isfinite(r[k][key][0]) for k in range(len(logged)))
            cells.append((m, bl, il, empty))
            tag = f"{key.replace('%', 'pct')}_{mode}"
            figures[f"model_{tag}"] = 1000 * m
            figures[f"line_before_{tag}"] = 1000 * bl
            if math.isfinite(il):
                figures[f"line_inflight_{tag}"] = 1000 * il
        (m, bl, il, e), (m2, bl2, il2, e2) = cells
        fmt = lambda x: "   -" if not math.isfinite(x) else f"{1000 * x:4.0f}"  # noqa: E731
        print(f"   {label:30} {fmt(m)} | {fmt(m2)}        {fmt(bl)} | {fmt(bl2)}             {fmt(il)} | "
              f"{fmt(il2)}      {e:2d} | {e2:2d}")
    return figures


def verdicts(figures):
    for key, label in [("before", "before flight"), ("takeoff", "at take-off (sag seen)")] + [
            (f"{int(100 * h)}%", f"at {int(100 * h)} %") for h in HORIZONS]:
        key = key.replace("%", "pct")
        m = figures[f"model_{key}_loo"]
        base = [figures[f"line_before_{key}_loo"]] + ([figures[f"line_inflight_{key}_loo"]]
                                                      if f"line_inflight_{key}_loo" in figures else [])
        best = min(base)
        word = "beats" if m < best else "does NOT beat"
        print(f"   leave-one-flight-out, {label}: the model ({m:.0f} mV) {word} the best baseline ({best:.0f} mV)")


def plan_table(flights, battery, prior, avionics):
    print("   flight            mission      logged: airborne  distance  landing   plan: time  distance  verdict"
          "      landing   error")
    rows = []
    for name, fi, g in flights:
        n = int(name[len("Real_path_"):-4])
        mission = os.path.join(PLANNED, f"Trajectories_{n}.csv")
        air = fi.landing_s - fi.takeoff_s
        dist = float(fi.travelled[-1])
        speed = qp.paths.from_spec(mission).length / air  # the mission flown in the flight's airborne time
        est = _core.BatteryEstimator(pv.estimator_params(battery, prior, pv.rest_current(fi, avionics)))
        est.reset_from_rest(fi.start_voltage)
        soc0 = float(est.estimate.soc)
        b = with_rc(None, battery.rc_resistance[0], battery.rc_time_constant[0], prior.mean)
        try:
            p = qp.plan(mission, profile="constant", speed=speed, setup=VEHICLE, battery=b, start_soc=soc0,
                        min_soc=0.0)
            fits = "FITS" if p.fits else "DOES NOT FIT"
            vland = p.final_voltage
            line = (f"   {name:17} {os.path.basename(mission):22} {air:6.1f} s  {dist:6.1f} m  "
                    f"{pv._logged_landing(fi):.3f} V   {p.time:6.1f} s  {p.distance:6.1f} m  {fits:12} "
                    f"{vland:.3f} V  {vland - pv._logged_landing(fi):+.3f}")
            rows.append((name, p.fits, vland, pv._logged_landing(fi)))
        except Exception as e:  # noqa: BLE001 - reported per flight
            line = f"   {name:17} {os.path.basename(mission):22} plan failed: {e}"
            rows.append((name, False, math.nan, pv._logged_landing(fi)))
        print(line)
    n_fit = sum(1 for r in rows if r[1])
    e = [abs(r[2] - r[3]) for r in rows if math.isfinite(r[2])]
    print(f"   {n_fit} of {len(rows)} missions FIT; landing voltage MAE of the plan {1000 * np.mean(e):.0f} mV")
    print(f"   PLAN_FITS={n_fit} PLAN_ROWS={len(rows)}")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--no-plan", action="store_true", help="steps 1-4 only (no quadpath-plan table)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    vehicle, power = vehicle_params(VEHICLE)
    avionics = power.avionics_power
    cutoff = qp.battery_preset(BATTERY).cutoff_cell_voltage
    flights = load_flights(vehicle, power)
    print(f"pack {BATTERY}: 1S 240 mAh, the Crazyflie firmware's OCV table (bat671723HS25C, pm_stm32f4.c); power "
          f"model {VEHICLE} ({1000 * vehicle.mass:.0f} g), avionics {avionics:.3f} W at rest")
    r0g, maeg = grid_fit(flights, avionics)
    i, j, obj = pick(maeg, np.arange(len(flights)))
    r1, tau1 = float(R1_GRID[i]), float(TAU1_GRID[j])
    edge = [nm for nm, (k, gr) in (("R_1", (i, R1_GRID)), ("tau_1", (j, TAU1_GRID))) if k in (0, len(gr) - 1)]
    r0 = r0g[i, j]
    print("1. R0 per flight from the take-off sag (with the RC branch of step 2)")
    for (name, fi, _), r in zip(flights, r0):
        m = (fi.voltage_t >= fi.takeoff_s) & (fi.voltage_t < fi.takeoff_s + pv.TAKEOFF_WINDOW_S)
        print(f"   {name:17} rest {fi.start_voltage:.3f} V, first {pv.TAKEOFF_WINDOW_S:g} s airborne "
              f"{np.nanmean(fi.voltage[m]):.3f} V -> " + (f"R0 {r:.3f} Ohm" if math.isfinite(r) else
              "no take-off in the log (airborne from its first sample): not in the prior"))
    print(f"2. RC branch on R_1 {R1_GRID[0]:g}-{R1_GRID[-1]:g} Ohm x tau_1 {TAU1_GRID[0]:g}-{TAU1_GRID[-1]:g} s: "
          f"R_1 = {r1:.3f} Ohm, tau_1 = {tau1:g} s; mean trace MAE {1000 * obj:.0f} mV"
          + (f" (at the edge of the grid: {', '.join(edge)})" if edge else ""))
    known = r0[np.isfinite(r0)]
    prior = pv.ResistancePrior.from_flights(known, f"{len(known)} flights")
    print(f"3. prior on R0 ({len(known)} flights with a take-off): mean {prior.mean:.3f} Ohm, std {prior.std:.3f} "
          f"Ohm, 10-90 % {prior.low:.3f}-{prior.high:.3f} Ohm (min {known.min():.3f}, max {known.max():.3f})")
    a, b = line_fit(flights, np.arange(len(flights)))
    print(f"4. horizons; before-flight line V_landing = V_rest - {a:.3f} V - {1000 * b:.2f} mV/s x airborne time; "
          f"estimator noise {NOISE}")
    results = run(flights, avionics, r0g, maeg)
    figures = table(flights, results, cutoff)
    verdicts(figures)
    print("   " + " ".join(f"{k}={v:.1f}" for k, v in figures.items()))
    print("   per flight (in sample): logged landing, before flight [interval], in flight at 25/50/75 %")
    for k, (name, fi, _) in enumerate(flights):
        r = results["in"][k]
        bf = r["before"][1]
        lo, hi = bf.interval_v

        def v(x):
            return f"{x:.3f}" if math.isfinite(x) else "empty"
        print(f"   {name:17} {pv._logged_landing(fi):.3f} V   {v(bf.landing_v)} [{v(lo)}, {v(hi)}]   "
              + "  ".join(v(r[f'{int(100 * h)}%'][0]) for h in HORIZONS))
    print("   values for cpp/src/models/battery.cpp crazyflie2_fw_battery_params and voltage.py:")
    print(f"     p.r0 = {prior.mean:.3f};  p.rc_resistance = {{{r1:.3f}, 0.0}};  p.rc_time_constant = {{{tau1:g}, 100.0}};")
    print(f"     CRAZYFLIE2_R0_PRIOR = ResistancePrior({prior.mean:.3f}, {prior.std:.3f}, {prior.low:.3f}, "
          f"{prior.high:.3f}, ...);  CRAZYFLIE2_LINE = ({a:.3f}, {b:.5f})")
    if not args.no_plan:
        print("5. quadpath-plan on the 20 missions (constant speed = mission length / the flight's airborne time, its "
              "resting voltage, reserve = the cut-off)")
        bb = with_rc(None, r1, tau1, prior.mean)
        plan_table(flights, bb, prior, avionics)
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
