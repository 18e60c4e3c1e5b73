"""The AR.Drone models, the navdata measurement and the dead reckoning, through the bindings."""
import math

import numpy as np
import pytest

import quadpath as q


def _hover(preset):
    v = q.Vehicle(q.vehicle_preset(preset))
    v.reset_hover([0.0, 0.0, 1.0, 0.0])
    return v


def test_identified_model_step_response_is_the_published_one():
    m = q.IdentifiedModelParams()
    np.testing.assert_allclose(m.ku, [4.72, 6.23, 2.65, 2.38])
    np.testing.assert_allclose(m.kv, [0.28, 0.53, 2.58, 1.52])
    v = _hover("ardrone2_identified")
    u = 0.3
    cmd = q.AttitudeCommand(pitch=u * m.command_per_unit[0])
    for _ in range(3000):
        v.step(cmd, 1e-3)
    expected = m.ku[0] * u / m.kv[0] * (1.0 - math.exp(-m.kv[0] * 3.0))
    assert v.state.velocity_world[0] == pytest.approx(expected, abs=1e-9)


def test_presets_and_drag_follow_the_model():
    assert q.vehicle_preset("ardrone2").model == q.VehicleModel.RigidBody
    assert q.vehicle_preset("ardrone2_tum").model == q.VehicleModel.TumArdrone
    ident = q.vehicle_preset("ardrone2_identified")
    assert q.horizontal_drag(ident, 2.0) == pytest.approx(0.380 * 0.28 * 2.0)
    assert q.level_flight_trim(ident, 2.0).tilt == pytest.approx(math.atan2(0.28 * 2.0, 9.81))
    with pytest.raises(ValueError, match="ardrone2_identified"):
        q.vehicle_preset("mavic")
    with pytest.raises(ValueError, match="IdentifiedModelParams.kv"):
        p = q.vehicle_preset("ardrone2_identified")
        p.identified = q.IdentifiedModelParams(kv=[0.28, -1.0, 2.58, 1.52])
        q.Vehicle(p)


def test_navdata_is_quantised_and_dead_reckoning_integrates_it():
    n = q.NavdataSensor(q.NavdataParams(velocity_noise_std=0.02, seed=3))
    s = q.VehicleState()
    s.position_world = [0.0, 0.0, 1.2345678]
    s.velocity_world = [1.23456, 0.0, 0.0]
    n.reset(s)
    dr = q.DeadReckoning()
    dr.reset([0.0, 0.0, 1.0, 0.0])
    for i in range(1, 2001):
        s.time = i * 1e-3
        n.update(s)
        dr.update(n.latest)
    vx = n.latest.velocity_body[0]
    assert abs(vx * 1000.0 - round(vx * 1000.0)) < 1e-6  # mm/s
    assert n.latest.altitude == pytest.approx(1.235)       # mm
    assert dr.pose[0] == pytest.approx(1.23456 * (2.0 - 0.04), abs=0.02)  # 40 ms latency
    assert dr.samples > 190
    assert "NavdataSensor(rate=100" in repr(n)
