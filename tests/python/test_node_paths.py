"""One path grammar (issue 9): every spec gives the same points through quadpath-node (the path_t it publishes, a
real process over LCM in a private network namespace) and through quadpath.paths in Python."""
import json

import numpy as np
import pytest

import quadpath as qp
from lcm_fixtures import lcm_scenario, private_netns  # noqa: F401 (fixtures)

SPECS = [
    "ellipse",
    "ellipse:a=6,b=3,z=2,center=1,-1",
    "hyperellipse",
    "hyperellipse:n=6",
    "lemniscate:a=5",
    "helix:turns=2,pitch=0.5",
    "line",
    "line:length=10",
    "line:start=0,0,1,end=5,5,2",
    "polyline:points=0,0,1,4,0,1,4,4,1,0,4,1,closed=1",
    "polyline:points=0,0,1,4,0,1,6,1,1,6,5,1",
]


def _published(lcm_scenario, args):
    res = lcm_scenario({"args": [*args, "--rate", "50", "--duration", "0.6"], "full_paths": True, "startup": 0.2,
                        "phases": [{"kind": "silence", "duration": 0.8}], "timeout": 20})
    assert res["rc"] == 0, res["stderr"]
    assert res["paths"], res["stderr"]
    p = res["paths"][0]
    return np.column_stack([p["x"], p["y"], p["z"]]), np.asarray(p["yaw"]), p["closed"]


#: A path_t of more than this many points is sent with a coarser spacing: the 500 m line's 10,001 points make a
#: 320 kB datagram, which the kernel's default UDP receive buffer in the test namespace may drop.
MAX_POINTS_ON_THE_WIRE = 4000


@pytest.mark.parametrize("spec", SPECS)
def test_a_spec_gives_the_same_points_in_the_node_and_in_python(lcm_scenario, spec):
    spacing = 0.05 if qp.paths.from_spec(spec).size <= MAX_POINTS_ON_THE_WIRE else 0.25
    pts, _, closed = _published(lcm_scenario, ["--path", spec, "--spacing", str(spacing)])
    py = qp.paths.from_spec(spec, spacing=spacing)
    assert closed == py.closed
    np.testing.assert_array_equal(pts, py.points)


def test_waypoint_files_give_the_same_points_in_the_node_and_in_python(lcm_scenario, tmp_path):
    csv = tmp_path / "m.csv"
    csv.write_text("x,y,z,yaw\n0,0,1,0\n3,0,1,1.5\n3,3,2,3\n")
    plan = tmp_path / "m.plan"
    items = [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, h, 47.0 + dlat, 8.0 + dlon, 10]}
             for h, dlat, dlon in ((0, 0, 0), (90, 0.0002, 0), (180, 0.0002, 0.0003))]
    plan.write_text(json.dumps({"fileType": "Plan", "mission": {"items": items}}))
    for f, extra in ((csv, []), (plan, []), (csv, ["--corner-radius", "0", "--spacing", "0.1"])):
        pts, yaw, closed = _published(lcm_scenario, ["--path", str(f), *extra])
        opts = {"corner_radius": 0.0, "spacing": 0.1} if extra else {}
        py = qp.paths.from_spec(str(f), **opts)
        np.testing.assert_array_equal(pts, py.points, err_msg=str(f))
        np.testing.assert_array_equal(yaw, py.yaw, err_msg=str(f))
