"""quadpath-node: the real executable over real LCM in a private network namespace (issue 4).

Failure paths: no state, stale state, NaN state, garbage bytes, bad flags, SIGINT/SIGTERM; plus the path
sources (built-in, CSV, path_t message), the config file and the LCM URL.
"""
import math
import statistics
import subprocess

import pytest

from lcm_fixtures import lcm_scenario, private_netns  # noqa: F401 (fixtures)
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import velocity_command_t as _C

# velocity_command_t.status codes, the STATUS_* constants of lcm_types/velocity_command_t.lcm
TRACKING, END_REACHED, INVALID = _C.STATUS_TRACKING, _C.STATUS_END_REACHED, _C.STATUS_INVALID_STATE
STALE, NO_STATE, STOPPING = _C.STATUS_STALE_STATE, _C.STATUS_NO_STATE, _C.STATUS_STOPPING

RATE = 50.0
TIMEOUT = 0.2  # --state-timeout used below [s]
PERIOD = 1.0 / RATE
ON_PATH = (8.1, 0.0, 1.0, math.pi / 2)  # 0.1 m outside the ellipse's start, facing along it


def node(*args):
    return subprocess.run([find_executable("quadpath-node"), *args], capture_output=True, text=True, timeout=30)


def age(c):
    """The age of the state a command answers when the node computed it, from the node's own stamps [s]
    (command utime - state utime; both wall clock on this machine, so it includes the delivery delay)."""
    return (c["utime"] - c["state_utime"]) * 1e-6


def answering(res, i, max_age=None):
    """Commands computed from a state sent in phase i (by the state_seq the node stamped on them), optionally
    only those computed while that state was younger than max_age [s]; never the final stopping hover."""
    ph = res["phases"][i]
    return [c for c in res["commands"] if c["status"] != STOPPING and ph["first_seq"] is not None
            and ph["first_seq"] <= c["state_seq"] <= ph["last_seq"] and (max_age is None or age(c) < max_age)]


def computed_during(res, i, skip=0.0):
    """Commands the node computed (by its own utime) in phase i, later than `skip` s after it began."""
    ph = res["phases"][i]
    return [c for c in res["commands"] if c["status"] != STOPPING
            and ph["start_us"] + skip * 1e6 <= c["utime"] <= ph["end_us"]]


def is_hover(c):
    return all(v == 0.0 for v in c["v"])


# ---- bad flags: one line naming the problem, exit 2, nothing published ----

@pytest.mark.parametrize("args, names", [
    (["--rate", "abc"], "--rate"),
    (["--rate", "0"], "--rate"),
    (["--rate"], "--rate"),
    (["--bogus"], "--bogus"),
    (["stray"], "stray"),
    (["--k", "1,2"], "--k"),
    (["--speed-mode", "fast"], "--speed-mode"),
    (["--state-timeout", "-1"], "--state-timeout"),
    (["--path", "circle"], "circle"),
    (["--path", "/nonexistent/dir/path.csv"], "/nonexistent/dir/path.csv"),
    (["--path", "ellipse:a=8,q=2"], "q"),
    (["--vmax", "-1"], "vmax"),
    (["--config", "/nonexistent.conf"], "/nonexistent.conf"),
])
def test_bad_flag_is_one_line_naming_it_and_exit_2(args, names):
    r = node(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("quadpath-node: error:")
    assert names in lines[0]
    assert r.stdout == ""


def test_bad_path_file_row_names_file_and_line(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y,z\n0,0,1\n1,zz,1\n")
    r = node("--path", str(f))
    assert r.returncode == 2
    assert str(f) in r.stderr and "line 3" in r.stderr


def test_help_and_version_exit_0():
    h = node("--help")
    assert h.returncode == 0 and "--state-timeout" in h.stdout and "exit codes" in h.stdout
    v = node("--version")
    assert v.returncode == 0 and v.stdout.startswith("quadpath-node ")


def test_bad_flags_publish_nothing(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", "-5"], "stats": False, "startup": 0.5,
                        "phases": [{"kind": "silence", "duration": 0.5}]})
    assert res["rc"] == 2
    assert res["messages_seen"] == 0


# ---- the loop ----

def test_tracks_a_fresh_state_then_hovers_when_it_goes_stale(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE), "--state-timeout", str(TIMEOUT)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 1.0, "pose": ON_PATH},
                                   {"kind": "silence", "duration": 1.0}]})
    assert res["rc"] == 0, res["stderr"]
    # Judged by the node's own fields: a command answering a state younger than the timeout must track; one
    # answering the last state once it is well past the timeout must hover (no harness arrival times used).
    tracking = answering(res, 0, max_age=TIMEOUT)
    assert len(tracking) > 30
    assert all(c["status"] == TRACKING for c in tracking)
    assert all(math.hypot(c["v"][0], c["v"][1]) > 0.5 for c in tracking)  # V_d > 0: it moves along the path
    last = res["phases"][0]["last_seq"]
    stale = [c for c in res["commands"] if c["state_seq"] == last and c["status"] != STOPPING and age(c) > TIMEOUT + 0.1]
    assert len(stale) > 20
    assert all(c["status"] == STALE and is_hover(c) for c in stale)
    # Once stale, it stays stale until a new state comes (none does), and never before the timeout.
    cmds = [c for c in res["commands"] if c["status"] != STOPPING]
    first = next(k for k, c in enumerate(cmds) if c["status"] == STALE)
    assert all(c["status"] == STALE for c in cmds[first:])
    assert cmds[first]["state_seq"] == last and age(cmds[first]) > TIMEOUT
    # The watchdog fires within a period of the timeout (generous margin for a loaded machine).
    assert age(cmds[first]) < TIMEOUT + 0.25


