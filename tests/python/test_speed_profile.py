import math

import numpy as np
import pytest

import quadpath as qp

from conftest import PROPERTY_CASES


def test_equation_22_by_hand():
    assert qp.speed_from_curvature(0.25, 2.0, 2.0, 0.8) == pytest.approx(2.0 / (1 + 2 * math.tanh(0.2)))


def test_vectorised_and_bounded_by_equation_23(rng):
    g = rng.uniform(-100, 100, PROPERTY_CASES)
    v = qp.speed_from_curvature(g, 3.0, 2.0, 0.8)
    assert v.shape == g.shape
    assert np.all(v >= 3.0 / 3.0 - 1e-12) and np.all(v <= 3.0 + 1e-12)


def test_profile_table_on_the_paper_ellipse():
    p = qp.paths.ellipse()
    sp = qp.SpeedProfile(p, qp.SpeedProfileParams(vmax=2.0, ksc=2.0, kc=0.8))
    expected = qp.speed_from_curvature(p.curvature, 2.0, 2.0, 0.8)
    np.testing.assert_allclose(sp.table, expected, rtol=1e-12)
    # The ellipse's curvature runs from b/a^2 = 1/16 to a/b^2 = 1/2.
    assert sp.table.min() == pytest.approx(2 / (1 + 2 * math.tanh(0.8 * 0.5)), rel=1e-3)
    assert sp.table.max() == pytest.approx(2 / (1 + 2 * math.tanh(0.8 / 16)), rel=1e-3)
    assert sp.min_speed == pytest.approx(2 / 3)


def test_lookahead_wraps_on_a_closed_path():
    p = qp.paths.ellipse()
    n = 25
    sp0 = qp.SpeedProfile(p, qp.SpeedProfileParams(lookahead_points=0))
    spn = qp.SpeedProfile(p, qp.SpeedProfileParams(lookahead_points=n))
    np.testing.assert_allclose(spn.table, np.roll(sp0.table, -n))


def test_constant_profile():
    sp = qp.SpeedProfile(qp.paths.ellipse(), qp.SpeedProfileParams.constant(1.5))
    assert np.all(sp.table == 1.5)


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="vmax"):
        qp.SpeedProfile(qp.paths.ellipse(), qp.SpeedProfileParams(vmax=0.0))
    with pytest.raises(ValueError, match="ksc"):
        qp.SpeedProfile(qp.paths.ellipse(), qp.SpeedProfileParams(ksc=-1.0))
