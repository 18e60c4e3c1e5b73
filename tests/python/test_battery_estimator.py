"""The battery model of issue 20 (items 1-3, 6): the Crazyflie firmware's OCV table, the in-flight estimator of the
core (quadpath._core.BatteryEstimator) against a constructed truth, the two prediction modes on a simulated and a
real flight, the cut-off as a verdict, and calibration/predict_crazyflie.py on the 20 real flights."""
import importlib.util
import math
import re

import numpy as np
import pytest
from _analyze_helpers import REPO, SAMPLES, needs_samples

import quadpath as qp
from quadpath import _core
from quadpath.analysis import PredictionError
from quadpath.analysis import voltage as pv

FLOWN = SAMPLES / "crazyflie" / "flown"
#: the estimator recovers a simulated pack's R0 within this [Ohm], its landing voltage within this [V]
R0_TOL = 0.02
LANDING_TOL_V = 0.03


def test_the_firmware_ocv_table_is_the_crazyflies_own():
    b = qp.battery_preset("crazyflie2_fw")
    assert list(_core.CRAZYFLIE_FIRMWARE_OCV_TABLE)[:10] == [3.00, 3.78, 3.83, 3.87, 3.89, 3.92, 3.96, 4.00, 4.04,
                                                              4.10]
    assert b.ocv_table_points == 11 and b.series_cells == 1 and b.capacity == pytest.approx(0.24)
    assert qp.cell_open_circuit_voltage(b, 0.5) == pytest.approx(3.92)
    assert _core.soc_from_open_circuit_voltage(b, 3.94) == pytest.approx(0.55)
    # the default pack keeps the polynomial
    assert qp.battery_preset("3s1050").ocv_table_points == 0
    assert qp.battery_from_spec("crazyflie2_fw").r0 == b.r0


def _synthetic(r0, soc0=0.8, seconds=60.0, dt=0.05):
    truth = qp.battery_preset("crazyflie2_fw")
    truth.r0 = r0
    truth.initial_soc = soc0
    bat = qp.Battery(truth)
    t = np.arange(0.0, seconds, dt)
    power = 7.5 * (1.0 + 0.1 * np.sin(2 * np.pi * 0.2 * t))
    r = bat.discharge_power(np.append(t, seconds), np.append(power, power[-1]))
    return power, np.asarray(r["voltage"])[1:]


def test_the_estimator_identifies_r0_and_forecasts_the_landing_of_a_known_pack():
    power, volts = _synthetic(0.26)
    assert volts.min() > 3.1  # the truth stays above the cut-off
    p = _core.BatteryEstimatorParams(r0_std=0.05, voltage_noise=0.02)
    est = _core.BatteryEstimator(p)
    est.reset(0.8, 0.2)  # the prior's R0, not this pack's
    half = len(power) // 2
    assert est.update_power_series(volts[:half], power[:half], 0.05) == _core.EstimatorStatus.Ok
    assert est.estimate.r0 == pytest.approx(0.26, abs=R0_TOL)
    f, trace = est.forecast(power[half:], 0.05)
    assert not f.empty
    assert f.final_voltage == pytest.approx(volts[-1], abs=LANDING_TOL_V)
    assert np.all(np.isfinite(trace))
    # the check can fail: the prior's R0 forecast from the start misses the landing by far more
    est.reset(0.8, 0.2)
    g, _ = est.forecast(power, 0.05)
    assert abs(g.final_voltage - volts[-1]) > 3 * LANDING_TOL_V


def test_reaching_the_cut_off_is_a_verdict_never_a_voltage():
    est = _core.BatteryEstimator(_core.BatteryEstimatorParams())
    est.reset(0.1, 0.2)
    f, trace = est.forecast(np.full(4000, 8.7), 0.05)
    assert f.empty and math.isnan(f.final_voltage) and 0 < f.empty_after < 200
    ok = trace[np.isfinite(trace)]
    assert len(ok) and ok.min() >= 3.0  # no voltage below the cut-off is returned
    assert np.isnan(trace[-1])
    assert pv._volts_or_verdict(math.nan, 12.3, 3.0) == "empty at t = 12.3 s, below cut-off (3.00 V)"


def _flight_csv(tmp_path, r0, seconds=60.0):
    """A Crazyflie flight of quadpath's simulator with the firmware-OCV pack of resistance r0 as a CSV, and the
    voltage its pack would read at rest before take-off with the avionics on (their power over the voltage
    through R0 + R_1, as voltage.rest_current counts it)."""
    b = qp.battery_preset("crazyflie2_fw")
    b.r0 = r0
    b.initial_soc = 0.8
    r = qp.simulate(qp.paths.from_spec("helix"), 1.0, setup="crazyflie2_decks", battery=b, duration=seconds)
    rec = r.record
    ocv = qp.cell_open_circuit_voltage(b, 0.8)
    avionics = qp.power_preset("crazyflie2_decks").avionics_power
    rest = ocv
    for _ in range(20):  # V = OCV - (R0 + R_1) P_av / V
        rest = ocv - (b.r0 + b.rc_resistance[0]) * avionics / rest
    f = tmp_path / "sim_fw.csv"
    with open(f, "w") as fh:
        fh.write("time,x,y,z,voltage\n")
        for row in rec[["time", "x", "y", "z", "voltage_v"]].itertuples(index=False):
            fh.write("%.4f,%.5f,%.5f,%.5f,%.6f\n" % tuple(row))
    return f, rec, rest


