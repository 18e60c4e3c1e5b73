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
