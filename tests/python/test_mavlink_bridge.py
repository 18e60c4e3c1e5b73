"""quadpath-mavlink against the simulated PX4-style autopilot, in a private network namespace (issue 12): the
mode handshake, the setpoints' frame, type mask and signs as a pymavlink reader sees them in the .tlog, the
stale stop, the pilot's override, the stop signals, garbage and truncated MAVLink, and ODOMETRY."""
import math
import subprocess

import pytest

from lcm_fixtures import private_netns  # noqa: F401 (fixture)
from mavlink_fixtures import run_scenario
from quadpath.onboard.apps import find_executable

FRAME_BODY_NED, VELOCITY_YAW_RATE_MASK = 8, 0x05C7
COMMAND_TIMEOUT_S, TICK_S = 0.5, 0.02
COM_OF_LOSS_T_S = 1.0  # PX4's default offboard-loss timeout, which the simulated autopilot uses
HEARTBEAT_PERIOD_S = 1.0
F32 = 1e-6  # setpoints travel as float32


def between(setpoints, t0, t1):
    return [s for s in setpoints if t0 <= s["t"] <= t1]


@pytest.fixture(scope="module")
def handshake(private_netns):  # noqa: F811
    return run_scenario("handshake")


def _steps(items, key):
    """Consecutive repeats folded: the bridge sends an accepted request again when PX4's 1 Hz heartbeat has not
    confirmed it within request_timeout (1 s, the heartbeat's own period), so a repeat with the same parameters
    is the same step, and PX4 accepts it again."""
    out = []
    for x in items:
        if not out or key(out[-1]) != key(x):
            out.append(x)
    return out


def test_the_handshake_arms_takes_off_then_asks_for_offboard_each_accepted(handshake):
    t = handshake["tlog"]
    requests = _steps(t["requests"], lambda r: (r["command"], r["p"]))
    assert [r["command"] for r in requests] == [400, 22, 176]
    assert len(t["requests"]) <= 4  # at most one such repeat in a handshake
    arm, takeoff, mode = requests
    assert arm["p"][0] == 1.0
    assert takeoff["p"][3] == pytest.approx(488.0 + 1.0)  # PX4: param 7 is AMSL (home 488 m) + 1 m
    assert mode["p"][:3] == [1.0, 6.0, 0.0]             # custom mode OFFBOARD
    assert [a["command"] for a in _steps(t["acks"], lambda a: (a["command"], a["result"]))] == [400, 22, 176]
    assert all(a["result"] == 0 and a["target"] == [1, 191] for a in t["acks"])
    assert [m["mode"] for m in t["modes"]] == ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LOITER", "OFFBOARD", "AUTO.LOITER"]
    assert not t["modes"][0]["armed"] and t["modes"][1]["armed"]
    assert handshake["offboard"] and handshake["held"]


def test_offboard_is_asked_for_only_after_a_second_of_setpoints(handshake):
    t = handshake["tlog"]
    first_setpoint = t["setpoints"][0]["t"]
    assert t["requests"][2]["t"] - first_setpoint >= 1.0


def test_every_setpoint_is_body_ned_velocity_and_yaw_rate_only(handshake):
    sps = handshake["tlog"]["setpoints"]
    assert len(sps) > 100
    assert {s["frame"] for s in sps} == {FRAME_BODY_NED}
    assert {s["mask"] for s in sps} == {VELOCITY_YAW_RATE_MASK}
    assert all(s["target"] == [1, 1] for s in sps)
    assert all(p is None for s in sps for p in s["pos"]) and all(s["yaw"] is None for s in sps)  # NaN: ignored


def test_flu_commands_become_frd_setpoints_with_each_sign(handshake):
    h = handshake
    flying = between(h["tlog"]["setpoints"], h["t_offboard"] + 0.3, h["t_hover"] - 0.05)
    assert len(flying) > 50
    for s in flying:  # forward 0.5, left 0.3, up 0.2, counter-clockwise 0.1 -> forward, right, down, clockwise
        assert s["v"] == pytest.approx([0.5, -0.3, -0.2, -0.1], abs=F32)