def test_in_flight_replay_recovers_a_simulated_packs_resistance_and_landing(tmp_path):
    f, rec, rest = _flight_csv(tmp_path, r0=0.27)
    s = pv.predict_voltage_at(f, 30.0, vehicle="crazyflie2_decks", battery="crazyflie2_fw", start_voltage=rest)
    inf, bf = s["in_flight"], s["before_flight"]
    assert inf["r0"] == pytest.approx(0.27, abs=R0_TOL)
    # the SOC within 5 %: the resting voltage is corrected for the avionics' current with the prior's R0 (0.2 Ohm,
    # not this pack's), a few per cent of SOC on the flat of the firmware's table
    at = s["takeoff_s"] + 30.0
    assert inf["soc"] == pytest.approx(float(np.interp(at, rec["time"], rec["soc"])), abs=0.05)
    logged = s["logged_landing_v"]
    assert abs(inf["landing_v"] - logged) < LANDING_TOL_V, s
    # before flight, the prior's 0.20 Ohm cannot know this pack: it lands higher
    assert bf["landing_v"] - logged > 2 * abs(inf["landing_v"] - logged)
    text = pv.in_flight_text(s)
    assert "in flight at 30 s after take-off" in text and "before-flight baseline" in text
    assert "remaining" in text
    with pytest.raises(PredictionError, match="after landing"):
        pv.predict_voltage_at(f, 1e4, vehicle="crazyflie2_decks", battery="crazyflie2_fw", start_voltage=rest)


@needs_samples
def test_both_modes_on_a_real_flight_and_the_cut_off_as_a_verdict():
    s = pv.predict_voltage_at(FLOWN / "Real_path_7.csv", 20.0, rate_hz=100)
    inf = s["in_flight"]
    assert 3.0 < s["logged_landing_v"] < 3.6
    assert math.isfinite(inf["landing_v"]) and abs(inf["landing_v"] - s["logged_landing_v"]) < 0.3
    lo, hi = s["before_flight"]["interval_v"]
    assert lo <= s["before_flight"]["landing_v"] <= hi
    assert 0.05 < inf["r0"] < 0.6 and inf["remaining_distance_m"] > 0
    # the same flight from a nearly empty resting voltage: empty before landing, said as a verdict
    low = pv.predict_voltage_at(FLOWN / "Real_path_7.csv", 20.0, rate_hz=100, start_voltage=3.70)
    assert math.isnan(low["before_flight"]["landing_v"])
    assert "below cut-off" in pv.in_flight_text(low)


def _load(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "calibration" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@needs_samples
def test_the_calibration_prints_the_horizon_table_and_gives_the_presets_values(capsys):
    """calibration/predict_crazyflie.py: every horizon's MAE of the model and the baselines, in sample and
    leave-one-flight-out; its fitted values are the ones the preset and voltage.py hold. Which wins is reported,
    not asserted."""
    assert _load("predict_crazyflie").main(["--no-plan"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"p\.r0 = (\S+);  p\.rc_resistance = \{(\S+), 0\.0\};  p\.rc_time_constant = \{(\S+), 100\.0\};",
                  out)
    assert m, out
    r0, r1, tau = (float(x) for x in m.groups())
    b = qp.battery_preset("crazyflie2_fw")
    assert (b.r0, b.rc_resistance[0], b.rc_time_constant[0]) == (
        pytest.approx(r0, abs=5e-4), pytest.approx(r1, abs=5e-4), pytest.approx(tau))
    m = re.search(r"ResistancePrior\((\S+), (\S+), (\S+), (\S+), \.\.\.\);  CRAZYFLIE2_LINE = \((\S+), (\S+)\)", out)
    assert m, out
    prior = [float(x) for x in m.groups()[:4]]
    p = pv.CRAZYFLIE2_R0_PRIOR
    assert [p.mean, p.std, p.low, p.high] == pytest.approx(prior, abs=5e-4)
    assert list(pv.CRAZYFLIE2_LINE) == pytest.approx([float(m.group(5)), float(m.group(6))], abs=5e-5)
    line = next(x for x in out.splitlines() if "model_before_in=" in x)
    figures = dict((k, float(v)) for k, v in re.findall(r"(\w+)=([-\d.]+)", line))
    for key in ("before", "takeoff", "25pct", "50pct", "75pct"):
        for mode in ("in", "loo"):
            assert 0 < figures[f"model_{key}_{mode}"] < 1000
            assert 0 < figures[f"line_before_{key}_{mode}"] < 1000
    for key in ("25pct", "50pct", "75pct"):
        assert 0 < figures[f"line_inflight_{key}_loo"] < 1000
    with capsys.disabled():
        print("\npredict_crazyflie.py horizon table:\n" + "\n".join(
            x for x in out.splitlines() if "MAE" in x or " | " in x or "leave-one-flight-out," in x))
