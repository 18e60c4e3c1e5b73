"""The automatic mapping of recognised message types and the user's generic mapping."""
import math

import numpy as np
import pytest
from quadpath.analysis import MappingError, parse_mapping
from quadpath.analysis.signals import (
    KNOWN_TYPES,
    known_mapping,
    normalize_type,
    plausible_times,
    yaw_from_quaternion,
)

kTol = 1e-9


@pytest.fixture(scope="module")
def T():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE).types


def _values(type_name, msg, topic="/t"):
    return {name: g(msg) for name, g in known_mapping(type_name, topic)}


def _q(T, yaw):
    return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def test_yaw_from_quaternion_covers_all_quadrants():
    class Q:
        def __init__(self, yaw):
            self.x, self.y, self.z, self.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert yaw_from_quaternion(Q(yaw)) == pytest.approx(yaw, abs=kTol)


def test_battery_state_current_sign_and_percentage(T):
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")
    m = T["sensor_msgs/msg/BatteryState"](
        header=hdr, voltage=11.8, temperature=20.0, current=-4.5, charge=math.nan, capacity=math.nan,
        design_capacity=1.05, percentage=0.62, power_supply_status=2, power_supply_health=1,
        power_supply_technology=3, present=True, cell_voltage=np.zeros(0, np.float32),
        cell_temperature=np.zeros(0, np.float32), location="", serial_number="")
    v = _values("sensor_msgs/msg/BatteryState", m)
    assert v["current"] == pytest.approx(4.5)  # ROS: negative while discharging -> positive discharge
    assert v["soc"] == pytest.approx(62.0)
    assert v["voltage"] == pytest.approx(11.8)


def test_imu_yaw_and_missing_orientation(T):
    V3 = T["geometry_msgs/msg/Vector3"]
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")
    cov = np.zeros(9)
    m = T["sensor_msgs/msg/Imu"](header=hdr, orientation=_q(T, 0.7), orientation_covariance=cov,
                                 angular_velocity=V3(x=0.0, y=0.0, z=0.2), angular_velocity_covariance=cov,
                                 linear_acceleration=V3(x=0.0, y=0.0, z=9.8), linear_acceleration_covariance=cov)
    v = _values("sensor_msgs/msg/Imu", m)
    assert v["yaw"] == pytest.approx(0.7) and v["yaw_rate"] == pytest.approx(0.2)
    cov2 = cov.copy()
    cov2[0] = -1.0  # REP-145: orientation not provided
    m2 = T["sensor_msgs/msg/Imu"](header=hdr, orientation=_q(T, 0.7), orientation_covariance=cov2,
                                  angular_velocity=V3(x=0.0, y=0.0, z=0.2), angular_velocity_covariance=cov,
                                  linear_acceleration=V3(x=0.0, y=0.0, z=9.8), linear_acceleration_covariance=cov)
    assert math.isnan(_values("sensor_msgs/msg/Imu", m2)["yaw"])


def test_pose_stamped_and_twist_on_a_command_topic(T):
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")
    pose = T["geometry_msgs/msg/PoseStamped"](header=hdr, pose=T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0), orientation=_q(T, -1.2)))
    v = _values("geometry_msgs/msg/PoseStamped", pose)
    assert (v["x"], v["y"], v["z"]) == (1.0, 2.0, 3.0) and v["yaw"] == pytest.approx(-1.2)
    V3 = T["geometry_msgs/msg/Vector3"]
    tw = T["geometry_msgs/msg/Twist"](linear=V3(x=1.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.1))
    assert set(_values("geometry_msgs/msg/Twist", tw, "/cmd_vel")) == {"cmd_vx", "cmd_vy", "cmd_vz", "cmd_yaw_rate"}
    assert set(_values("geometry_msgs/msg/Twist", tw, "/velocity")) == {"vx", "vy", "vz", "yaw_rate"}


def test_navdata_units():
    class Nav:
        vx, vy, vz, rotZ, altd, batteryPercent, state = 1500.0, -200.0, 10.0, 90.0, 1234, 77.0, 3
    v = {n: g(Nav) for n, g in KNOWN_TYPES["ardrone_autonomy/Navdata"]}
    assert v["vx"] == pytest.approx(1.5) and v["vy"] == pytest.approx(-0.2)
    assert v["yaw"] == pytest.approx(math.pi / 2) and v["altitude"] == pytest.approx(1.234)
    assert v["soc"] == 77.0 and v["flying"] == 1.0
    Nav.state = 2  # landed
    assert KNOWN_TYPES["ardrone_autonomy/Navdata"][-1][1](Nav) == 0.0


def test_type_names_are_normalised():
    assert normalize_type("nav_msgs/msg/Odometry") == "nav_msgs/Odometry"
    assert normalize_type("nav_msgs/Odometry") == "nav_msgs/Odometry"
    assert normalize_type("quadpath_msgs.vehicle_state_t") == "quadpath_msgs.vehicle_state_t"
    assert known_mapping("std_msgs/msg/String", "/x") is None


def test_mapping_syntax_units_and_scale():
    s = parse_mapping("vx=/navdata:vx@mm/s")
    assert (s.signal, s.topic, s.field, s.factor) == ("vx", "/navdata", "vx", pytest.approx(1e-3))
    s = parse_mapping("yaw=/pose:theta@deg*-1")
    assert s.factor == pytest.approx(-math.pi / 180)
    g = parse_mapping("x=/s:pos[1]").getter()
    assert g({"pos": [4.0, 5.0]}) == 5.0
    g = parse_mapping("vx=/s:a.b[0].c*2").getter()

    class C:
        c = 1.5
    assert g({"a": {"b": [C]}}) == 3.0


@pytest.mark.parametrize("bad, text", [
    ("vx", "expected SIGNAL=TOPIC:FIELD"), ("foo=/t:x", "unknown signal"), ("vx=/t:x@V", "needs m/s"),
    ("vx=/t:x@parsec", "unknown unit"), ("vx=/t:x..y", "bad field path"),
])
def test_bad_mappings_raise_mapping_error(bad, text):
    with pytest.raises(MappingError, match=text):
        parse_mapping(bad)


def test_corrupt_timestamps_are_dropped():
    t = np.arange(1000, dtype=np.int64) * 10_000_000 + 1_700_000_000_000_000_000
    t[500] = 4_000_000_000_000_000_000  # a flipped byte: 60 years away
    keep = plausible_times(np.sort(t))
    assert keep is not None and np.count_nonzero(~keep) == 1
    assert plausible_times(np.sort(np.delete(t, 500))) is None