def test_a_vehicle_that_never_moves_is_reported_stalled_and_counted(lcm_scenario):
    # issue 9: the controller's Status::Stalled reaches the command (its own status, the command kept, not a
    # hover) and the node's counters. The harness holds one pose: the progress never advances.
    res = lcm_scenario({"args": ["--rate", str(RATE), "--stall-timeout", "1", "--state-timeout", "1"],
                        "signal": "SIGINT", "phases": [{"kind": "states", "duration": 2.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    cmds = [c for c in res["commands"] if c["status"] != STOPPING]
    stalled = [c for c in cmds if c["status"] == _C.STATUS_STALLED]
    assert len(stalled) > 20, [c["status"] for c in cmds]
    first = next(k for k, c in enumerate(cmds) if c["status"] == _C.STATUS_STALLED)
    assert all(c["status"] == TRACKING for c in cmds[:first] if c["status"] != _C.STATUS_NO_STATE)
    assert all(c["status"] == _C.STATUS_STALLED for c in cmds[first:])      # stays stalled: it never moves
    assert all(math.hypot(c["v"][0], c["v"][1]) > 0.5 for c in stalled)   # the command is kept, flagged
    assert res["stats"]["commands_by_status"]["stalled"] == len(stalled)


def test_hover_with_status_4_before_any_state(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "silence", "duration": 0.6}]})
    assert res["rc"] == 0
    cmds = [c for c in res["commands"] if c["status"] != STOPPING]
    assert len(cmds) >= 20
    assert all(c["status"] == NO_STATE and is_hover(c) for c in cmds)


def test_nan_state_gives_hover_and_is_counted(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "nan", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0
    # Commands computed well into the NaN phase that still answer the last good state must hover.
    last_good = res["phases"][0]["last_seq"]
    bad = [c for c in computed_during(res, 1, skip=0.15) if c["state_seq"] == last_good]
    assert len(bad) >= 10 and all(c["status"] == INVALID and is_hover(c) for c in bad)
    assert all(c["status"] == INVALID and is_hover(c) for c in res["commands"] if c["status"] == INVALID)
    after = answering(res, 2, max_age=TIMEOUT)
    assert len(after) >= 10 and all(c["status"] == TRACKING for c in after)
    assert all(math.isfinite(v) for c in res["commands"] for v in c["v"])
    assert res["stats"]["states_invalid"] == res["sent"]["nan"]
    assert res["stats"]["states_received"] == res["sent"]["states"] + res["sent"]["nan"]


def test_garbage_bytes_on_the_state_channel_give_hover_and_are_counted(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "garbage", "duration": 0.6, "rate": 200},
                                   {"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    last_good = res["phases"][0]["last_seq"]
    bad = [c for c in computed_during(res, 1, skip=0.15) if c["state_seq"] == last_good]
    assert len(bad) >= 10 and all(c["status"] == INVALID and is_hover(c) for c in bad)
    after = answering(res, 2, max_age=TIMEOUT)
    assert len(after) >= 10 and all(c["status"] == TRACKING for c in after)
    assert res["stats"]["states_undecodable"] == res["sent"]["garbage"]
    assert res["stats"]["loop_heap_allocations"] == 0


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_signal_publishes_hover_prints_stats_and_exits_0(lcm_scenario, sig):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": sig,
                        "phases": [{"kind": "states", "duration": 0.8, "pose": ON_PATH}]})
    assert res["rc"] == 0
    last = res["commands"][-1]
    assert last["status"] == STOPPING and is_hover(last)
    out = res["stdout"]
    assert f"stopped ({sig})" in out
    for needle in ("Hz (target 50.000 Hz;", "jitter", "p50", "p99", "max", "overruns", "received", "dropped",
                   "commands:", "liblcm included): 0"):
        assert needle in out, needle
    st = res["stats"]
    assert st["stopped_by"] == sig
    assert st["commands_sent"] == len(res["commands"])  # every command reached the listener, none extra
    assert st["states_received"] == res["sent"]["states"]
    assert st["states_lost"] == 0


def test_runs_at_1khz_without_allocating(lcm_scenario):
    # Real-time scheduling requested: on a shared machine a normal-priority 1 kHz loop loses deadlines
    # to other processes (measured here under load: 1.5-6 % of them), which no loop design can prevent.
    # How well the rate is held is a timing figure, measured by benchmarks/bench_loop.py (conventions:
    # timing belongs in benchmarks): a 1 % bound here failed once in ~10 runs on the loaded 2-core machine.
    res = lcm_scenario({"args": ["--rate", "1000", "--duration", "2", "--realtime"],
                        "phases": [{"kind": "states", "duration": 2.3, "rate": 200, "pose": ON_PATH}]})
    assert res["rc"] == 0
    if "SCHED_FIFO" in res["stderr"]:
        pytest.skip("SCHED_FIFO refused here (needs root or CAP_SYS_NICE): 1 kHz deadlines not guaranteed; "
                    f"measured rate {res['stats']['rate_hz']:.1f} Hz, overruns {res['stats']['overruns']}")
    st = res["stats"]
    assert st["cycles"] == 2000
    # At 1 kHz, not at some other rate (the period is 1 ms, not 10): the median interval between the node's own
    # command stamps is the period, whatever a few late cycles on a shared machine do to the mean rate (which fell to
    # 890 Hz in one CI run of ~20 under load; bench_loop.py measures how well the rate is held).
    stamps = sorted(c["utime"] for c in res["commands"] if c["status"] != STOPPING)
    intervals = [b - a for a, b in zip(stamps, stamps[1:])]
    assert len(intervals) > 1500
    assert 950 <= statistics.median(intervals) <= 1050, statistics.median(intervals)  # [us]
    assert 500.0 < st["rate_hz"] <= 1001.0
    assert st["loop_heap_allocations"] == 0


def test_publishes_status_and_the_path_it_follows(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE), "--status-rate", "5"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 1.0, "pose": ON_PATH}]})
    assert len(res["statuses"]) >= 4
    assert res["statuses"][-1]["states_received"] > 50
    p = res["paths"][0]
    assert p["closed"] and p["n"] > 700
    assert p["x"][0] == pytest.approx(8.0, abs=1e-6) and p["z"][0] == pytest.approx(1.0)


