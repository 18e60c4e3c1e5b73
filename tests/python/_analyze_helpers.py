"""Shared helpers of the analyzer tests: the sample folder and simulated flights."""
from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
#: CI has shared/ beside the clone: <repo>/../shared/samples
SHARED = REPO.parent / "shared"
SAMPLES = SHARED / "samples"
NAVDATA_MSG = SHARED / "reference" / "ardrone_autonomy_Navdata.msg"

# quadpath's own LCM types for the analyzer and the writers, whether quadpath runs from the checkout or
# from an installed wheel (where the node build installs them beside quadpath_msgs)
os.environ.setdefault("QUADPATH_LCM_TYPES", str(REPO / "lcm_types"))

needs_samples = pytest.mark.skipif(not SAMPLES.is_dir(), reason=f"shared samples folder absent: {SAMPLES}")
needs_navdata = pytest.mark.skipif(not NAVDATA_MSG.is_file(), reason=f"Navdata definition absent: {NAVDATA_MSG}")


@functools.cache
def kinematic_flight(shape: str = "ellipse", speed: float = 1.5, dt: float = 0.02, steps: int = 2000):
    """A flight of the core's controller under perfect velocity tracking (quadpath.simulate_kinematic),
    with a synthetic constant-current battery record (3S: voltage sagging linearly)."""
    import quadpath
    from quadpath.io.writers import record_from_kinematic

    path = quadpath.paths.from_spec(shape)
    c = quadpath.PathFollowingController(
        path, quadpath.ControllerConfig(profile=quadpath.SpeedProfileParams.constant(speed)))
    start = np.asarray(path.point_at(0.0).point) + np.array([0.3, -0.2, 0.0])
    r = quadpath.simulate_kinematic(c, np.array([*start, 1.2]), dt, steps)
    rec = record_from_kinematic(r, path)
    n = len(rec)
    rng = np.random.default_rng(7)
    rec.current = 4.6 + 0.3 * rng.standard_normal(n)
    rec.voltage = np.linspace(12.3, 11.4, n)
    rec.soc = 100.0 - np.cumsum(np.concatenate([[0.0], rec.current[:-1] * dt])) / 3.6 / 1050.0 * 100.0
    return path, rec


def record_metrics(path, rec) -> dict:
    """The simulator record's own metrics, computed directly from its arrays."""
    import quadpath

    d = quadpath.closest_points(path, rec.position)["distance"]
    td = float(np.linalg.norm(np.diff(rec.position, axis=0), axis=1).sum())
    out = {"distance_m": td, "rmse_m": float(np.sqrt(np.mean(d ** 2))), "max_error_m": float(d.max()),
           "airborne_s": float(rec.t[-1] - rec.t[0])}
    out["mean_speed_mps"] = td / out["airborne_s"]
    if rec.current is not None:
        out["energy_mah"] = float(np.trapezoid(rec.current, rec.t) / 3.6)
        out["energy_wh"] = float(np.trapezoid(rec.current * rec.voltage, rec.t) / 3600.0)
    return out


@functools.cache
def sim_flight(shape: str = "ellipse", speed: float = 1.5, duration: float = 40.0):
    """A closed-loop flight of the sim (vehicle dynamics, adaptation, power and battery models, issue 3)
    through ``quadpath.simulate``: (path, FlightRecord, the simulator's own metrics)."""
    import types

    import quadpath
    from quadpath.io.writers import record_from_simulation

    if not hasattr(quadpath, "simulate"):
        pytest.skip("quadpath.simulate (the sim, issue 3) is not in this build")
    path = quadpath.paths.from_spec(shape)
    res = quadpath.simulate(path, speed, duration=duration)
    m = res.metrics
    metrics = types.SimpleNamespace(time=m["time"], distance=m["distance"], mean_speed=m["mean_speed"],
                                    rmse=m["rmse"], consumed_soc=m["consumed_soc_percent"] / 100.0,
                                    consumed_energy=m["consumed_energy_wh"],
                                    consumed_charge=m["consumed_charge_mah"])
    return path, record_from_simulation(res.record, path), metrics
