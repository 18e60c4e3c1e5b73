"""Travelled distance and speed that count motion, not the estimate's noise (issue 19 item 1).

Ground truth constructed here: a flight of known length (an analytic track, its length integrated at 20 kHz),
sampled at 100 Hz as an estimator logs it (a few mm of white noise, then quantised to 1 cm as a Crazyflie logs
it), written as CSV, ULog and MCAP by the real writers, and analysed. Also the 20 real Crazyflie flights, against
the length of their waypoint polygon (a lower bound on the flown length)."""
from __future__ import annotations

import numpy as np
import pytest
from _analyze_helpers import SAMPLES, needs_samples
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.analysis.metrics import airborne_intervals, position_noise, track_motion

#: What the issue asks: TD and mean speed within 5 % of the truth.
kTolTdRel = 0.05
#: The quantum and the noise of the estimate.
QUANTUM_M = 0.01
NOISE_M = 0.004


def _ellipse_track(a: float, b: float, speed: float, duration: float, rate: float, z: float = 1.0):
    """(t, position (N, 3), world velocity (N, 3), true length [m]) of an ellipse flown at a constant speed."""
    # arc length parametrisation from a dense polyline of the ellipse
    th = np.linspace(0.0, 2 * np.pi, 200_001)
    pts = np.column_stack([a * np.cos(th), b * np.sin(th)])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    per = s[-1]
    t = np.arange(0.0, duration, 1.0 / rate)
    along = (speed * t) % per
    thi = np.interp(along, s, th)
    p = np.column_stack([a * np.cos(thi), b * np.sin(thi), np.full(len(t), z)])
    tang = np.column_stack([-a * np.sin(thi), b * np.cos(thi)])
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    v = np.column_stack([speed * tang, np.zeros(len(t))])
    return t, p, v, speed * (t[-1] - t[0])


def _noisy(p: np.ndarray, rng, noise: float = NOISE_M, quantum: float = QUANTUM_M) -> np.ndarray:
    q = p + noise * rng.standard_normal(p.shape)
    return np.round(q / quantum) * quantum if quantum else q


def _motion(t, p):
    return track_motion(t, p, airborne_intervals(t, np.ones(len(t), dtype=bool)))


@pytest.mark.parametrize("a,b,speed", [(1.0, 0.6, 0.5), (8.0, 4.0, 1.5), (40.0, 20.0, 10.0)],
                         ids=["crazyflie-like 0.5 m/s", "paper ellipse 1.5 m/s", "fast 10 m/s"])
def test_quantised_noisy_positions_give_the_true_distance(a, b, speed, rng):
    t, p, _v, truth = _ellipse_track(a, b, speed, 60.0, 100.0)
    raw = float(np.linalg.norm(np.diff(_noisy(p, rng), axis=0), axis=1).sum())
    m = _motion(t, _noisy(p, rng))
    assert m.distance_m == pytest.approx(truth, rel=kTolTdRel)
    if speed < 1.0:
        assert m.method["method"] == "smoothed"
    if m.method["method"] == "smoothed":  # the error bound the method states covers its actual error
        assert abs(m.distance_m - truth) <= m.method["bound_m"]
    else:  # 10 m/s at 100 Hz: 10 cm between samples, the noise is summed as well as not
        assert speed > 5.0
    if speed < 1.0:  # what the raw sum gave: the noise summed as flight
        assert raw > 1.3 * truth


def test_a_clean_high_rate_log_is_summed_as_logged(rng):
    t, p, _v, truth = _ellipse_track(8.0, 4.0, 1.5, 30.0, 1000.0)
    m = _motion(t, p)
    assert m.method["method"] == "as logged"
    assert m.distance_m == pytest.approx(truth, rel=1e-4)  # the polyline of the exact track


def test_a_clean_log_with_float_noise_stays_unbiased(rng):
    t, p, _v, truth = _ellipse_track(8.0, 4.0, 2.0, 30.0, 200.0)
    m = _motion(t, _noisy(p, rng, noise=2e-4, quantum=0.0))
    assert m.distance_m == pytest.approx(truth, rel=0.01)


