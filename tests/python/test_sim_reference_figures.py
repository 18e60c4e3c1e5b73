"""The simulator's figures stay those it flew before the faster step (issue 25 item 1).

benchmarks/bench_sim.py's three 180 s hyperellipse flights (V_max = 3 m/s, 1 kHz step, the forced landing off):
the default set-up at 50 and 100 Hz and the paper's set-up at its 30 Hz. REFERENCE holds their metrics as the
simulator computed them at 1d9d3f6 (before the faster step), to the last digit; a faster step may change them only
within TOLERANCE, relative.
"""
from __future__ import annotations

import math

import pytest

import quadpath as q

TOLERANCE = 1e-9  # relative, on every stored metric
#: (name, set-up, controller rate [Hz] or None for the set-up's own), as in benchmarks/bench_sim.py.
CASES = (("default-50Hz", "default", 50.0), ("default-100Hz", "default", 100.0), ("paper-30Hz", "paper", None))
REFERENCE = {
    "default-50Hz": {"time": 180.00000000049542, "distance": 434.44780723834907, "rmse": 0.10934514034453989,
                     "true_rmse": 0.10934514034453989, "max_error": 0.19169035785490032,
                     "true_max_error": 0.19169035785490032, "consumed_energy": 2.7580902569025922,
                     "consumed_soc": 0.2233639667439946, "consumed_charge": 234.5321650811976,
                     "final_soc": 0.7766360332560054, "mean_power": 55.16180513790002},
    "default-100Hz": {"time": 180.00000000049542, "distance": 434.4520778192572, "rmse": 0.10946100571447001,
                      "true_rmse": 0.10946100571447001, "max_error": 0.19058374348613083,
                      "true_max_error": 0.19058374348613083, "consumed_energy": 2.7580608671978664,
                      "consumed_soc": 0.22336140409921001, "consumed_charge": 234.5294743041812,
                      "final_soc": 0.77663859590079, "mean_power": 55.161217343805504},
    "paper-30Hz": {"time": 180.0150000004955, "distance": 422.4169199404627, "rmse": 0.24465964306235854,
                   "true_rmse": 0.2383775509900032, "max_error": 2.37518984210945,
                   "true_max_error": 2.374999999989338, "consumed_energy": 2.970484320044016,
                   "consumed_soc": 0.3335249252699861, "consumed_charge": 255.64685521945756,
                   "final_soc": 0.6664750747300139, "mean_power": 54.03953032997698},
}


def fly(setup: str, rate):
    path = q.paths.hyperellipse()
    s = q.simulation_setup(setup)
    ctrl = q.PathFollowingController(path, q.ControllerConfig(profile=q.SpeedProfileParams(vmax=3.0)))
    vehicle = q.SimulatedVehicle(s.vehicle)
    cfg = s.simulation
    cfg.duration = 180.0
    cfg.dynamics_rate = 1000.0
    cfg.max_tracking_error = float("inf")
    if rate is not None:
        cfg.controller_rate = rate
    _, m = q.simulate_flight(ctrl, vehicle, cfg)
    return m


@pytest.mark.parametrize("name,setup,rate", CASES, ids=[c[0] for c in CASES])
def test_benchmark_flights_keep_their_figures(name, setup, rate):
    m = fly(setup, rate)
    assert m.stop_reason.name == "Duration"
    off = {k: (float(getattr(m, k)), ref) for k, ref in REFERENCE[name].items()
           if not math.isclose(float(getattr(m, k)), ref, rel_tol=TOLERANCE, abs_tol=0.0)}
    assert not off, f"{name}: metrics moved more than {TOLERANCE:g} relative (now, before): {off}"
