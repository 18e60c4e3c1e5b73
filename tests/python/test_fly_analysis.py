"""quadpath.onboard.fly.analyze_flight on small synthetic recordings (real MCAP files from the real writer): the
NaN count covers every number of a command, and hover after the cut is judged from the node's own stamps."""
import math

import pytest

from quadpath.onboard import msgs
from quadpath.onboard.fly import analyze_flight
from quadpath.onboard.record import McapLcmWriter

T0_US = 1_700_000_000_000_000
RATE = 50.0
TIMEOUT = 0.2


def write_flight(path, n_states=200, cut_after_s=2.0, hold_s=1.0, tamper=None):
    """A vehicle hovering on a straight path for cut_after_s, then silent; the node commands at 50 Hz,
    tracking until the last state is older than the timeout, hover (status 3) after."""
    p = msgs.path_t()
    p.num_points = 11
    p.x, p.y, p.z = [float(i) for i in range(11)], [0.0] * 11, [1.0] * 11
    p.yaw, p.has_yaw, p.closed, p.name = [0.0] * 11, False, False, "line"
    with McapLcmWriter(path) as w:
        w.write("QUADPATH_PATH", p.encode(), T0_US * 1000)
        last = None
        for i in range(int(cut_after_s * 100)):
            s = msgs.vehicle_state_t()
            s.utime, s.seq, s.position, s.source = T0_US + i * 10_000, i, [i * 0.01, 0.0, 1.0], "t"
            w.write("QUADPATH_STATE", s.encode(), (T0_US + i * 10_000 + 500) * 1000)
            last = s
        for k in range(int((cut_after_s + hold_s) * RATE)):
            c = msgs.velocity_command_t()
            c.utime, c.seq = T0_US + k * 20_000 + 1_000, k
            i = min(int((c.utime - T0_US) // 10_000), last.seq)
            c.state_seq, c.state_utime = i, T0_US + i * 10_000
            if (c.utime - c.state_utime) * 1e-6 > TIMEOUT:
                c.status = msgs.velocity_command_t.STATUS_STALE_STATE
            else:
                c.status, c.velocity_body, c.desired_speed = 0, [1.0, 0.0, 0.0, 0.0], 1.0
                c.reference, c.progress = [i * 0.01, 0.0, 1.0, 0.0], i * 0.01
            if tamper:
                tamper(k, c)
            w.write("QUADPATH_COMMAND", c.encode(), (c.utime + 700) * 1000)
    return (T0_US + int(cut_after_s * 1e6)) * 1000


def test_a_clean_synthetic_flight(tmp_path):
    f = tmp_path / "f.mcap"
    cut = write_flight(f)
    fl = analyze_flight(str(f), cut, RATE, TIMEOUT, settle_s=0.5)
    assert fl["nan_in_commands"] == 0 and fl["hover_after_cut"]
    assert fl["hover_commands_after_cut"] >= 20
    assert TIMEOUT < fl["first_hover_after_cut_s"] <= TIMEOUT + 1 / RATE + 1e-6


@pytest.mark.parametrize("field", ["desired_speed", "error", "reference", "progress"])
def test_nan_in_any_command_field_is_counted(tmp_path, field):
    def tamper(k, c):
        if k == 10:
            if field in ("error", "reference"):
                setattr(c, field, [math.nan, 0.0, 0.0, 0.0])
            else:
                setattr(c, field, math.nan)

    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_flight(f, tamper=tamper), RATE, TIMEOUT, settle_s=0.5)
    assert fl["nan_in_commands"] == 1


def test_a_command_still_moving_long_after_the_last_state_fails_the_hover_check(tmp_path):
    def tamper(k, c):
        if k == 140:  # 0.8 s after the cut, answering a state 0.8 s old, yet not a hover
            c.status, c.velocity_body = 0, [1.0, 0.0, 0.0, 0.0]

    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_flight(f, tamper=tamper), RATE, TIMEOUT, settle_s=0.5)
    assert not fl["hover_after_cut"]


def test_flight_metrics_are_the_analyzers_on_the_same_file(tmp_path):
    """One flight-metrics implementation: quadpath-fly reports what quadpath-analyze computes for the file."""
    from quadpath.analysis import analyze_file

    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_flight(f), RATE, TIMEOUT, settle_s=0.5)
    m = analyze_file(str(f))["metrics"]
    assert fl["rmse_m"] == m["rmse_m"] and math.isfinite(fl["rmse_m"])
    assert fl["travelled_m"] == m["distance_m"] > 1.0
    assert fl["flight_time_s"] == m["airborne_s"]
    assert fl["mean_speed_mps"] == m["mean_speed_mps"]
    assert fl["rmse_converged_m"] <= fl["max_error_converged_m"]