def test_a_hover_command_from_the_node_is_sent_as_zero_velocity(handshake):
    h = handshake
    hover = between(h["tlog"]["setpoints"], h["t_hover"] + 0.1, h["t_cut"] - 0.05)
    assert len(hover) > 30
    assert all(s["v"] == [0.0, 0.0, 0.0, 0.0] for s in hover)
    assert h["bridge"]["stats"]["counters"]["commands_hover"] >= 40


def test_when_the_nodes_commands_stop_the_stream_stops_and_px4_holds(handshake):
    h = handshake
    sps = h["tlog"]["setpoints"]
    last = sps[-1]["t"]
    assert h["t_cut"] - 0.05 <= last <= h["t_cut"] + COMMAND_TIMEOUT_S + 0.25
    hold = h["tlog"]["modes"][-1]
    assert hold["mode"] == "AUTO.LOITER"
    # PX4's failsafe: COM_OF_LOSS_T after the last setpoint, seen at the next heartbeat
    assert last + COM_OF_LOSS_T_S - 0.05 <= hold["t"] <= last + COM_OF_LOSS_T_S + HEARTBEAT_PERIOD_S + 0.2
    b = h["bridge"]
    assert "stale" in b["stderr"] and "node commands stopped" in b["stderr"]  # it says so
    c = b["stats"]["counters"]
    assert c["stale_episodes"] == 1 and c["overrides"] == 1
    assert b["stats"]["state"] == "override" and b["rc"] == 5  # the failsafe took the vehicle: final
    assert h["sim"]["stats"]["offboard_losses"] == 1


def test_the_state_published_on_lcm_is_in_quadpath_frames(handshake):
    h = handshake
    assert h["n_states"] > 200
    s = h["states"][-1]
    assert s["source"] == "mavlink:px4:1"
    seqs = [x["seq"] for x in h["states"]]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert all(math.isfinite(v) for v in s["position"] + s["velocity_body"] + s["attitude"] + [s["yaw_rate"]])
    # Took off to about 1 m above the start (2, 3) (ENU z up, not NED's down), facing yaw 0.5 (not NED's 1.07).
    a, b = h["state_at_offboard"], h["state_at_hover"]
    assert a["position"][:2] == pytest.approx([2.0, 3.0], abs=0.05) and 0.8 < a["position"][2] < 1.3
    assert a["yaw"] == pytest.approx(0.5, abs=0.02)
    # Then 2 s of forward 0.5, left 0.3, up 0.2 m/s and +0.1 rad/s (the vehicle's loops lag: lower bounds):
    # up is up, counter-clockwise raises the yaw, and the displacement has the body's forward and left signs.
    assert b["position"][2] - a["position"][2] > 0.15
    assert 0.08 < b["yaw"] - a["yaw"] < 0.25
    dx, dy = b["position"][0] - a["position"][0], b["position"][1] - a["position"][1]
    psi = a["yaw"]
    forward, left = dx * math.cos(psi) + dy * math.sin(psi), -dx * math.sin(psi) + dy * math.cos(psi)
    assert forward > 0.3 and left > 0.15
    assert b["velocity_body"][0] > 0.2 and b["velocity_body"][1] > 0.1 and b["yaw_rate"] > 0.03


def test_battery_status_becomes_battery_state_t_with_its_units(handshake):
    """BATTERY_STATUS (cells in mV, current in cA, energy in hJ, charge in mAh, remaining in %) -> battery_state_t
    (V, A, Wh, mAh, %): every BATTERY_STATUS the autopilot sent while the bridge ran is published with those
    values, converted."""
    sent = [b for b in handshake["tlog"]["batteries"] if b["id"] == 0]
    assert len(sent) >= 2, handshake["tlog"]["batteries"]
    published = handshake["battery_msgs"]
    matched = 0
    for b in sent:
        volts = sum(v for v in b["voltages"] if v != 65535) * 1e-3
        want = (volts, b["current_cA"] * 1e-2, float(b["remaining"]), b["energy_hJ"] * 100.0 / 3600.0,
                float(b["consumed_mAh"]))
        assert 9.0 < want[0] < 13.0 and want[1] >= 0.0, want  # the sim vehicle's 3S pack
        matched += any(all(g is not None and math.isclose(g, w, rel_tol=1e-9, abs_tol=1e-9) for g, w in zip(got, want))
                       for got in published)
    # the autopilot's first may come before the bridge is up, its last after the bridge stopped
    assert matched >= max(2, len(sent) - 2), (matched, len(sent), published[-3:])
    assert any(b["current_cA"] > 0 for b in sent)  # some of them in flight, under load


