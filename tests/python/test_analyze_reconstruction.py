"""Section V dead reckoning against analytic trajectories."""
import math

import numpy as np
import pytest
from quadpath.analysis.reconstruction import (
    cumulative_trapezoid,
    dead_reckon,
    drift,
    unwrap_interp,
    world_velocity,
)

kTolExact = 1e-9


def circle(t, speed=2.0, omega=0.4, yaw0=0.3):
    """Flying forward at `speed` while turning at `omega`: a circle of radius speed/omega."""
    yaw = yaw0 + omega * t
    r = speed / omega
    x = r * (np.sin(yaw) - math.sin(yaw0))
    y = -r * (np.cos(yaw) - math.cos(yaw0))
    return yaw, x, y


def test_straight_line_with_constant_yaw_is_exact():
    t = np.linspace(0.0, 10.0, 101)
    yaw = np.full_like(t, math.radians(30))
    p = dead_reckon(t, np.full_like(t, 2.0), np.full_like(t, -0.5), yaw, start=(1.0, 2.0, 0.5))
    c, s = math.cos(yaw[0]), math.sin(yaw[0])
    assert p[-1, 0] == pytest.approx(1.0 + 10 * (2.0 * c + 0.5 * s), abs=kTolExact)
    assert p[-1, 1] == pytest.approx(2.0 + 10 * (2.0 * s - 0.5 * c), abs=kTolExact)
    assert np.all(p[:, 2] == 0.5)


def test_circle_error_is_second_order_in_dt():
    errs = []
    for n in (201, 401, 801):
        t = np.linspace(0.0, 20.0, n)
        yaw, x, y = circle(t)
        p = dead_reckon(t, np.full_like(t, 2.0), np.zeros_like(t), yaw)
        errs.append(np.max(np.hypot(p[:, 0] - x, p[:, 1] - y)))
    assert errs[0] < 0.05
    # trapezoid: halving dt divides the error by ~4
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.1)
    assert errs[1] / errs[2] == pytest.approx(4.0, rel=0.1)


def test_irregular_sample_times_are_handled():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.005, 0.03, 2000))
    yaw, x, y = circle(t)
    p = dead_reckon(t, np.full_like(t, 2.0), np.zeros_like(t), yaw, start=(x[0], y[0], 0.0))
    assert np.max(np.hypot(p[:, 0] - x, p[:, 1] - y)) < 5e-3


def test_lateral_velocity_rotates_with_yaw():
    # moving sideways (v_ay) at yaw pi/2 is moving along -x in the world (REP-103, J of eq. (1))
    vx, vy = world_velocity(np.array([0.0]), np.array([1.0]), np.array([math.pi / 2]))
    assert vx[0] == pytest.approx(-1.0, abs=kTolExact)
    assert vy[0] == pytest.approx(0.0, abs=kTolExact)


def test_yaw_sign_flip_mirrors_the_track():
    t = np.linspace(0.0, 10.0, 501)
    yaw, x, y = circle(t, yaw0=0.0)
    p = dead_reckon(t, np.full_like(t, 2.0), np.zeros_like(t), -yaw, yaw_sign=-1.0)
    q = dead_reckon(t, np.full_like(t, 2.0), np.zeros_like(t), -yaw, yaw_sign=1.0)
    assert np.max(np.hypot(p[:, 0] - x, p[:, 1] - y)) < 1e-3
    assert np.allclose(q[:, 0], p[:, 0]) and np.allclose(q[:, 1], -p[:, 1])


def test_altitude_wins_over_integrated_vz():
    t = np.linspace(0.0, 4.0, 401)
    vz = np.full_like(t, 0.5)
    alt = 1.0 + 0.1 * np.sin(t)
    zero = np.zeros_like(t)
    assert np.allclose(dead_reckon(t, zero, zero, zero, vz=vz, altitude=alt)[:, 2], alt)
    z = dead_reckon(t, zero, zero, zero, vz=vz, start=(0, 0, 1.0))[:, 2]
    assert z[-1] == pytest.approx(3.0, abs=kTolExact)


def test_dropouts_count_as_zero_velocity_not_nan():
    t = np.linspace(0.0, 1.0, 11)
    v = np.ones_like(t)
    v[5] = np.nan
    p = dead_reckon(t, v, np.zeros_like(t), np.zeros_like(t))
    assert np.all(np.isfinite(p))
    assert p[-1, 0] == pytest.approx(0.9, abs=kTolExact)


def test_bad_inputs_raise_value_error_naming_the_field():
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ValueError, match="vy_body"):
        dead_reckon(t, t, t[:3], t)
    with pytest.raises(ValueError, match="non-decreasing"):
        dead_reckon(t[::-1], t, t, t)


def test_cumulative_trapezoid_and_unwrap_interp():
    t = np.linspace(0.0, 2.0, 201)
    assert cumulative_trapezoid(t, t, 1.0)[-1] == pytest.approx(3.0, abs=kTolExact)
    a = np.array([3.0, -3.0])  # crossing +-pi: the short way round
    mid = unwrap_interp(np.array([0.5]), np.array([0.0, 1.0]), a)[0]
    assert abs(math.remainder(mid - math.pi, 2 * math.pi)) < 1e-9


def test_drift_between_reconstructed_and_logged():
    t = np.linspace(0.0, 10.0, 101)
    logged = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    rec = logged.copy()
    rec[:, 1] = 0.01 * t
    d = drift(t, rec, t, logged)
    assert d["final_m"] == pytest.approx(0.1, abs=kTolExact)
    assert d["max_m"] == pytest.approx(0.1, abs=kTolExact)
