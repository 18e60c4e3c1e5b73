import math

import numpy as np
import pytest

import quadpath as qp


def test_resampled_points_are_equidistant():
    p = qp.Path(np.array([[0, 0, 0], [3, 0, 0], [3, 4, 0]], float), spacing=0.3)
    assert p.length == pytest.approx(7.0)
    assert p.spacing <= 0.3
    assert p.points.shape == (p.size, 3)
    assert len(p) == p.size
    assert "Path(size=" in repr(p)


def test_closest_point_projects_on_segment():
    p = qp.Path(np.array([[0, 0, 0], [10, 0, 0]], float), spacing=5.0)
    c = p.closest_point(np.array([2.5, 1.0, 0.0]))
    np.testing.assert_allclose(c.point, [2.5, 0, 0], atol=1e-12)
    assert c.s == pytest.approx(2.5)
    assert c.distance == pytest.approx(1.0)
    assert c.theta_r == pytest.approx(0.0)
    assert "PathPoint(" in repr(c)


@pytest.mark.parametrize(
    "pts, kwargs, words",
    [
        ([[0, 0, 0]], {}, "at least 2"),
        ([[0, 0, 0], [1, math.nan, 0]], {}, "not finite"),
        ([[0, 0, 0], [1, 0, 0], [1, 0, 0]], {}, "duplicates"),
        ([[1, 1, 1], [1, 1, 1]], {}, "duplicates"),
        ([[0, 0, 0], [1, 0, 0]], {"spacing": -1.0}, "spacing"),
        ([[0, 0, 0], [1, 0, 0]], {"closed": True}, "closed path needs at least 3"),
        ([[0, 0, 0], [1, 0, 0]], {"yaw": [0.0]}, "yaw"),
    ],
)
def test_degenerate_input_raises_value_error_naming_the_problem(pts, kwargs, words):
    with pytest.raises(ValueError, match=words):
        qp.Path(np.array(pts, float), **kwargs)


@pytest.mark.parametrize("bad, words", [(np.zeros((4, 2)), r"got shape \(4, 2\)"), ([], r"got shape \(0,\)"),
                                        ("abc", "array of numbers"), ([[1, 2, "x"]], "array of numbers")])
def test_wrong_shape_is_a_value_error_naming_the_shape(bad, words):
    with pytest.raises(ValueError, match=words):
        qp.Path(bad)


def test_lists_and_integer_arrays_are_accepted():
    assert qp.Path([[0, 0, 0], [1, 0, 0]]).length == pytest.approx(1.0)
    assert qp.Path(np.array([[0, 0, 0], [0, 2, 0]], dtype=np.int32)).length == pytest.approx(2.0)


def test_batch_curvature_of_a_circle():
    r = 5.0
    t = np.linspace(0, 2 * math.pi, 629, endpoint=False)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t), np.zeros_like(t)])
    spacing = np.linalg.norm(pts[1] - pts[0])
    g = qp.path_curvature(pts, spacing, closed=True)
    np.testing.assert_allclose(g, 1 / r, rtol=1e-4)


def test_batch_closest_points_match_single_queries(rng):
    p = qp.paths.ellipse()
    q = np.column_stack([rng.uniform(-10, 10, 200), rng.uniform(-6, 6, 200), rng.uniform(0, 2, 200)])
    out = qp.closest_points(p, q)
    for i in range(0, 200, 17):
        c = p.closest_point(q[i])
        assert out["distance"][i] == pytest.approx(c.distance)
        assert out["s"][i] == pytest.approx(c.s)
        np.testing.assert_allclose(out["point"][i], c.point)


def test_sequential_closest_points_follow_a_figure_eight_through_the_crossing():
    p = qp.paths.lemniscate()
    s = np.arange(0.0, 2 * p.length, 0.05)
    q = np.array([p.point_at(x).point for x in s])
    out = qp.closest_points(p, q, sequential=True)
    ds = np.diff(out["s"])
    ds[ds < -p.length / 2] += p.length
    np.testing.assert_allclose(ds, 0.05, atol=1e-6)
    # A global search at the crossing can pick either branch; the tracker never does.
    assert np.all(out["distance"] < 1e-9)


def test_nan_positions_give_nan_rows():
    out = qp.closest_points(qp.paths.ellipse(), np.array([[math.nan, 0, 0], [8, 0, 1]]))
    assert math.isnan(out["distance"][0]) and out["index"][0] == -1
    assert out["distance"][1] == pytest.approx(0.0, abs=1e-9)


def test_from_sampler_with_a_python_callable():
    p = qp.Path.from_sampler(lambda t: np.array([t, math.sin(t), 0.0]), 0.0, 10.0, samples=500, spacing=0.1)
    assert p.length > 10.0
    d = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
    assert d.max() - d.min() < 1e-3
