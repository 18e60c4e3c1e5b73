import math

import numpy as np
import pytest

import quadpath as qp
from quadpath.errors import PathFileError, QuadpathError


def test_paper_ellipse_dimensions():
    p = qp.paths.ellipse()
    pts = p.points
    assert pts[:, 0].max() == pytest.approx(8.0, abs=1e-3) and pts[:, 1].max() == pytest.approx(4.0, abs=1e-3)
    assert np.all(pts[:, 2] == 1.0) and p.closed
    # Ramanujan's perimeter of an 8 x 4 ellipse.
    a, b = 8.0, 4.0
    h = ((a - b) / (a + b)) ** 2
    assert p.length == pytest.approx(math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h))), rel=1e-4)


def test_paper_hyperellipse_is_a_rounded_square():
    p = qp.paths.hyperellipse()
    pts = p.points
    np.testing.assert_allclose(np.abs(pts[:, 0] / 6) ** 4 + np.abs(pts[:, 1] / 6) ** 4, 1.0, atol=1e-6)
    assert np.all(pts[:, 2] == 1.8)


def test_lemniscate_crosses_itself_and_helix_climbs():
    assert np.min(np.linalg.norm(qp.paths.lemniscate().points[:, :2], axis=1)) < 0.05
    h = qp.paths.helix(pitch=2.0, turns=2)
    assert h.points[-1, 2] - h.points[0, 2] == pytest.approx(4.0)
    assert not h.closed


def test_csv_round_trip(tmp_path):
    f = tmp_path / "square.csv"
    f.write_text("# closed\nx,y,z,yaw\n0,0,1,0\n4,0,1,1.57\n4,4,1,3.14\n0,4,1,-1.57\n")
    p = qp.paths.from_csv(f, spacing=0.1)
    assert p.closed and p.has_yaw and p.length == pytest.approx(16.0)
    assert f.read_text().startswith("# closed")  # input untouched


def test_csv_without_header(tmp_path):
    f = tmp_path / "line.csv"
    f.write_text("0,0,1\n10,0,1\n")
    p = qp.paths.from_csv(f)
    assert not p.closed and p.length == pytest.approx(10.0)


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "no waypoints"),
        ("x,y\n0,0\n1,1\n", "missing column 'z'"),
        ("0,0,1\n1,a,1\n", "row 2 is not numeric"),
        ("0,0,1\n1,1\n", "row 2 has 2 fields"),
        ("0,0,1\n0,0,1\n", "duplicates"),
    ],
)
def test_bad_csv_is_refused_clearly(tmp_path, text, words):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(PathFileError, match=words):
        qp.paths.from_csv(f)


def test_missing_file_and_error_tree(tmp_path):
    with pytest.raises(PathFileError, match="cannot read path file"):
        qp.paths.from_csv(tmp_path / "nope.csv")
    assert issubclass(PathFileError, QuadpathError) and issubclass(PathFileError, ValueError)


def test_specs():
    assert qp.paths.from_spec("ellipse:a=6,b=3").points[:, 0].max() == pytest.approx(6.0, abs=1e-3)
    with pytest.raises(PathFileError, match="unknown path"):
        qp.paths.from_spec("circle")
    with pytest.raises(PathFileError, match="not a number"):
        qp.paths.from_spec("ellipse:a=big")
    with pytest.raises(ValueError, match="a must be a positive finite number"):
        qp.paths.ellipse(a=-1)


def test_numpy_scalars_are_accepted_as_parameters():
    p = qp.paths.ellipse(a=np.float32(6.0), b=np.int64(3), spacing=np.float64(0.1))
    assert p.points[:, 0].max() == pytest.approx(6.0, abs=1e-3)