def test_eventlog_counts_come_from_the_reader_without_routing(tmp_path):
    import lcm
    from quadpath.onboard.fly import _count_lcm_log

    src = tmp_path / "f.lcmlog"
    log = lcm.EventLog(str(src), "w", overwrite=True)
    for i in range(7):
        log.write_event(T0_US + i, "A" if i % 2 else "B", msgs.vehicle_state_t().encode())
    log.close()
    assert _count_lcm_log(str(src)) == {"A": 3, "B": 4}


def write_switched_flight(path, gap_at_switch=1, announce=True):
    """A vehicle on the line y = 0 for 1 s, then the node switches to the line y = 1 (a new path_t utime, its status
    announcing it) and the vehicle is on it from 1.2 s to the cut at 2 s; commands at 50 Hz, `gap_at_switch`
    periods apart across the switch."""
    def line(y, utime):
        p = msgs.path_t()
        p.utime, p.num_points = utime, 11
        p.x, p.y, p.z = [float(i) for i in range(11)], [y] * 11, [1.0] * 11
        p.yaw, p.has_yaw, p.closed, p.name = [0.0] * 11, False, False, "line"
        return p.encode()

    switch_us = T0_US + 1_000_000
    with McapLcmWriter(path) as w:
        w.write("QUADPATH_PATH", line(0.0, T0_US), T0_US * 1000)
        w.write("QUADPATH_PATH", line(1.0, switch_us - 5000), (switch_us + 2000) * 1000)
        if announce:
            s = msgs.controller_status_t()
            s.utime, s.path_switches, s.path_utime = switch_us + 1000, 1, switch_us - 5000
            w.write("QUADPATH_STATUS", s.encode(), (switch_us + 1500) * 1000)
        for i in range(300):
            s = msgs.vehicle_state_t()
            y = 0.0 if i < 100 else (1.0 if i >= 120 else 0.05 * (i - 100))
            s.utime, s.seq, s.position, s.source = T0_US + i * 10_000, i, [i * 0.01, y, 1.0], "t"
            w.write("QUADPATH_STATE", s.encode(), (T0_US + i * 10_000 + 500) * 1000)
        t, k = T0_US + 1000, 0
        while t < T0_US + 3_000_000:
            c = msgs.velocity_command_t()
            c.utime, c.seq = t, k
            i = min((t - T0_US) // 10_000, 199)
            c.state_seq, c.state_utime = i, T0_US + i * 10_000
            stale = (c.utime - c.state_utime) * 1e-6 > TIMEOUT
            c.status = msgs.velocity_command_t.STATUS_STALE_STATE if stale else 0
            w.write("QUADPATH_COMMAND", c.encode(), (t + 700) * 1000)
            t += 20_000 * (gap_at_switch if switch_us - 20_000 <= t < switch_us else 1)
            k += 1
    return (T0_US + 2_000_000) * 1000


def test_a_switch_in_flight_is_judged_on_each_path(tmp_path):
    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_switched_flight(f), RATE, TIMEOUT, settle_s=0.2)
    # the converged RMSE before the switch is to the first path (the analyzer keeps the last one, 1 m away)
    assert fl["rmse_converged_m"] == pytest.approx(0.0, abs=1e-9)
    assert fl["path_points"] == 11
    [sw] = fl["path_switches"]
    assert sw["announced"] and sw["utime"] == T0_US + 995_000
    assert sw["rmse_converged_m"] == pytest.approx(0.0, abs=1e-9)  # on the new path after settling
    assert sw["max_command_gap_ms"] == pytest.approx(20.0) and sw["commands_missing"] == 0


def test_a_switch_with_a_command_gap_or_unannounced_is_reported(tmp_path):
    f = tmp_path / "f.mcap"
    fl = analyze_flight(str(f), write_switched_flight(f, gap_at_switch=3, announce=False), RATE, TIMEOUT, settle_s=0.2)
    [sw] = fl["path_switches"]
    assert not sw["announced"]
    assert sw["max_command_gap_ms"] == pytest.approx(60.0)


def test_a_flight_without_a_switch_reports_none(tmp_path):
    f = tmp_path / "f.mcap"
    assert analyze_flight(str(f), write_flight(f), RATE, TIMEOUT, settle_s=0.5)["path_switches"] == []


@pytest.mark.parametrize("arg", ["ellipse@0", "ellipse@12", "ellipse", "@3", "ellipse@x", "circle@1"])
def test_a_bad_switch_path_is_a_usage_error_naming_it(arg, capsys):
    from quadpath.onboard.fly import main

    with pytest.raises(SystemExit) as e:
        main(["--duration", "10", "--switch-path", arg])
    assert e.value.code == 2
    assert "--switch-path" in capsys.readouterr().err