@pytest.fixture(scope="module")
def override(private_netns):  # noqa: F811
    return run_scenario("override")


def test_the_pilots_switch_stops_the_setpoints_at_once(override):
    o = override
    assert o["offboard"] and o["posctl"] and o["ack"] == 0
    t = o["tlog"]
    posctl = next(m["t"] for m in t["modes"] if m["mode"] == "POSCTL")
    before = [s for s in t["setpoints"] if s["t"] < posctl]
    after = [s for s in t["setpoints"] if s["t"] > posctl + 0.02]
    assert len(before) > 50 and after == []
    b = o["bridge"]
    assert b["stats"]["state"] == "override" and b["stats"]["counters"]["overrides"] == 1
    assert b["stats"]["counters"]["commands_dropped"] > 50  # the node went on; nothing reached the autopilot
    assert "override" in b["stderr"] and "POSCTL" in b["stderr"]
    assert b["rc"] == 5
    assert [r["command"] for r in t["requests"]] == [176]  # only the OFFBOARD it was asked for, nothing after


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_stop_signal_hovers_then_leaves_px4_in_hold(private_netns, sig):  # noqa: F811
    r = run_scenario("stop_signal", signal=sig)
    assert r["offboard"] and r["held"]
    t = r["tlog"]
    after = [s for s in t["setpoints"] if s["t"] > r["t_signal"] + 0.01]
    assert len(after) >= 10 and all(s["v"] == [0.0, 0.0, 0.0, 0.0] for s in after)
    hold_requests = [q for q in t["requests"] if q["command"] == 176 and q["p"][1:3] == [4.0, 3.0]]
    assert hold_requests and hold_requests[0]["t"] > r["t_signal"]
    assert t["modes"][-1]["mode"] == "AUTO.LOITER"
    b = r["bridge"]
    assert b["rc"] == 0 and b["stats"]["state"] == "stopped" and b["stats"]["reason"] == "the autopilot holds position"
    assert 0.8 < r["last_state"]["position"][2] < 1.3  # still in the air, holding


def test_a_second_stop_signal_exits_at_once(private_netns):  # noqa: F811
    r = run_scenario("stop_signal", twice=True)
    b = r["bridge"]
    assert b["rc"] == 0 and "second stop signal" in b["stderr"]
    assert b["exit_after_s"] < 0.45  # before the 0.5 s of zero velocity and the hold request were over
    assert b["stats"]["state"] == "stopping"


def test_without_flags_it_never_arms_takes_off_or_switches_and_follows_the_pilots_offboard(private_netns):  # noqa: F811
    r = run_scenario("no_flags")
    assert r["mode_before"] == "AUTO.LOITER"
    t = r["tlog"]
    assert [q for q in t["requests"] if q["t"] < r["t_close"]] == []
    offboard_t = next(m["t"] for m in t["modes"] if m["mode"] == "OFFBOARD")
    assert any(s["t"] < offboard_t for s in t["setpoints"])  # the stream that lets the pilot switch
    assert r["ack"] == 0 and r["offboard"]
    assert r["sim"]["stats"]["offboard_entries"] == 1


def test_garbage_and_truncated_mavlink_crash_nothing_and_command_nothing(private_netns):  # noqa: F811
    r = run_scenario("garbage", duration=3.0)
    assert r["sent"] > 500
    assert r["alive_after_garbage"] and r["setpoints_during_garbage"] == 0
    b = r["bridge"]["stats"]
    assert b["mavlink"]["bad_frames"] > 100
    assert b["counters"]["commands_undecodable"] > 10 and b["counters"]["commands_forwarded"] > 0
    assert b["target_system"] == 1  # the forged OFFBOARD heartbeats of system 42 were not followed
    assert r["offboard_after"] and r["setpoints_total"] > 20  # and the real commands still flow
    assert r["sim"]["stats"]["setpoints"] == r["setpoints_total"]