def test_path_from_a_csv_file(lcm_scenario, tmp_path):
    f = tmp_path / "line.csv"
    f.write_text("# a straight line\nx,y,z\n0,0,2\n10,0,2\n")
    res = lcm_scenario({"args": ["--path", str(f), "--rate", str(RATE), "--status-rate", "5"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.6, "pose": (3.0, 0.5, 2.0, 0.0)}]})
    cmds = answering(res, 0, max_age=TIMEOUT)
    assert cmds and all(c["status"] == TRACKING for c in cmds)
    assert cmds[-1]["ref"][0] == pytest.approx(3.0, abs=0.06)
    assert cmds[-1]["ref"][1] == pytest.approx(0.0, abs=1e-9)
    assert cmds[-1]["err"][1] == pytest.approx(-0.5, abs=1e-9)
    assert not res["paths"][0]["closed"]


def test_path_from_a_path_message(lcm_scenario):
    pts = [[0.0, 0.0, 1.5], [0.0, 20.0, 1.5]]
    res = lcm_scenario({"args": ["--path-channel", "QUADPATH_REF", "--rate", str(RATE), "--path-wait", "5",
                                 "--status-rate", "5"],
                        "signal": "SIGINT", "startup": 0.3,
                        "phases": [{"kind": "path", "points": pts, "duration": 1.0, "rate": 50,
                                    "then_states": (0.4, 5.0, 1.5, 1.5707963)}]})
    assert res["rc"] == 0, res["stderr"]
    cmds = [c for c in res["commands"] if c["status"] == TRACKING]
    assert cmds, res["stderr"]
    assert cmds[-1]["ref"][0] == pytest.approx(0.0, abs=1e-9)
    assert cmds[-1]["ref"][1] == pytest.approx(5.0, abs=0.06)
    assert res["paths"][0]["y"][0] == pytest.approx(0.0) and res["paths"][0]["name"] == "lcm:QUADPATH_REF"