def test_a_noisy_hover_travels_almost_nothing(rng):
    t = np.arange(0.0, 60.0, 0.01)
    p = np.column_stack([0.3 + 0.0 * t, -0.2 + 0.0 * t, 1.0 + 0.0 * t])
    noisy = _noisy(p + 0.001 * np.sin(2 * np.pi * 0.05 * t)[:, None], rng)
    raw = float(np.linalg.norm(np.diff(noisy, axis=0), axis=1).sum())
    m = _motion(t, noisy)
    assert raw > 10.0  # what summing the noise gave
    assert m.distance_m < 0.5


def test_noise_and_grid_are_measured(rng):
    t, p, _v, _truth = _ellipse_track(8.0, 4.0, 1.5, 30.0, 100.0)
    sigma, q = position_noise(t, _noisy(p, rng))
    assert q == pytest.approx(QUANTUM_M, rel=1e-6)
    assert 0.5 * NOISE_M < sigma < 3.0 * NOISE_M * np.sqrt(3)
    sigma, q = position_noise(t, p)
    assert q == 0.0 and sigma < 1e-4


def _record(t, p, v, rng):
    from quadpath.io.writers import FlightRecord

    yaw = np.arctan2(v[:, 1], v[:, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    vb = np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]])
    vb += 0.02 * rng.standard_normal(vb.shape)
    return FlightRecord(t=t, position=_noisy(p, rng), yaw=yaw, velocity_body=vb, yaw_rate=np.zeros(len(t)))


@pytest.mark.parametrize("fmt", ["csv", "ulog", "mcap-ros2"])
def test_written_logs_give_the_true_distance_and_mean_speed(tmp_path, fmt, rng):
    t, p, v, truth = _ellipse_track(1.0, 0.6, 0.5, 60.0, 100.0)
    rec = _record(t, p, v, rng)
    if fmt == "csv":
        f = tmp_path / "flight.csv"
        np.savetxt(f, np.column_stack([rec.position, np.full(len(t), 4.0)]), delimiter=",", fmt="%.2f",
                   header="x_estimate,y_estimate,z_estimate,battery_voltage", comments="")
        opt = AnalyzeOptions(rate_hz=100.0)
    elif fmt == "ulog":
        from quadpath.io.autopilot_writers import record_to_ulog

        f = record_to_ulog(rec, tmp_path / "flight.ulg")
        opt = AnalyzeOptions()
    else:
        from quadpath.io.writers import write_log

        f = write_log(rec, tmp_path / "flight.mcap", fmt)
        opt = AnalyzeOptions()
    keep: dict = {}
    r = analyze_file(str(f), opt, keep=keep)
    assert r["exit_code"] == 0, r.get("error")
    m = r["metrics"]
    assert m["distance_m"] == pytest.approx(truth, rel=kTolTdRel)
    assert m["mean_speed_mps"] == pytest.approx(0.5, rel=kTolTdRel)
    assert m["distance_method"]["method"] == "smoothed"


@needs_samples
def test_real_crazyflie_flights_against_their_waypoint_polygons():
    """TD between 1.0x and 1.4x the polygon (a lower bound on the flown length: the vehicle flew through the
    waypoints at about 0.1 m RMSE), and the mean speed (TD / time) agrees with the speed trace within 10 %."""
    ratios = []
    for n in range(1, 21):
        flown = SAMPLES / "crazyflie" / "flown" / f"Real_path_{n}.csv"
        wp = np.loadtxt(SAMPLES / "crazyflie" / "planned" / f"Trajectories_{n}.csv", delimiter=",", skiprows=1)
        polygon = float(np.linalg.norm(np.diff(wp, axis=0), axis=1).sum())
        keep: dict = {}
        r = analyze_file(str(flown), AnalyzeOptions(rate_hz=100.0), keep=keep)
        assert r["exit_code"] == 0, r.get("error")
        m, fl = r["metrics"], keep["flight"]
        ratios.append(m["distance_m"] / polygon)
        trace = float(np.nanmean(fl.speed[fl.airborne]))
        assert m["mean_speed_mps"] == pytest.approx(trace, rel=0.10), n
        assert m["mean_speed_mps"] <= m["max_speed_mps"]
    assert min(ratios) >= 1.0 and max(ratios) <= 1.4, np.round(ratios, 2)