# ---- the lock (issue 21: a heartbeat from anyone before the autopilot's made the bridge follow the attacker) ----

def test_a_rogue_heartbeat_before_the_autopilots_makes_it_refuse_to_choose(private_netns):  # noqa: F811
    r = run_scenario("rogue_first", duration=6.0)
    b = r["bridge"]
    assert b["rc"] == 4, b["stderr"]
    assert r["exit_after_s"] is not None and r["exit_after_s"] < 4.0  # within the lock window of the second
    assert "several autopilots answer" in b["stderr"] and "--target-system" in b["stderr"]
    assert "system 42" in b["stderr"] and "system 1 " in b["stderr"]
    assert b["stats"]["reason"].startswith("several autopilots") and not b["stats"]["locked"]
    # nothing sent to anyone: no setpoint, no request, no state published from either
    assert r["setpoints"] == 0 and r["tlog"]["requests"] == [] and r["rogue_received"] == 0
    assert r["n_states"] == 0


def test_target_system_follows_the_autopilot_and_ignores_the_rogue(private_netns):  # noqa: F811
    r = run_scenario("rogue_first", duration=6.0, bridge_args=["--target-system", "1", "--offboard"])
    b = r["bridge"]
    assert b["rc"] == 0, b["stderr"]
    assert r["offboard"] and r["setpoints"] > 50
    assert r["rogue_received"] == 0 and r["rogue_sent"] > 30  # the rogue got no setpoint, request or heartbeat
    st = b["stats"]
    assert st["locked"] and st["target_system"] == 1 and st["target_component"] == 1
    assert st["counters"]["heartbeats_foreign"] >= 20
    assert r["sources"] == ["mavlink:px4:1"] and r["max_abs_position"] < 10.0  # never the rogue's 1e30 m
    assert all(s["target"] == [1, 1] for s in r["tlog"]["setpoints"])


def test_after_the_lock_frames_from_another_port_are_ignored_and_an_ack_flood_writes_few_lines(private_netns):  # noqa: F811
    r = run_scenario("rogue_port", duration=3.0)
    b = r["bridge"]
    assert r["offboard"] and r["still_offboard"]
    assert b["rc"] == 0, b["stderr"][-2000:]  # the rogue's POSCTL heartbeat was no override (that exits 5)
    st = b["stats"]
    assert st["state"] == "stopped" and st["counters"]["overrides"] == 0
    assert st["counters"]["heartbeats_foreign"] >= 2 and st["counters"]["frames_foreign"] >= 0.2 * r["rogue_sent"]
    assert r["max_abs_position"] < 10.0 and r["n_states"] > 50  # the 1e30 m positions never published
    assert r["rogue_received"] == 0
    assert r["setpoints_during"] > 50  # the flight went on through the flood
    # issue 21: an ack flood with the autopilot's ids wrote 22,000 stderr lines in 5 s
    assert r["acks"] > 2000
    assert len(b["stderr"].splitlines()) < 40, b["stderr"][-2000:]


def test_an_absurd_state_from_the_autopilot_is_published_as_it_is_and_the_bridge_hovers(private_netns):  # noqa: F811
    # issue 21: LOCAL_POSITION_NED at 1e30 m was followed; now the node refuses it and the bridge sends zero velocity
    r = run_scenario("absurd_state", duration=1.5)
    b = r["bridge"]
    assert r["offboard"] and b["rc"] == 0, b["stderr"][-2000:]
    st = b["stats"]["counters"]
    assert st["states_implausible"] >= 0.5 * r["sent"] and r["absurd_published"] >= 0.5 * r["sent"]
    assert st["commands_implausible"] > 10
    assert r["during"] > 20 and r["zero_during"] >= 0.5 * r["during"]  # mostly hover while they come
    assert r["after"] > 10 and r["moving_after"] == r["after"]  # the real states again: the commands flow
    assert "beyond the bounds" in b["stderr"]