def test_no_path_message_is_an_error_naming_the_channel(lcm_scenario):
    res = lcm_scenario({"args": ["--path-channel", "NOPE", "--path-wait", "0.5"], "stats": False,
                        "phases": [{"kind": "silence", "duration": 1.0}]})
    assert res["rc"] == 2
    assert "NOPE" in res["stderr"]
    assert "QUADPATH_COMMAND" not in res["channels_seen"]


def test_config_file_and_flags_on_top(lcm_scenario, tmp_path):
    cfg = tmp_path / "node.conf"
    cfg.write_text("# quadpath-node settings\nrate = 20\ncommand-channel = CMD_FROM_CONFIG\nvmax = 1.0\n"
                   "speed-mode = constant\n")
    res = lcm_scenario({"args": ["--config", str(cfg), "--rate", "25"], "signal": "SIGINT",
                        "channels": {"command": "CMD_FROM_CONFIG"},
                        "phases": [{"kind": "states", "duration": 1.0, "pose": ON_PATH}]})
    assert res["rc"] == 0
    assert "QUADPATH_COMMAND" not in res["channels_seen"]
    cmds = [c for c in res["commands"] if c["status"] == TRACKING]
    assert 20 <= len(cmds) <= 28  # 25 Hz (the flag beats the file's 20) for about 1 s
    assert all(c["vd"] == pytest.approx(1.0) for c in cmds)  # constant V_d = vmax from the file


def test_bad_config_line_names_file_and_line(tmp_path):
    cfg = tmp_path / "bad.conf"
    cfg.write_text("rate = 50\nwarp = 9\n")
    r = node("--config", str(cfg))
    assert r.returncode == 2
    assert str(cfg) in r.stderr and "line 2" in r.stderr and "warp" in r.stderr


def test_lcm_url_flag_beats_the_environment(lcm_scenario):
    other = "udpm://239.255.76.68:7668?ttl=0"
    res = lcm_scenario({"args": ["--lcm-url", other, "--rate", str(RATE)], "signal": "SIGINT", "listen_url": other,
                        "phases": [{"kind": "silence", "duration": 0.5}]})
    assert len(res["commands"]) >= 15  # heard on the flag's URL, not on $LCM_DEFAULT_URL


def test_lcm_default_url_from_the_environment(lcm_scenario):
    other = "udpm://239.255.76.69:7669?ttl=0"
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "silence", "duration": 0.5}]}, url=other)
    assert len(res["commands"]) >= 15


