import math

import numpy as np
import pytest

import quadpath as qp

from conftest import PROPERTY_CASES


def law_by_hand(x, xr, psi_r, theta, phi, vd, k=(1.6, 1.4, 1.6, 1.8), ks=(1.5,) * 4):
    """Eqs. (2)-(3) written out in NumPy, independent of the C++."""
    err = np.array([xr[0] - x[0], xr[1] - x[1], xr[2] - x[2], math.remainder(psi_r - x[3], 2 * math.pi)])
    v = np.array([vd * math.cos(phi) * math.cos(theta), vd * math.cos(phi) * math.sin(theta), vd * math.sin(phi), 0])
    return np.linalg.inv(qp.jacobian(x[3])) @ (np.array(ks) * np.tanh(np.array(k) * err) + v)


def test_update_matches_the_law_by_hand(rng):
    path = qp.paths.helix()
    ctl = qp.PathFollowingController(path, qp.ControllerConfig(stop_deceleration=0.0))
    for _ in range(50):
        x = np.array([*rng.uniform(-4, 4, 2), rng.uniform(0, 4), rng.uniform(-4, 4)])
        out = ctl.update(x)
        c = path.closest_point(x[:3])
        assert out.distance == pytest.approx(c.distance, abs=1e-9)
        expected = law_by_hand(x, c.point, c.theta_r, c.theta_r, c.phi_r, out.desired_speed)
        np.testing.assert_allclose(out.command_body, expected, atol=1e-9)
        ctl.reset()


def test_command_bound_property(rng):
    ctl = qp.PathFollowingController(qp.paths.hyperellipse(), qp.ControllerConfig())
    for _ in range(PROPERTY_CASES):
        x = np.concatenate([rng.uniform(-40, 40, 3), rng.uniform(-10, 10, 1)])
        out = ctl.update(x)
        world = qp.body_to_world(out.command_body, x[3])
        bound = np.array([1.5 + out.desired_speed] * 3 + [1.5])
        assert np.all(np.abs(world) <= bound + 1e-9)


@pytest.mark.parametrize("name", ["ellipse", "hyperellipse"])
def test_theorem_1_error_vanishes_with_perfect_velocity_tracking(name):
    path = getattr(qp.paths, name)()
    vmax = 2.0 if name == "ellipse" else 3.0
    ctl = qp.PathFollowingController(path, qp.ControllerConfig(profile=qp.SpeedProfileParams(vmax=vmax)))
    r = qp.simulate_kinematic(ctl, np.array([0.5, -0.5, 0.0, 0.0]), 0.01, 6000)
    e = np.linalg.norm(r["error"][:, :3], axis=1)
    assert e[0] > 2.0
    assert e[-1000:].max() < 0.02
    assert r["pose"].shape == (6001, 4) and np.isfinite(r["pose"]).all()


def test_figure_eight_is_followed_through_the_crossing():
    path = qp.paths.lemniscate()
    ctl = qp.PathFollowingController(path, qp.ControllerConfig())
    r = qp.simulate_kinematic(ctl, np.array([6.2, 0.2, 1.5, 1.6]), 0.01, 8000)
    out = qp.closest_points(path, r["pose"][:, :3], sequential=True)
    ds = np.diff(out["s"])
    ds[ds < -path.length / 2] += path.length
    assert ds.min() > -1e-6 and ds.max() < 0.05
    assert ds.sum() > 1.5 * path.length
    assert (np.linalg.norm(r["pose"][:, :2], axis=1) < 0.05).sum() >= 2  # it did pass the crossing


def test_nan_state_gives_hover():
    ctl = qp.PathFollowingController(qp.paths.ellipse())
    out = ctl.update(np.array([math.nan, 0, 1, 0]))
    assert out.status == qp.Status.InvalidState
    assert np.all(out.command_body == 0.0)
    assert "InvalidState" in repr(out)


def test_open_path_end_is_reached_and_held():
    ctl = qp.PathFollowingController(qp.paths.line(end=(10.0, 0.0, 1.0)),
                                     qp.ControllerConfig(profile=qp.SpeedProfileParams.constant(2.0)))
    r = qp.simulate_kinematic(ctl, np.array([0.0, 0.5, 1.0, 0.0]), 0.01, 2000)
    assert r["status"][-1] == int(qp.Status.EndReached)
    np.testing.assert_allclose(r["pose"][-1, :3], [10.0, 0.0, 1.0], atol=0.02)


def test_bad_config_raises_value_error():
    with pytest.raises(ValueError, match="gains.k"):
        qp.PathFollowingController(qp.paths.ellipse(),
                                   qp.ControllerConfig(gains=qp.ControllerGains(k=[0, 1, 1, 1], ks=[1, 1, 1, 1])))
    with pytest.raises(ValueError, match="Waypoint"):
        qp.PathFollowingController(qp.paths.ellipse(), qp.ControllerConfig(yaw_mode=qp.YawMode.Waypoint))


def test_reprs():
    assert "ControllerGains(k=[1.6, 1.4, 1.6, 1.8]" in repr(qp.ControllerGains())
    assert "vmax=2" in repr(qp.ControllerConfig())
    assert "SpeedProfileParams(mode=Curvature" in repr(qp.SpeedProfileParams())
