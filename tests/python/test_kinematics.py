import math

import numpy as np
import pytest

import quadpath as qp

TOL = 1e-12


def test_jacobian_is_equation_one():
    psi = 0.4
    c, s = math.cos(psi), math.sin(psi)
    expected = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(qp.jacobian(psi), expected, atol=TOL)
    np.testing.assert_allclose(qp.jacobian(psi) @ qp.jacobian_inverse(psi), np.eye(4), atol=TOL)


def test_body_world_round_trip():
    u = np.array([1.0, -0.5, 0.2, 0.3])
    w = qp.body_to_world(u, 1.2)
    np.testing.assert_allclose(w, qp.jacobian(1.2) @ u, atol=TOL)
    np.testing.assert_allclose(qp.world_to_body(w, 1.2), u, atol=TOL)


def test_wrap_angle_is_vectorised_into_half_open_interval():
    a = np.linspace(-20, 20, 1001)
    w = qp.wrap_angle(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-9)
    assert qp.wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_kinematic_step_traces_a_circle():
    x = qp.kinematic_step(np.array([0.0, 0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.5]), math.pi / 0.5)
    np.testing.assert_allclose(x[:2], [0.0, 4.0], atol=1e-9)