def test_realtime_request_runs_and_warns_clearly_when_refused(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE), "--realtime"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0
    warnings = [ln for ln in res["stderr"].splitlines() if "warning" in ln]
    assert all(("SCHED_FIFO" in w) or ("mlockall" in w) for w in warnings)
    assert len([c for c in res["commands"] if c["status"] == TRACKING]) > 15


def test_trigger_on_state_answers_every_state_and_still_watches(lcm_scenario):
    res = lcm_scenario({"args": ["--trigger", "state", "--rate", str(RATE), "--state-timeout", str(TIMEOUT)],
                        "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 1.0, "rate": 80, "pose": ON_PATH},
                                   {"kind": "silence", "duration": 0.8}]})
    assert res["rc"] == 0
    answered = [c["state_seq"] for c in res["commands"] if c["status"] == TRACKING]
    assert answered == list(range(res["sent"]["states"]))  # one command per state, in order, none skipped
    last = res["phases"][0]["last_seq"]
    stale = [c for c in res["commands"] if c["state_seq"] == last and c["status"] != STOPPING and age(c) > TIMEOUT + 0.1]
    assert len(stale) > 10 and all(c["status"] == STALE and is_hover(c) for c in stale)
    assert res["stats"]["loop_heap_allocations"] == 0


def test_bad_trigger_is_rejected():
    r = node("--trigger", "sometimes")
    assert r.returncode == 2 and "--trigger" in r.stderr


def test_loop_probe_times_every_answer_of_a_state_triggered_node(private_netns, tmp_path):  # noqa: F811
    from quadpath.onboard.netns import netns_command

    out = tmp_path / "probe.json"
    script = (f"{find_executable('quadpath-node')} --trigger state --duration 2.5 --quiet >/dev/null & "
              f"sleep 0.3; {find_executable('quadpath-loop-probe')} --rate 100 --duration 1 --warmup 0.5 "
              f"--json {out} >/dev/null; wait")
    r = subprocess.run(netns_command(["sh", "-c", script]), capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    import json

    p = json.loads(out.read_text())
    # 0.5 s warm-up + 1 s at 100 Hz = 150 deadlines of the probe's own timer; on a loaded 2-core machine the
    # probe itself misses one now and then (149 seen once), and its rate is measured in benchmarks/, not here.
    assert p["states_sent"] >= 140
    assert p["matched"] >= 95                        # ~100 timed states, each answered once
    assert p["round_trip_us"]["count"] == p["matched"]
    assert 0 < p["round_trip_us"]["p50"] < 100000    # an answer, not a timeout


# ---- review fixes ----

def test_source_longer_than_the_reserved_capacity_is_refused_without_allocating(lcm_scenario):
    # A well-formed state whose `source` would not fit the 256 bytes reserved for it: decoding it would grow
    # the string (allocate in the loop), so the node refuses it as undecodable: hover, counted.
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "long_source", "duration": 0.5, "length": 300, "pose": ON_PATH},
                                   {"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    assert st["states_undecodable"] == res["sent"]["long_source"] > 0
    assert st["loop_heap_allocations"] == 0
    last_good = res["phases"][0]["last_seq"]
    bad = [c for c in computed_during(res, 1, skip=0.15) if c["state_seq"] == last_good]
    assert len(bad) >= 10 and all(c["status"] == INVALID and is_hover(c) for c in bad)
    assert not [c for c in res["commands"] if c["status"] == TRACKING and
                res["phases"][0]["last_seq"] < c["state_seq"] < res["phases"][2]["first_seq"]]


def test_a_finite_state_far_beyond_any_flight_gives_hover_and_no_nan_command(lcm_scenario):
    # Finite but extreme (1e308 m): it used to be flown (the controller stayed finite on it); since issue 21 it is
    # beyond --max-position (1e6 m), so refused and hovered on as a NaN state is, every number still finite.
    huge = (1e308, -1e308, 1e308, 0.0)
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": huge}]})
    assert res["rc"] == 0, res["stderr"]
    assert res["stats"]["states_implausible"] == res["sent"]["states"] > 30
    assert answering(res, 0) == []  # no command computed on one
    for c in res["commands"]:
        assert all(math.isfinite(v) for v in [*c["v"], *c["ref"], *c["err"], c["vd"], c["progress"]]), c
    hovers = [c for c in res["commands"] if c["status"] == INVALID]
    assert len(hovers) >= 10 and all(is_hover(c) for c in hovers)


def test_sigterm_while_waiting_for_the_path_is_an_orderly_stop(lcm_scenario):
    res = lcm_scenario({"args": ["--path-channel", "NOPE", "--path-wait", "20"], "signal": "SIGTERM",
                        "stats": False, "phases": [{"kind": "silence", "duration": 0.8}]})
    assert res["rc"] == 0, (res["rc"], res["stderr"])
    assert "stopped (SIGTERM) while waiting for the path on 'NOPE'" in res["stderr"]
    assert res["commands"] == []


def test_path_is_published_once_at_start_and_again_on_request(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE), "--status-rate", "10"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 1.0, "pose": ON_PATH},
                                   {"kind": "request", "channel": "QUADPATH_PATH_REQUEST", "duration": 0.5}]})
    assert res["rc"] == 0, res["stderr"]
    assert len(res["statuses"]) >= 8                       # status at 10 Hz...
    # ...but the path once at start (heard when the harness next reads: before or in phase 0), once on request
    assert len(res["paths"]) == 2 and res["paths"][0]["phase"] <= 0 and res["paths"][1]["phase"] == 1
    assert res["stats"]["loop_heap_allocations"] == 0


