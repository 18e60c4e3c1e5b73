import json
import math
import os
import subprocess
import sys
import textwrap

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


# ---- one grammar, one implementation (issue 9) ----

def test_the_nodes_specs_work_in_python_too():
    # issue 9: quadpath-node --path line:length=10 worked, from_spec("line:length=10") raised a TypeError.
    p = qp.paths.from_spec("line:length=10")
    assert p.length == pytest.approx(10.0) and not p.closed
    assert qp.paths.from_spec("line:length=10,z=2").points[0, 2] == 2.0


def test_a_point_parameter_is_written_as_its_numbers():
    p = qp.paths.from_spec("line:start=0,0,0,end=3,4,0")
    np.testing.assert_allclose(p.points[0], [0, 0, 0])
    assert p.length == pytest.approx(5.0)
    e = qp.paths.from_spec("ellipse:center=1,2,a=3,b=1")
    assert e.points[:, 0].max() == pytest.approx(4.0, abs=1e-3) and e.points[:, 1].max() == pytest.approx(3.0, abs=1e-3)
    sq = qp.paths.from_spec("polyline:points=0,0,1,4,0,1,4,4,1,0,4,1,closed=1")
    assert sq.closed and sq.length == pytest.approx(16.0) and len(sq.stops) == 4
    spec = qp._core.parse_path_spec("line:start=0,0,1,end=1,0,1")
    assert spec.params == {"start": [0.0, 0.0, 1.0], "end": [1.0, 0.0, 1.0]}


def test_python_functions_and_specs_are_the_same_cpp_shapes():
    pairs = [(qp.paths.ellipse(), "ellipse"), (qp.paths.hyperellipse(n=6), "hyperellipse:n=6"),
             (qp.paths.lemniscate(a=5), "lemniscate:a=5"), (qp.paths.helix(turns=2), "helix:turns=2"),
             (qp.paths.line(end=(10, 0, 1)), "line:end=10,0,1"),
             (qp.paths.polyline([[0, 0, 1], [3, 0, 1], [3, 3, 1]]), "polyline:points=0,0,1,3,0,1,3,3,1")]
    for p, spec in pairs:
        np.testing.assert_array_equal(p.points, qp.paths.from_spec(spec).points, err_msg=spec)
    # The defaults are the C++ table's, also in the docstrings.
    assert qp.paths.SPECS["ellipse"]["params"]["a"]["default"] == [8.0]
    assert "a=8, b=4" in qp.paths.ellipse.__doc__
    assert "polyline" in qp.paths.help()


def test_bad_specs_are_path_file_errors_naming_the_problem():
    for spec, words in [("line:start=0,0", "'start' takes 3 numbers"), ("ellipse:c=1", "unknown parameter 'c'"),
                        ("ellipse:a=1,a=2", "given twice"), ("polyline:points=0,0,0,1", "multiple of 3"),
                        ("csv:", "needs a file name")]:
        with pytest.raises(PathFileError, match=words):
            qp.paths.from_spec(spec)
    with pytest.raises(ValueError, match="unknown path option 'spaceing'"):
        qp.paths.ellipse(spaceing=0.1)


def test_csv_yaw_and_speed_columns(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("x,y,z,yaw_deg,speed\n0,0,1,0,1.0\n4,0,1,90,0.5\n4,4,1,180,inf\n")
    p = qp.paths.from_csv(f)
    assert p.has_yaw and p.has_speed_limit
    assert p.yaw[0] == pytest.approx(0.0) and abs(p.yaw[-1]) == pytest.approx(math.pi)
    assert p.speed_limit[0] == 1.0 and p.speed_limit[-1] == 0.5
    sp = qp.SpeedProfile(p, qp.SpeedProfileParams.constant(2.0))
    assert sp.table.max() == 1.0  # the profile is capped by the waypoints' limits
    w = qp.paths.read_waypoints(f)
    assert w.speed_limit[0] == 1.0 and w.xyz.shape == (3, 3)


def _plan(items):
    return json.dumps({"fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
                       "mission": {"version": 2, "plannedHomePosition": [47.0, 8.0, 400.0], "items": items}})


def _item(command, lat, lon, alt, yaw=None, p1=0.0):
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "frame": 3,
            "params": [0, p1, 0, yaw, lat, lon, alt]}


