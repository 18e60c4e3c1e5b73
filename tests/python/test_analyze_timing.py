"""Times that can be trusted: samples timed by their own stamps (quadpath's utime, ROS header.stamp), the
log time only where a type has none, said in the output; reordered and repeated stamps counted; speeds
from logged velocities; quadpath-fly and quadpath-analyze agree on the same file and window."""
import math

import numpy as np
import pytest
from quadpath.onboard import msgs
from quadpath.analysis import AnalyzeOptions, FlightOptions, analyze_file
from quadpath.onboard.record import McapLcmWriter

T0_US = 1_700_000_000_000_000


def write_states(path, utimes, log_ns, speed=1.5):
    """A vehicle flying +x at ``speed`` (positions from its utime), recorded at the given log times."""
    with McapLcmWriter(path) as w:
        for i, (u, ln) in enumerate(zip(utimes, log_ns)):
            s = msgs.vehicle_state_t()
            s.utime, s.seq, s.source = int(u), i, "t"
            s.position = [speed * (u - utimes[0]) * 1e-6, 0.0, 1.0]
            s.velocity_body = [speed, 0.0, 0.0]
            w.write("QUADPATH_STATE", s.encode(), int(ln))


def test_a_receive_time_bunching_no_longer_makes_a_speed_spike(tmp_path):
    """The demo recording's trap: states every 10 ms by their utime, two delivered 44 us apart."""
    n = 500
    u = T0_US + 10_000 * np.arange(n)
    log = u * 1000 + 700_000  # delivered 0.7 ms later ...
    log[200] = log[201] - 44_000  # ... except one that arrived late, 44 us before the next
    f = tmp_path / "f.mcap"
    write_states(f, u, log)
    r = analyze_file(str(f))
    assert r["exit_code"] == 0, r.get("error")
    assert r["time_sources"]["QUADPATH_STATE"] == "message stamps (utime)"
    assert r["metrics"]["max_speed_mps"] == pytest.approx(1.5, rel=1e-9)
    assert r["sources"]["speed"] == "logged velocity (QUADPATH_STATE)"
    assert r["metrics"]["airborne_s"] == pytest.approx((n - 1) * 0.01, abs=1e-9)  # stamps, not log times


def test_reordered_and_repeated_stamps_are_handled_and_counted(tmp_path):
    u = list(T0_US + 10_000 * np.arange(300))
    u[100], u[101] = u[101], u[100]  # two out of order
    u[200] = u[199]  # a repeat
    f = tmp_path / "f.mcap"
    write_states(f, np.array(u), np.array(u) * 1000 + 500_000)
    r = analyze_file(str(f))
    notes = " ".join(r["notes"])
    assert "1 samples out of time order" in notes and "1 samples repeat the time" in notes
    assert r["metrics"]["max_speed_mps"] == pytest.approx(1.5)


def test_stamps_on_another_clock_are_moved_onto_the_log_and_said(tmp_path):
    u = 5_000_000 + 10_000 * np.arange(300)  # a boot clock: 5 s since boot
    f = tmp_path / "f.mcap"
    write_states(f, u, T0_US * 1000 + (u - u[0]) * 1000 + 300_000)
    r = analyze_file(str(f))
    src = r["time_sources"]["QUADPATH_STATE"]
    assert src.startswith("message stamps (utime), on another clock than the log")
    assert r["metrics"]["airborne_s"] == pytest.approx(2.99, abs=1e-9)


def _odom_bag(path, stamps_ns, log_ns):
    """A rosbag2 (MCAP storage) of nav_msgs/Odometry through rosbags' writer and CDR serializer."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for st, ln in zip(stamps_ns, log_ns):
            x = 2.0 * (st - stamps_ns[0]) * 1e-9
            hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(st // 10**9),
                                                                               nanosec=int(st % 10**9)),
                                           frame_id="odom")
            pose = T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=0.0, z=1.0),
                                                 orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
                covariance=np.zeros(36))
            twist = T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=2.0, y=0.0, z=0.0),
                                                   angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36))
            msg = T["nav_msgs/msg/Odometry"](header=hdr, child_frame_id="base", pose=pose, twist=twist)
            w.write(c, int(ln), ts.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


@pytest.mark.parametrize("fast", [True, False])
def test_ros_header_stamps_time_the_samples(tmp_path, fast):
    st = 1_700_000_000 * 10**9 + 20_000_000 * np.arange(200)
    log = st + 5_000_000
    log[50] = log[51] - 10_000  # bunched on receipt
    f = tmp_path / "odom"
    _odom_bag(f, st, log)
    r = analyze_file(str(f), AnalyzeOptions(fast=fast))
    assert r["exit_code"] == 0, r.get("error")
    assert r["time_sources"]["/odom"] == "message stamps (header.stamp)"
    assert r["metrics"]["airborne_s"] == pytest.approx(199 * 0.02, abs=1e-9)
    assert r["metrics"]["max_speed_mps"] == pytest.approx(2.0)


def test_fly_and_analyze_give_the_same_rmse_on_the_same_window(tmp_path):
    from test_fly_analysis import RATE, TIMEOUT, write_flight

    from quadpath.onboard.fly import analyze_flight

    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_flight(f), RATE, TIMEOUT, settle_s=0.5)
    a, b = fl["converged_window_s"]
    r = analyze_file(str(f), AnalyzeOptions(flight=FlightOptions(t_from=a, t_to=b)))
    assert fl["rmse_converged_m"] == r["metrics"]["rmse_m"] and math.isfinite(fl["rmse_converged_m"])
    assert fl["max_error_converged_m"] == r["metrics"]["max_error_m"]
    assert r["window"] == f"from {a:g} s, to {b:g} s"
    full = analyze_file(str(f))["metrics"]
    assert fl["rmse_m"] == full["rmse_m"]


def test_info_lists_the_fields_of_lcm_and_ros_channels(tmp_path):
    """--info: each topic's fields with their types, from the schema (what --signal can name)."""
    u = T0_US + 10_000 * np.arange(50)
    f = tmp_path / "f.mcap"
    write_states(f, u, u * 1000)
    r = analyze_file(str(f), AnalyzeOptions(info=True))
    fields = dict(map(tuple, r["summary"]["channels"][0]["fields"]))
    assert fields["utime"] == "int64_t" and fields["position[3]"] == "double[3]" and fields["yaw"] == "double"
    st = 1_700_000_000 * 10**9 + 20_000_000 * np.arange(5)
    bag = tmp_path / "odom"
    _odom_bag(bag, st, st)
    r = analyze_file(str(bag), AnalyzeOptions(info=True))
    fields = dict(map(tuple, next(c for c in r["summary"]["channels"] if c["topic"] == "/odom")["fields"]))
    assert fields["header.stamp.sec"] == "int32" and fields["pose.pose.position.x"] == "float64"
    assert fields["pose.covariance[36]"] == "float64[36]"
