"""The vectorised decoders give the same samples as the generic per-message decoders."""
import numpy as np
import pytest
from _analyze_helpers import NAVDATA_MSG, kinematic_flight
from quadpath.analysis import extract, open_log
from quadpath.analysis.fastdecode import parse_lcm_struct
from quadpath.io.writers import WRITE_FORMATS, write_log

kTolYaw = 1e-12  # numpy's and math's atan2 differ in the last bit


@pytest.mark.parametrize("fmt", [f for f in WRITE_FORMATS if f != "mcap-json"])
def test_fast_and_generic_paths_agree(tmp_path, fmt):
    if fmt == "navdata-ros1" and not NAVDATA_MSG.is_file():
        pytest.skip("Navdata definition absent")
    path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / f"x.{fmt}", fmt,
                  navdata_msgdef=NAVDATA_MSG.read_text() if NAVDATA_MSG.is_file() else None)
    fast = extract(open_log(f), fast=True)
    slow = extract(open_log(f), fast=False)
    assert fast.fast_channels, "the vectorised decoders were not used"
    assert not slow.fast_channels
    assert len(fast.groups) == len(slow.groups)
    for a, b in zip(fast.groups, slow.groups):
        ta, ca = a.arrays()
        tb, cb = b.arrays()
        assert np.array_equal(ta, tb) and len(ta) == len(rec)
        for k in ca:
            np.testing.assert_allclose(ca[k], cb[k], rtol=0, atol=kTolYaw, err_msg=f"{fmt} {a.topic} {k}")


def test_messages_with_different_string_lengths_get_their_own_layout(tmp_path):
    """frame_id lengths change the offsets of everything after them."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    out = tmp_path / "bag"
    rng = np.random.default_rng(0)
    expect = []
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for i in range(300):
            frame = "m" * int(rng.integers(0, 9))
            x = float(i)
            msg = T["geometry_msgs/msg/PoseStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=i, nanosec=0),
                                                frame_id=frame),
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=-x, z=1.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            w.write(c, (i + 1) * 10**9, ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
            expect.append(x)
    ex = extract(open_log(out))
    assert ex.fast_channels == ["/pose"]
    t, cols = ex.groups[0].arrays()
    assert np.array_equal(cols["x"], np.array(expect))
    assert np.array_equal(cols["y"], -np.array(expect))


def test_lcm_struct_parser():
    src = "package p; struct s { int64_t utime; int32_t n; double v[n]; string name; const int8_t K=1; double q[4]; }"
    assert parse_lcm_struct(src, "s") == [("int64_t", "utime", []), ("int32_t", "n", []), ("double", "v", ["n"]),
                                          ("string", "name", []), ("double", "q", [4])]