def test_a_qgroundcontrol_plan_is_a_path_in_local_metres(tmp_path):
    f = tmp_path / "mission.plan"
    f.write_text(_plan([_item(22, 47.0, 8.0, 10), _item(16, 47.0005, 8.0, 10, yaw=90),
                        _item(178, 0, 0, 0, p1=3.0), _item(16, 47.0005, 8.0007, 15), _item(20, 0, 0, 0)]))
    with pytest.warns(UserWarning, match="command 20 has no position"):
        p = qp.paths.from_spec(str(f))
    w = p.waypoints
    np.testing.assert_allclose(w[0], [0, 0, 10])
    assert w[1, 1] == pytest.approx(55.6, abs=0.1) and abs(w[1, 0]) < 1e-6  # north is +y
    assert w[2, 0] == pytest.approx(53.24, abs=0.05)                        # east is +x
    assert p.has_yaw and p.yaw[-1] == pytest.approx(0.0)                   # heading 90 (east) = ENU yaw 0
    assert p.has_speed_limit and p.speed_limit[-1] == 3.0
    with pytest.warns(UserWarning, match="skipped"):
        assert qp.paths.from_plan(f).length == pytest.approx(p.length)
    bad = tmp_path / "survey.plan"
    bad.write_text(_plan([{"type": "ComplexItem", "complexItemType": "survey"}]))
    with pytest.raises(PathFileError, match="ComplexItem"):
        qp.paths.from_spec(str(bad))


def test_special_and_oversized_files_are_refused(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    with pytest.raises(PathFileError, match="not a regular file"):  # and never blocks waiting for a writer
        qp.paths.from_csv(fifo)
    big = tmp_path / "big.csv"
    big.write_text("0,0,1\n" * 100)
    with pytest.raises(PathFileError, match="max_file_bytes"):
        qp.paths.from_csv(big, max_file_bytes=100)
    with pytest.raises(PathFileError, match="max_points = 50"):
        qp.paths.from_csv(big, max_points=50)


def test_parameters_are_bounded_before_allocation_in_a_memory_limited_child():
    # issue 8: from_spec("ellipse:a=3e6") allocated 15 GB before refusing. Here under a 1.5 GB address-space limit.
    code = textwrap.dedent("""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (1536 << 20, 1536 << 20))
        import quadpath
        for spec in ("ellipse:a=3e6", "helix:turns=1e9", "line:length=1e12", "hyperellipse:a=1e7,b=1e7"):
            try:
                quadpath.paths.from_spec(spec)
            except quadpath.errors.PathFileError as e:
                assert "max_points" in str(e), e
            else:
                sys.exit("built " + spec)
        raised = quadpath.paths.from_spec("line:length=60000", max_points=2000000)  # over the default, raised
        print(raised.size)
    """)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout.strip()) == 1200001


def test_conflicting_path_arguments_are_refused():
    with pytest.raises(ValueError, match="not both"):
        qp.Path([[0, 0, 0], [1, 0, 0]], spacing=0.1, options=qp.PathOptions())
    with pytest.raises(PathFileError, match="closed= applies to waypoint files"):
        qp.paths.from_spec("ellipse", closed=False)
    o = qp.PathOptions(spacing=0.2, corner_radius=0.0)
    assert qp.paths.path_options(options=o).corner_radius == 0.0 and qp.paths.path_options(options=o).spacing == 0.2
    assert qp.Path([[0, 0, 0], [1, 0, 0]], options=o).spacing == pytest.approx(0.2)


def test_quadpath_fly_starts_beside_the_nodes_own_path():
    # issue 9: quadpath-fly took the start pose from a Python shape sampled differently from the node's.
    from quadpath.onboard.fly import default_start

    assert default_start("line:start=0,0,1,end=10,0,1") == pytest.approx([0.0, -0.5, 1.0, 0.0])
    p = qp.paths.from_spec("ellipse")
    x, y, z, _ = default_start("ellipse")
    assert math.hypot(x - p.points[0, 0], y - p.points[0, 1]) == pytest.approx(0.5) and z == p.points[0, 2]
