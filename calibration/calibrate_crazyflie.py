"""Calibrates what the published figures leave open in the Crazyflie 2.0 presets, on the 20 real flights of
shared/samples/crazyflie/flown, and prints how well the battery model then predicts their voltage at landing, beside
a naive baseline, in sample and cross-validated (leave one flight out).

    python calibration/calibrate_crazyflie.py            # steps 1-3 (a few seconds)
    python calibration/calibrate_crazyflie.py --check    # step 3 alone, with the values the C++ presets hold

1. The power model, on Bitcraze's thrust-stand table (2015; crazyflie-firmware docs/functional-areas/
   pwm-to-thrust.md: current, thrust and voltage of a Crazyflie 2.0 on a power box): the drive's lumped efficiency
   (``motor_efficiency``, ``esc_efficiency`` = 1) and the rotor profile power (``profile_power_hover``) by linear least
   squares of P = V I = P_avionics + (kappa T v_h + P_0) / eta over the rows 17.3-46.0 g, the hover range of a
   27-40 g Crazyflie; P_avionics is the table's motors-off row, kappa = 1.15, the 45 mm rotors of the preset.
2. The battery, on the real flights, flown with the ``crazyflie2_decks`` vehicle (33 g, an estimate stated in
   vehicle.hpp): the pack's series resistance ``r0`` (cell, connector and power path) on [0.10, 0.40] Ohm, and the
   drive efficiency of step 1 scaled by [0.75, 1.25] (the flown mass and the stand's fixture are estimates, so the
   flights may move the hover power), both on a grid, minimising the mean over flights of each flight's trace MAE
   (the whole discharge, not the landing voltage that step 3 judges). The capacity (240 mAh), the OCV curve and the
   mass are not fitted.
3. The verdict: each flight predicted from its trajectory and its resting voltage at take-off only
   (quadpath.analysis.predict_voltage), its landing voltage (mean of the last second airborne) against the logged
   one; the mean absolute error of the model beside the baseline "V_landing = V_take-off - a - b x flight time"
   (a, b by least squares on the same flights); each also leave-one-flight-out: the fold's parameters (the model's
   r0 and efficiency, the baseline's a and b) fitted on the other 19 flights, the held-out flight predicted.

The flights are read with quadpath-analyze's CSV reader (100 Hz, no time column) and its airborne mask (z > 0.2 m).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

import quadpath as qp
from quadpath.analysis import voltage as pv
from quadpath.analysis.energy import vehicle_params

HERE = os.path.dirname(os.path.abspath(__file__))
FLOWN = os.path.join(HERE, "..", "..", "shared", "samples", "crazyflie", "flown")
RATE_HZ = 100.0  # MANIFEST.md: one row every 10 ms
VEHICLE = "crazyflie2_decks"

#: Bitcraze's thrust-stand table (2015): current [A], total thrust [g], voltage [V] (PWM 0 to 93.75 %).
BITCRAZE_2015 = [(0.24, 0.0, 4.01), (0.37, 1.6, 3.98), (0.56, 4.8, 3.95), (0.75, 7.9, 3.92), (0.94, 10.9, 3.88),
                 (1.15, 13.9, 3.84), (1.37, 17.3, 3.80), (1.59, 21.0, 3.76), (1.83, 24.4, 3.71), (2.11, 28.6, 3.67),
                 (2.39, 32.8, 3.65), (2.71, 37.3, 3.62), (3.06, 41.7, 3.56), (3.46, 46.0, 3.48), (3.88, 51.9, 3.40),
                 (4.44, 57.9, 3.30)]
HOVER_ROWS_G = (17.0, 47.0)
R0_GRID = np.round(np.arange(0.10, 0.4001, 0.01), 3)
EFFICIENCY_SCALE_GRID = np.round(np.arange(0.75, 1.2501, 0.05), 3)


def fit_power_table(power):
    """Step 1: (motor_efficiency, profile_power_hover, avionics_power, residuals [W]) from the Bitcraze table."""
    tab = np.array(BITCRAZE_2015)
    amps, grams, volts = tab.T
    watts = amps * volts
    thrust = grams * 1e-3 * 9.81
    avionics = float(watts[0])
    sel = (grams >= HOVER_ROWS_G[0]) & (grams <= HOVER_ROWS_G[1])
    area = power.rotor_count * math.pi * power.rotor_radius ** 2
    induced = power.induced_power_factor * thrust[sel] ** 1.5 / math.sqrt(2.0 * power.air_density * area)
    x = np.column_stack([induced, np.ones(np.count_nonzero(sel))])
    (inv_eta, p0_over_eta), *_ = np.linalg.lstsq(x, watts[sel] - avionics, rcond=None)
    resid = x @ np.array([inv_eta, p0_over_eta]) - (watts[sel] - avionics)
    return 1.0 / inv_eta, p0_over_eta / inv_eta, avionics, resid


def load_flights(vehicle, power):
    files = sorted((f for f in os.listdir(FLOWN) if f.startswith("Real_path_") and f.endswith(".csv")),
                   key=lambda f: int(f[len("Real_path_"):-4]))
    if not files:
        raise SystemExit(f"no flights in {FLOWN}")
    return [(f, pv.flight_inputs(os.path.join(FLOWN, f), vehicle, power, rate_hz=RATE_HZ)) for f in files]


def scaled(inputs, avionics, scale):
    """The inputs with the drive efficiency multiplied by ``scale``: P = P_av + (P - P_av) / scale (exact: the
    electrical power is the shaft power over the efficiency plus the avionics)."""
    if scale == 1.0:
        return inputs
    out = pv.FlightInputs(**{k: getattr(inputs, k) for k in inputs.__dataclass_fields__})
    out.power = avionics + (inputs.power - avionics) / scale
    return out


def grid_errors(flights, battery, avionics):
    """(trace MAE, landing error) of every flight for every (r0, scale) of the grid: arrays (n_r0, n_scale, n)."""
    n = len(flights)
    mae = np.empty((len(R0_GRID), len(EFFICIENCY_SCALE_GRID), n))
    land = np.empty_like(mae)
    for j, sc in enumerate(EFFICIENCY_SCALE_GRID):
        inputs = [scaled(fi, avionics, float(sc)) for _, fi in flights]
        for i, r0 in enumerate(R0_GRID):
            battery.r0 = float(r0)
            for k, fi in enumerate(inputs):
                p = pv.predict_from_inputs(fi, battery)
                mae[i, j, k] = p.mae_v
                land[i, j, k] = p.landing_error_v
    return mae, land


def best(mae, use):
    obj = mae[:, :, use].mean(axis=2)
    i, j = np.unravel_index(int(np.argmin(obj)), obj.shape)
    return i, j, float(obj[i, j])


def baseline(flights):
    """V_landing = V_take-off - a - b t_airborne: (in-sample |errors|, leave-one-out |errors|, a, b)."""
    v0 = np.array([fi.start_voltage for _, fi in flights])
    dur = np.array([fi.landing_s - fi.takeoff_s for _, fi in flights])
    vl = np.array([landing_logged(fi) for _, fi in flights])
    x = np.column_stack([np.ones(len(dur)), dur])
    y = v0 - vl
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    ins = np.abs(x @ coef - y)
    loo = np.empty(len(y))
    for k in range(len(y)):
        m = np.arange(len(y)) != k
        ck = np.linalg.lstsq(x[m], y[m], rcond=None)[0]
        loo[k] = abs(x[k] @ ck - y[k])
    return ins, loo, float(coef[0]), float(coef[1])


def landing_logged(fi):
    m = (fi.voltage_t >= fi.landing_s - pv.LANDING_WINDOW_S) & (fi.voltage_t <= fi.landing_s)
    v = fi.voltage[m]
    return float(np.mean(v[np.isfinite(v)]))


def report(flights, battery, avionics, eta0, r0, scale, mae=None, land=None):
    print(f"3. verdict on the {len(flights)} flights: r0 = {r0:.3f} Ohm, motor_efficiency = {eta0 * scale:.3f}"
          f" (vehicle {VEHICLE}, {1000 * qp.vehicle_preset(VEHICLE).mass:.0f} g; 240 mAh; Gandolfo OCV)")
    battery.r0 = r0
    print("   flight            airborne  V rest  SOC0   sag 5 s: logged  predicted   landing: logged  predicted"
          "   error   trace MAE")
    errs = []
    for name, fi in flights:
        p = pv.predict_from_inputs(scaled(fi, avionics, scale), battery)
        errs.append(p.landing_error_v)
        # the drop from the resting voltage to the mean of the first 5 s airborne: R0 I, what the trajectory
        # cannot show when it differs from flight to flight
        first = (p.t > p.takeoff_s) & (p.t <= p.takeoff_s + 5.0)
        sag_log = p.start_voltage - float(np.nanmean(p.logged[first]))
        sag_model = p.start_voltage - float(np.mean(p.predicted[first]))
        print(f"   {name:17} {p.landing_s - p.takeoff_s:7.1f} s {p.start_voltage:6.3f}  {100 * p.start_soc:4.0f} %"
              f"          {sag_log:6.3f}     {sag_model:6.3f}"
              f"           {p.logged_landing_v:6.3f}     {p.predicted_landing_v:6.3f}  {p.landing_error_v:+6.3f}"
              f"   {p.mae_v:6.3f} V")
    errs = np.abs(np.array(errs))
    b_ins, b_loo, a, b = baseline(flights)
    print(f"   baseline: V_landing = V_take-off - {a:.3f} V - {1000 * b:.2f} mV/s x flight time (least squares)")
    lines = [("battery model (r0, efficiency fitted)", float(np.mean(errs)), None),
             ("baseline (a, b fitted)", float(np.mean(b_ins)), float(np.mean(b_loo)))]
    if mae is not None:
        n = len(flights)
        loo = np.empty(n)
        for k in range(n):
            use = np.arange(n) != k
            i, j, _ = best(mae, use)
            loo[k] = abs(land[i, j, k])
        lines[0] = (lines[0][0], lines[0][1], float(np.mean(loo)))
    print("   landing-voltage mean absolute error     in sample   leave-one-flight-out")
    for label, ins, cv in lines:
        print(f"     {label:38} {1000 * ins:6.0f} mV   " + (f"{1000 * cv:6.0f} mV" if cv is not None else
                                                           "     - (--check: no refit)"))
    model_cv, base_cv = lines[0][2], lines[1][2]
    if model_cv is not None:
        better = "the battery model" if model_cv < base_cv else "the baseline"
        print(f"   cross-validated, {better} predicts the landing voltage better "
              f"({1000 * model_cv:.0f} mV against {1000 * base_cv:.0f} mV)")
    print(f"   MAE_model_in_sample_mV={1000 * lines[0][1]:.1f} MAE_baseline_in_sample_mV={1000 * lines[1][1]:.1f}"
          + (f" MAE_model_loo_mV={1000 * model_cv:.1f}" if model_cv is not None else "")
          + f" MAE_baseline_loo_mV={1000 * base_cv:.1f}")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="step 3 only, with the r0 and efficiency the C++ presets hold (no fit)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    vehicle, power = vehicle_params(VEHICLE)
    battery = qp.battery_preset(VEHICLE)
    eta_preset = power.motor_efficiency
    if args.check:
        print(f"presets hold: motor_efficiency {power.motor_efficiency:.3f}, profile_power_hover "
              f"{power.profile_power_hover:.3f} W, avionics {power.avionics_power:.3f} W, r0 {battery.r0:.3f} Ohm")
        flights = load_flights(vehicle, power)
        report(flights, battery, power.avionics_power, eta_preset, battery.r0, 1.0)
        print(f"({time.perf_counter() - t0:.1f} s)")
        return 0
    print("1. power model on Bitcraze's thrust-stand table (2015), rows "
          f"{HOVER_ROWS_G[0]:g}-{HOVER_ROWS_G[1]:g} g")
    eta, p0, avionics, resid = fit_power_table(power)
    print(f"   avionics_power = {avionics:.3f} W (motors off), motor_efficiency = {eta:.3f} (esc_efficiency 1), "
          f"profile_power_hover = {p0:.3f} W; residuals {resid.min():+.3f} to {resid.max():+.3f} W")
    power.motor_efficiency, power.profile_power_hover, power.avionics_power = eta, p0, avionics
    pm = qp.PowerModel(power)
    for name in ("crazyflie2", VEHICLE):
        vv = qp.vehicle_preset(name)
        print(f"   hover power of {name} ({1000 * vv.mass:.0f} g): {pm.hover_power(vv):.2f} W")
    print(f"2. battery on the real flights ({VEHICLE}): r0 on {R0_GRID[0]:.2f}-{R0_GRID[-1]:.2f} Ohm, efficiency x "
          f"{EFFICIENCY_SCALE_GRID[0]:g}-{EFFICIENCY_SCALE_GRID[-1]:g}")
    flights = load_flights(vehicle, power)
    mae, land = grid_errors(flights, battery, avionics)
    i, j, obj = best(mae, np.arange(len(flights)))
    r0, scale = float(R0_GRID[i]), float(EFFICIENCY_SCALE_GRID[j])
    edge = [n for n, (k, g) in (("r0", (i, R0_GRID)), ("efficiency", (j, EFFICIENCY_SCALE_GRID)))
            if k in (0, len(g) - 1)]
    print(f"   -> r0 = {r0:.3f} Ohm, efficiency x {scale:g} = motor_efficiency {eta * scale:.3f}; mean trace MAE "
          f"{1000 * obj:.0f} mV" + (f" (at the edge of the grid: {', '.join(edge)})" if edge else ""))
    report(flights, battery, avionics, eta, r0, scale, mae, land)
    print("   values for cpp/src/models (power.cpp crazyflie2_power_params, battery.cpp crazyflie2_battery_params):")
    print(f"     p.motor_efficiency = {eta * scale:.3f};  p.profile_power_hover = {p0:.3f};  p.r0 = {r0:.3f};")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