def test_nothing_but_the_node_s_own_channels_on_the_bus(lcm_scenario):
    # The liblcm warm-up before the loop uses the node's own path message: no extra channel in any recording.
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    # (LCM_SELF_TEST is liblcm's own start-up self test of every udpm LCM instance, the harness's included)
    assert set(res["channels_seen"]) - {"LCM_SELF_TEST"} == {"QUADPATH_STATE", "QUADPATH_COMMAND", "QUADPATH_STATUS",
                                                             "QUADPATH_PATH"}
    assert res["stats"]["loop_heap_allocations"] == 0


def test_reported_rate_is_measured_and_hover_count_excludes_the_stop(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "silence", "duration": 1.0}]})
    st = res["stats"]
    # rate_hz from the wake-up times (cycles - 1 over first-to-last wake), deadline_rate_hz from deadlines
    assert "deadline_rate_hz" in st and abs(st["rate_hz"] - RATE) / RATE < 0.05
    assert st["rate_hz"] != st["deadline_rate_hz"]  # a measured figure is never exactly the nominal one
    hovers = [c for c in res["commands"] if c["status"] != STOPPING]
    assert st["hover_commands"] == len(hovers) == st["commands_sent"] - 1


def test_flies_a_speed_table_without_allocating(lcm_scenario, tmp_path):
    # --speed-table: V_d(s) from a CSV s,v (what quadpath-plan --write-profile writes), flown by the node's loop
    # with no heap allocation; at the ellipse's start (s = 0) the table says 0.7 m/s.
    table = tmp_path / "profile.csv"
    table.write_text("# test table\ns,v\n0,0.7\n20,1.4\n38.7,0.7\n")
    res = lcm_scenario({"args": ["--rate", str(RATE), "--speed-table", str(table)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 1.0, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    tracking = [c for c in answering(res, 0) if c["status"] == TRACKING]
    assert len(tracking) >= 20
    assert all(abs(c["vd"] - 0.7) < 0.01 for c in tracking), [c["vd"] for c in tracking[:5]]
    assert res["stats"]["loop_heap_allocations"] == 0


def test_a_bad_speed_table_is_refused_before_anything_is_published(tmp_path):
    table = tmp_path / "bad.csv"
    table.write_text("s,v\n0,1\n0,2\n")
    r = node("--speed-table", str(table))
    assert r.returncode == 2
    assert f"{table}:3" in r.stderr and "increase strictly" in r.stderr
    longer = tmp_path / "longer.csv"
    longer.write_text("s,v\n0,1\n500,1\n")  # a table of a longer path than the default ellipse (38.8 m)
    r = node("--speed-table", str(longer))
    assert r.returncode == 2 and "table_s" in r.stderr, r.stderr