def test_odometry_and_local_position_give_the_same_state(private_netns):  # noqa: F811
    odo = run_scenario("odometry", source="odometry")
    loc = run_scenario("odometry", source="local")
    assert odo["n_states"] > 30 and loc["n_states"] > 30 and odo["batteries"] >= 1
    for r in (odo, loc):
        s = r["states"][-1]
        assert s["position"] == pytest.approx([2.0, 3.0, 1.0], abs=1e-3)
        assert s["yaw"] == pytest.approx(0.5, abs=1e-4)
        assert s["velocity_body"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-3)


@pytest.mark.parametrize("args, code, word", [
    (["--mavlink", "tcp:1.2.3.4:5760"], 2, "tcp:1.2.3.4:5760"),
    (["--mavlink", "udp:0.0.0.0:99999"], 2, "99999"),
    (["--mavlink", "serial:/dev/ttyACM0:12345"], 2, "baud"),
    (["--takeoff", "-1"], 2, "--takeoff"),
    (["--autopilot", "betaflight"], 2, "betaflight"),
    (["--max-position", "0"], 2, "--max-position"),
    (["--lock-window", "11"], 2, "--lock-window"),
    (["--rt-priority", "100"], 2, "--rt-priority"),
    (["--autopilot", "x" * 100000], 2, "expected one of"),
    (["--mavlink", "serial:/dev/quadpath-no-such-port:921600"], 3, "/dev/quadpath-no-such-port"),
])
def test_bad_options_give_one_line_and_their_exit_code(args, code, word):
    r = subprocess.run([find_executable("quadpath-mavlink"), *args], capture_output=True, text=True, timeout=10)
    assert r.returncode == code, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and word in r.stderr


def test_help_names_the_safety_flags():
    r = subprocess.run([find_executable("quadpath-mavlink"), "--help"], capture_output=True, text=True, timeout=10)
    assert r.returncode == 0
    for flag in ("--arm", "--takeoff", "--offboard", "--autopilot", "serial:", "--target-system", "--lock-window",
                 "--max-position", "--realtime"):
        assert flag in r.stdout


def test_a_serial_link_over_a_pseudo_terminal(tmp_path):
    # serial:DEVICE:BAUD on a pty (termios raw, the baud rate set): the autopilot's heartbeat in, the bridge's out.
    import json
    import os
    import pty
    import select
    import time

    from pymavlink.dialects.v20 import common as m2

    import tty

    master, slave = pty.openpty()
    tty.setraw(slave)  # no echo before the bridge sets it raw itself
    stats = tmp_path / "bridge.json"
    p = subprocess.Popen([find_executable("quadpath-mavlink"), "--mavlink", f"serial:{os.ttyname(slave)}:921600",
                          "--lcm-url", "memq://", "--duration", "2.5", "--stats-json", str(stats)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hb = m2.MAVLink_heartbeat_message(2, 12, 129, 3 << 16, 4, 3).pack(m2.MAVLink(None, srcSystem=7, srcComponent=1))
    got, parser = [], m2.MAVLink(None)
    parser.robust_parsing = True
    end = time.monotonic() + 2.3  # the bridge locks on 1.5 s (--lock-window) after the first heartbeat
    while time.monotonic() < end:
        os.write(master, hb[:5])  # a frame in two reads: the serial parser keeps its state across them
        time.sleep(0.01)
        os.write(master, hb[5:])
        if select.select([master], [], [], 0.2)[0]:
            got += [m for m in (parser.parse_buffer(os.read(master, 4096)) or [])
                    if m.get_type() == "HEARTBEAT" and m.get_srcComponent() != 1]
    out, err = p.communicate(timeout=10)
    os.close(master)
    os.close(slave)
    assert p.returncode == 0, err
    assert got and all(m.type == 18 and m.get_srcComponent() == 191 and m.get_srcSystem() == 7 for m in got)
    s = json.loads(stats.read_text())
    assert s["target_system"] == 7 and s["counters"]["heartbeats"] >= 10 and s["mavlink"]["bad_frames"] == 0
