"""quadpath-sim-vehicle --mavlink checked against the autopilot's own SDK (issue 12): MAVSDK (PyPI `mavsdk`, its
bundled C library) connects to it in a private network namespace, reads its telemetry, arms it, starts
offboard and flies velocity setpoints with it. MAVSDK is an independent implementation of PX4's conventions
(NED, FRD, custom modes), so it also checks the simulated autopilot's frames."""
import math

import pytest

from lcm_fixtures import private_netns  # noqa: F401 (fixture)
from mavlink_fixtures import run_scenario

pytest.importorskip("mavsdk")

#: Start pose (ENU): x = 2 m east, y = 3 m north, on the ground, yaw 0.5 rad counter-clockwise from east.
START_YAW_NED_DEG = 90.0 - math.degrees(0.5)


@pytest.fixture(scope="module")
def mavsdk_run(private_netns):  # noqa: F811
    return run_scenario("mavsdk")


def test_mavsdk_connects_and_reads_the_telemetry_in_ned(mavsdk_run):
    r = mavsdk_run
    assert r["connection"] == 0 and r["connected"]
    i = r["initial"]
    north, east, down = i["pv"][:3]
    assert north == pytest.approx(3.0, abs=1e-3) and east == pytest.approx(2.0, abs=1e-3)
    assert down == pytest.approx(0.0, abs=1e-3)
    assert i["yaw_deg"] == pytest.approx(START_YAW_NED_DEG, abs=0.01)  # clockwise from north
    assert i["flight_mode"] == "HOLD" and not i["armed"] and i["landed_state"] == "ON_GROUND" and not i["in_air"]
    assert 11.0 < i["battery_v"] < 12.7 and i["battery_percent"] == pytest.approx(100.0, abs=1.0)


def test_mavsdk_arms_and_starts_offboard_after_a_setpoint(mavsdk_run):
    r = mavsdk_run
    assert "NO_SETPOINT_SET" in r["offboard_without_setpoint"]  # MAVSDK's own rule, before the vehicle's
    assert r["armed"]
    assert r["offboard_active"] and r["mode_after_start"] == "OFFBOARD"


def test_a_velocity_setpoint_up_climbs(mavsdk_run):
    c = mavsdk_run["after_climb"]
    assert c["pv"][2] < -2.0          # down < 0: above the ground
    assert c["pv"][5] == pytest.approx(-1.0, abs=0.15)  # climbing at the 1 m/s asked for
    assert c["in_air"] and c["landed_state"] == "IN_AIR"


def test_forward_flies_along_the_heading_and_pitches_nose_down(mavsdk_run):
    f = mavsdk_run["after_forward"]
    vn, ve = f["pv"][3], f["pv"][4]
    heading = math.radians(START_YAW_NED_DEG)
    assert vn == pytest.approx(math.cos(heading), abs=0.15) and ve == pytest.approx(math.sin(heading), abs=0.15)
    assert f["yaw_deg"] == pytest.approx(START_YAW_NED_DEG, abs=1.0)
    assert f["pitch_deg"] < -1.0  # accelerating forward: nose down is a negative pitch in FRD


def test_a_positive_yawspeed_turns_clockwise(mavsdk_run):
    assert 20.0 < mavsdk_run["yaw_change_deg"] < 35.0  # 30 deg/s for 1 s, clockwise = NED yaw increasing


def test_offboard_stop_leaves_the_vehicle_in_hold(mavsdk_run):
    r = mavsdk_run
    assert r["mode_after_stop"] == "HOLD"
    s = r["sim_stats"]
    assert s["offboard_entries"] == 1 and s["setpoints_body_ned"] > 50 and s["bad_frames"] == 0
    assert s["armed"] and not s["landed"] and r["sim_rc"] == 0