def test_the_switch_message_carries_the_waypoints_or_the_points_with_their_yaw(tmp_path):
    import numpy as np

    import quadpath as qp
    from quadpath.onboard.fly import switch_message

    m = msgs.path_t.decode(switch_message("polyline:points=0,0,1,4,0,1,4,4,1", 123))
    assert (m.utime, m.num_points, m.closed, m.has_yaw) == (123, 3, False, False)
    assert list(m.x) == [0.0, 4.0, 4.0] and list(m.y) == [0.0, 0.0, 4.0]
    csv = tmp_path / "m.csv"
    csv.write_text("x,y,z,yaw\n0,0,1,0\n3,0,1,1.5\n3,3,2,3\n")
    m = msgs.path_t.decode(switch_message(str(csv), 7))
    p = qp.paths.from_spec(str(csv))
    assert m.has_yaw and m.num_points == p.size
    np.testing.assert_array_equal(np.asarray(m.yaw), p.yaw)


def _circle_mcap(path, epoch_at_boot_us, delay_s):
    """The flight of test_analyze_tlog's tlog as quadpath-fly's MCAP would hold it: vehicle_state_t at 10 Hz (ENU,
    body velocities), battery_state_t at 0.5 Hz, at the same wall-clock times as the tlog's records."""
    import test_analyze_tlog as tl

    with McapLcmWriter(path) as w:
        for i in range(int(tl.T_END * 10) + 1):
            t = i / 10
            n, e, d, vn, ve, _, hdg = tl._state(t)
            yaw = math.pi / 2 - hdg
            s = msgs.vehicle_state_t()
            s.utime = epoch_at_boot_us + int(t * 1e6)
            s.seq, s.position, s.yaw, s.source = i, [e, n, -d], yaw, "sim"
            s.velocity_body = [math.cos(yaw) * ve + math.sin(yaw) * vn, -math.sin(yaw) * ve + math.cos(yaw) * vn, 0.0]
            w.write("QUADPATH_STATE", s.encode(), int((s.utime + delay_s * 1e6) * 1000))
            if i % 20 == 0:
                b = msgs.battery_state_t()
                b.utime, b.voltage, b.soc = s.utime, tl.VOLT, 80.0
                b.current = tl.AMPS_AIR if tl.T_UP <= t <= tl.T_DOWN else tl.AMPS_GROUND
                w.write("QUADPATH_BATTERY", b.encode(), int((s.utime + delay_s * 1e6) * 1000))


def test_the_tlog_and_the_mcap_of_one_flight_agree_and_a_wrong_clock_is_caught(tmp_path):
    """compare_tlog_mcap on a tlog and an MCAP of one known flight: agreement within 2 % over the same wall-clock
    window; with the tlog's clock mapped 15 s wrong, its window runs past the landing and the check fails."""
    import test_analyze_tlog as tl
    from quadpath.onboard.fly import TLOG_AGREEMENT, compare_tlog_mcap, format_summary  # noqa: F401

    tlog, mcap = tmp_path / "flight.tlog", tmp_path / "flight.mcap"
    tl.write_tlog(tlog)
    _circle_mcap(mcap, tl.EPOCH_AT_BOOT_US, tl.DELAY_S)
    offset_us = tl.EPOCH_AT_BOOT_US + int(tl.DELAY_S * 1e6)  # wall clock - boot clock, as the tlog's prefixes say
    wall = lambda t: (tl.EPOCH_AT_BOOT_US + int((t + tl.DELAY_S) * 1e6)) * 1000  # noqa: E731
    res = compare_tlog_mcap(str(tlog), str(mcap), wall(10.0), wall(50.0), offset_us)
    assert res["agree"], res
    assert res["distance_difference"] < 0.01 and res["energy_difference"] < 0.01
    w_m, w_t = res["mcap"]["window"], res["tlog"]["window"]
    span = (res["window_wall_ns"][1] - res["window_wall_ns"][0]) * 1e-9
    assert 38.0 <= span <= 40.0  # between the MCAP's battery messages at 10 s and 50 s (0.5 Hz)
    assert abs(w_m["distance_m"] - tl.V * span) / (tl.V * span) < 0.02
    assert abs(res["mcap"]["window"]["energy_wh"] - tl.VOLT * tl.AMPS_AIR * span / 3600) < 0.02 * w_m["energy_wh"]
    assert w_t["modes"] == ["Hold", "Offboard", "Position"]  # the whole log's segments
    wrong = compare_tlog_mcap(str(tlog), str(mcap), wall(10.0), wall(50.0), offset_us - 15_000_000)
    assert not wrong["agree"] and wrong["distance_difference"] > TLOG_AGREEMENT
