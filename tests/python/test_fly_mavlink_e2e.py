"""End to end through MAVLink (issue 12): `quadpath-fly --mavlink` flies the paper's ellipse with quadpath-node ->
quadpath-mavlink -> quadpath-sim-vehicle --mavlink (PX4 style) in a private network namespace: arm, take-off and
OFFBOARD by the bridge, the pilot's switch to POSCTL, then the state stream cut. It records LCM (MCAP, LCM log)
and MAVLink (flight.tlog, read back with pymavlink), and checks what the LCM flight checks plus the handshake,
the setpoints and the override stop; and quadpath-analyze on the tlog (quadpath.io's tlog reader) agrees with it on
the MCAP (issue 19 item 6)."""
import json
import subprocess
import sys

import pytest

from lcm_fixtures import private_netns  # noqa: F401 (fixture)
from quadpath.onboard.fly import read_tlog

FLIGHT_S = 14.0
RATE_HZ = 50.0
RMSE_CONVERGED_BOUND = 0.10  # as for the LCM flight (test_node_e2e.py): the same vehicle, the same node


@pytest.fixture(scope="module")
def flight(private_netns, tmp_path_factory):  # noqa: F811
    out = tmp_path_factory.mktemp("e2e_mavlink") / "flight"
    r = subprocess.run([sys.executable, "-m", "quadpath.onboard.fly", "--mavlink", "--duration", str(FLIGHT_S),
                        "--rate", str(RATE_HZ), "--out", str(out), "--json"], capture_output=True, text=True,
                       timeout=180)
    assert r.returncode in (0, 1), r.stderr
    return json.loads(r.stdout), out, r.returncode


def test_every_check_passes(flight):
    summary, _, rc = flight
    assert summary["checks"] and all(summary["checks"].values()), summary["checks"]
    # the LCM flight's 7 (the stall check included) + the MAVLink 5 + the tlog's analysis against the MCAP's
    assert len(summary["checks"]) == 13
    assert rc == 0


def test_the_lcm_side_is_as_good_as_without_mavlink(flight):
    fl, node = flight[0]["flight"], flight[0]["node"]
    assert fl["rmse_converged_m"] < RMSE_CONVERGED_BOUND
    assert abs(fl["command_rate_hz"] - RATE_HZ) / RATE_HZ < 0.01 and abs(node["rate_hz"] - RATE_HZ) / RATE_HZ < 0.01
    assert fl["nan_in_commands"] == 0 and fl["nan_in_states"] == 0 and fl["undecodable_messages"] == 0
    assert fl["hover_after_cut"] and fl["hover_commands_after_cut"] >= 20
    assert fl["travelled_m"] > 0.8 * FLIGHT_S * 1.0


def test_the_handshake_and_the_override_as_the_tlog_shows_them(flight):
    mv = flight[0]["mavlink"]
    assert [m["mode"] for m in mv["modes"]] == ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LOITER", "OFFBOARD", "POSCTL"]
    assert mv["request_sequence"] == ["arm", "takeoff", "set mode OFFBOARD"] and mv["all_requests_accepted"]
    assert mv["pilot_switch_ack"] == 0 and mv["setpoints_after_override"] == 0
    assert mv["setpoint_frames"] == [8] and mv["setpoint_type_masks"] == [0x05C7]
    b = flight[0]["bridge"]
    assert b["state"] == "override" and b["exit_code"] == 5 and b["counters"]["overrides"] == 1


def test_the_tlog_is_pymavlinks_format_with_both_sides(flight):
    summary, out, _ = flight
    frames = read_tlog(summary["files"]["tlog"])
    assert len(frames) == summary["mavlink"]["frames"] > 1000
    times = [t for t, _ in frames]
    assert times == sorted(times) and times[-1] - times[0] > FLIGHT_S
    sources = {(m.get_srcSystem(), m.get_srcComponent()) for _, m in frames}
    assert {(1, 1), (1, 191)} <= sources  # the autopilot and the bridge (MAV_COMP_ID_ONBOARD_COMPUTER)
    kinds = {m.get_type() for _, m in frames}
    assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "BATTERY_STATUS", "EXTENDED_SYS_STATE",
            "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG", "COMMAND_ACK"} <= kinds
    # The battery reaches the node's side too: battery_state_t from BATTERY_STATUS / SYS_STATUS.
    assert summary["flight"]["battery_messages"] > 10


def test_the_tlogs_analysis_agrees_with_the_mcaps(flight):
    """The same flight through two recordings and two readers: over the same wall-clock window in OFFBOARD, the
    travelled distance and the energy within 2 %; the tlog's modes are the heartbeats pymavlink reads."""
    summary, _, _ = flight
    tl = summary["tlog_vs_mcap"]
    assert tl["agree"] and tl["tolerance"] == 0.02
    span_s = (tl["window_wall_ns"][1] - tl["window_wall_ns"][0]) * 1e-9
    assert span_s > 0.5 * FLIGHT_S
    w_t, w_m = tl["tlog"]["window"], tl["mcap"]["window"]
    assert w_t["position_source"] == "logged (LOCAL_POSITION_NED)"
    assert w_m["position_source"] == "logged (QUADPATH_STATE)"
    assert w_m["distance_m"] > 0.5 * span_s  # it flew (about 1.3 m/s on the ellipse)
    assert abs(w_t["distance_m"] - w_m["distance_m"]) <= 0.02 * w_m["distance_m"]
    e_t, e_m = tl["tlog"]["window_battery_status"]["energy_wh"], w_m["energy_wh"]
    assert e_m > 0 and abs(e_t - e_m) <= 0.02 * e_m
    assert abs(w_t["energy_wh"] - e_m) <= 0.05 * e_m  # the tlog's own choice (SYS_STATUS, 5 Hz): printed beside it
    named = {"AUTO.LOITER": "Hold", "AUTO.TAKEOFF": "Takeoff", "OFFBOARD": "Offboard", "POSCTL": "Position"}
    assert tl["tlog"]["whole"]["modes"] == [named[m["mode"]] for m in summary["mavlink"]["modes"]]
