"""quadpath-node against what a datagram on the bus, a signal or a file can do to it (issue 8): states judged
by their own utime and seq, every catchable terminating signal, rate-limited path requests, path_t bombs,
special files. The real executable over real LCM in a private network namespace.
"""
import math
import os
import signal
import subprocess
import time

import pytest

from lcm_fixtures import lcm_scenario, private_netns  # noqa: F401 (fixtures)
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import PATH_REFUSAL, STATUS, controller_status_t, velocity_command_t

RATE = 50.0
TIMEOUT = 0.2  # the node's default --state-timeout [s]
ON_PATH = (8.1, 0.0, 1.0, math.pi / 2)
C = velocity_command_t
HOVERS = {C.STATUS_INVALID_STATE, C.STATUS_STALE_STATE, C.STATUS_NO_STATE, C.STATUS_STOPPING}


def node(*args, timeout=30):
    return subprocess.run([find_executable("quadpath-node"), *args], capture_output=True, text=True, timeout=timeout)


def computed_during(res, i, skip=0.0):
    ph = res["phases"][i]
    return [c for c in res["commands"] if c["status"] != C.STATUS_STOPPING
            and ph["start_us"] + skip * 1e6 <= c["utime"] <= ph["end_us"]]


def is_hover(c):
    return all(v == 0.0 for v in c["v"])


def answering(res, i):
    ph = res["phases"][i]
    return [c for c in res["commands"] if c["status"] != C.STATUS_STOPPING and ph["first_seq"] is not None
            and ph["first_seq"] <= c["state_seq"] <= ph["last_seq"]]


# ---- the state's own stamp and seq ----

@pytest.mark.parametrize("offset, counter", [(-1.0, "states_too_old"), (-86400.0 * 365, "states_too_old"),
                                             (5.0, "states_from_future")])
def test_a_state_stamped_too_old_or_in_the_future_gives_a_stale_hover_and_is_counted(lcm_scenario, offset, counter):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "states", "duration": 0.8, "pose": ON_PATH, "stamp_offset": offset},
                                   {"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    assert st[counter] == res["sent"]["offset_states"] > 30  # every one refused, by its reason
    bad = computed_during(res, 1, skip=TIMEOUT + 0.05)
    assert len(bad) >= 20
    assert all(c["status"] == C.STATUS_STALE_STATE and is_hover(c) for c in bad)
    assert not [c for c in answering(res, 1) if c["status"] == C.STATUS_TRACKING]  # never tracked one
    assert st["stale_by_stamp"] >= len(bad)
    after = [c for c in answering(res, 2) if (c["utime"] - c["state_utime"]) * 1e-6 < TIMEOUT]
    assert len(after) >= 10 and all(c["status"] == C.STATUS_TRACKING for c in after)
    assert st["loop_heap_allocations"] == 0


def test_trust_arrival_time_judges_by_arrival_only(lcm_scenario):
    # A sender whose clock is a day behind: refused by default, followed with --trust-arrival-time.
    res = lcm_scenario({"args": ["--rate", str(RATE), "--trust-arrival-time"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.8, "pose": ON_PATH, "stamp_offset": -86400.0}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    assert st["states_too_old"] == 0 and st["trust_arrival_time"] is True
    tracking = [c for c in answering(res, 0) if c["status"] == C.STATUS_TRACKING]
    assert len(tracking) >= 25
    assert "not judged: --trust-arrival-time" in res["stdout"]


def test_the_same_message_replayed_gives_a_stale_hover(lcm_scenario):
    # One state's bytes published again and again (seq frozen): accepted once, then never again.
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "replay", "duration": 1.0, "rate": 100, "pose": ON_PATH},
                                   {"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    assert st["states_replayed"] + st["states_too_old"] == res["sent"]["replays"] - 1
    assert st["states_replayed"] > 5  # while its stamp is young: its seq is the one held
    late = computed_during(res, 1, skip=TIMEOUT + 0.05)
    assert len(late) >= 30 and all(c["status"] == C.STATUS_STALE_STATE and is_hover(c) for c in late)
    after = [c for c in answering(res, 2) if (c["utime"] - c["state_utime"]) * 1e-6 < TIMEOUT]
    assert len(after) >= 10 and all(c["status"] == C.STATUS_TRACKING for c in after)


# ---- a state no vehicle can be in (issue 21: a state at 1e30 m was followed at up to 3.5 m/s) ----

@pytest.mark.parametrize("args, pose", [
    ([], (1e30, 0.0, 1.0, math.pi / 2)),                        # beyond the default --max-position (1e6 m)
    ([], (8.1, -2e6, 1.0, math.pi / 2)),
    (["--max-position", "5"], ON_PATH),                         # x = 8.1 m beyond a bound of 5 m
])
def test_a_state_no_vehicle_can_be_in_gives_hover_and_is_counted(lcm_scenario, args, pose):
    good = (4.0, 0.0, 1.0, math.pi / 2) if args else ON_PATH  # within every bound given
    res = lcm_scenario({"args": ["--rate", str(RATE), *args], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": good},
                                   {"kind": "states", "duration": 0.8, "pose": pose},
                                   {"kind": "states", "duration": 0.5, "pose": good}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    ph = res["phases"][1]
    far = ph["last_seq"] - ph["first_seq"] + 1
    assert st["states_implausible"] == far > 30  # every one refused
    bad = computed_during(res, 1, skip=0.05)
    assert len(bad) >= 30
    assert all(c["status"] == C.STATUS_INVALID_STATE and is_hover(c) for c in bad)  # hover, as for NaN
    assert not answering(res, 1)  # no command ever answered one of them
    assert st["states_lost"] <= far  # a count of messages, never 9.2e18
    after = [c for c in answering(res, 2) if (c["utime"] - c["state_utime"]) * 1e-6 < TIMEOUT]
    assert len(after) >= 10 and all(c["status"] in (C.STATUS_TRACKING, C.STATUS_END_REACHED) for c in after)
    assert st["loop_heap_allocations"] == 0
    assert "beyond the bounds" in res["stdout"]


# Runs a program from a small Python (its fork is small: ru_maxrss counts a child's memory before exec too) and
# prints the program's peak RSS [kB] and exit code.
_PEAK_RSS = ("import os, sys\npid = os.fork()\nif pid == 0:\n    os.execv(sys.argv[1], sys.argv[1:])\n"
             "_, status, usage = os.wait4(pid, 0)\nprint(usage.ru_maxrss, os.waitstatus_to_exitcode(status))")


def _write_with_a_long_line(path, head, n, tail="\n"):
    with open(path, "w") as f:
        f.write(head)
        for _ in range(n >> 20):
            f.write("9" * (1 << 20))
        f.write(tail)


def test_a_long_bad_line_is_quoted_in_200_bytes_and_memory_stays_bounded(tmp_path):
    # issue 21: one 60 MB line in a --speed-table file was echoed as a 63 MB error line (496 MB of memory).
    import sys

    table, path, conf = tmp_path / "speed.csv", tmp_path / "path.csv", tmp_path / "node.conf"
    _write_with_a_long_line(table, "s,v\n0,1\n", 60 << 20)
    _write_with_a_long_line(path, "0,0,1\n", 60 << 20)
    conf.write_text("rate = 20\nvmax = " + "7" * 900_000 + "\n")
    for args, word, rss_mb in ((["--speed-table", str(table)], "longer than 4096 bytes", 100),
                               (["--path", str(path)], "longer than 4096 bytes", 100),
                               (["--config", str(conf)], "longer than 8192 bytes", 30)):
        r = subprocess.run([sys.executable, "-c", _PEAK_RSS, find_executable("quadpath-node"), *args],
                           capture_output=True, text=True, timeout=60)
        peak_kb, code = (int(x) for x in r.stdout.split())
        assert code == 2, r.stderr[:500]
        assert len(r.stderr.splitlines()) == 1 and word in r.stderr, r.stderr[:500]
        assert len(r.stderr.encode()) < 600, len(r.stderr)  # 200 bytes of the line, the file and the reason
        assert peak_kb < rss_mb * 1024, (args[0], peak_kb)  # the file once (60 MB), no copy of the line
        print(f"{args[0]}: {len(r.stderr.encode())} bytes of error, peak RSS {peak_kb / 1024:.0f} MB")


# ---- signals ----

CATCHABLE = ["SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGVTALRM", "SIGPROF", "SIGXCPU", "SIGXFSZ",
             "SIGIO", "SIGPWR"]


@pytest.mark.parametrize("sig", CATCHABLE)
def test_every_catchable_terminating_signal_ends_with_the_final_hover(lcm_scenario, sig):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": sig,
                        "phases": [{"kind": "states", "duration": 0.6, "pose": ON_PATH}]})
    assert res["rc"] == 0, (res["rc"], res["stderr"])
    last = res["commands"][-1]
    assert last["status"] == C.STATUS_STOPPING and is_hover(last)
    # by its name (SIGIO is also SIGPOLL: the same number)
    assert getattr(signal, res["stats"]["stopped_by"]) == getattr(signal, sig)
    assert f"stopped ({res['stats']['stopped_by']})" in res["stdout"]
    assert res["stats"]["commands_sent"] == len(res["commands"])


def test_a_realtime_signal_ends_with_the_final_hover_too(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGRTMIN",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH}]})
    assert res["rc"] == 0, res["stderr"]
    assert res["commands"][-1]["status"] == C.STATUS_STOPPING
    assert res["stats"]["stopped_by"] == "SIGRTMIN"


def test_sigpipe_does_not_stop_it(lcm_scenario):
    res = lcm_scenario({"args": ["--rate", str(RATE)], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.5, "pose": ON_PATH},
                                   {"kind": "signal", "signal": "SIGPIPE", "duration": 0.6}]})
    assert res["rc"] == 0, res["stderr"]
    assert res["phases"][1]["alive"]
    assert len(computed_during(res, 1, skip=0.1)) >= 20  # still commanding after the SIGPIPE
    assert res["stats"]["stopped_by"] == "SIGINT"


def test_a_signal_stops_it_while_the_config_or_path_loads_from_a_fifo_never(tmp_path):
    # A FIFO used to hang the node (and SIGTERM was ignored): it is refused at once now, before any wait.
    fifo = tmp_path / "p.fifo"
    os.mkfifo(fifo)
    for args in (["--path", str(fifo)], ["--path", f"csv:{fifo}"], ["--config", str(fifo)]):
        t0 = time.monotonic()
        r = node(*args, timeout=10)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.count("\n") == 1 and "FIFO" in r.stderr and str(fifo) in r.stderr
        assert time.monotonic() - t0 < 5.0  # refused, not read until a timeout


# ---- files and flags ----

@pytest.mark.parametrize("args, names", [
    (["--config", "/dev/zero"], "/dev/zero"),      # used to end in silent defaults
    (["--path", "/dev/zero"], "/dev/zero"),
    (["--state-timeout", "1e300"], "--state-timeout"),  # used to overflow
    (["--state-timeout", "61"], "--state-timeout"),
    (["--duration", "1e300"], "--duration"),
    (["--path-wait", "1e300"], "--path-wait"),
    (["--max-path-points", "1"], "--max-path-points"),
    (["--future-tolerance", "-0.1"], "--future-tolerance"),
    (["--path-request-interval", "-1"], "--path-request-interval"),
    (["--lookahead", "99999999999"], "--lookahead"),
    (["--stats-json", "/nonexistent/dir/s.json"], "/nonexistent/dir"),
    (["--state-channel", "C" * 64], "--state-channel"),
    (["--max-position", "0"], "--max-position"),
    (["--max-speed", "-1"], "--max-speed"),
    (["--max-yaw-rate", "1e300"], "--max-yaw-rate"),
    (["--vmax", "1" * 100000], "--vmax"),  # a long bad value: one short line
])
def test_bad_file_or_unbounded_number_is_one_line_and_exit_2(args, names):
    r = node(*args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadpath-node: error:") and names in lines[0], r.stderr
    assert r.stdout == ""


def test_a_config_file_larger_than_the_limit_is_refused(tmp_path):
    cfg = tmp_path / "big.conf"
    cfg.write_text("# padding\n" * 200_000)  # 2 MB of comments
    r = node("--config", str(cfg))
    assert r.returncode == 2 and "more than the 1 MiB allowed" in r.stderr and str(cfg) in r.stderr


# ---- path requests and path_t ----

def test_path_requests_are_rate_limited(lcm_scenario):
    # 1-byte requests at 200 Hz for 2.5 s used to get a 25 KB answer each: at most one per second now.
    res = lcm_scenario({"args": ["--rate", str(RATE), "--path-request-interval", "1"], "signal": "SIGINT",
                        "phases": [{"kind": "states", "duration": 0.3, "pose": ON_PATH},
                                   {"kind": "request", "flood": True, "channel": "QUADPATH_PATH_REQUEST",
                                    "duration": 2.5, "rate": 200}]})
    assert res["rc"] == 0, res["stderr"]
    st = res["stats"]
    # every request counted (the last one or two may still be in flight when the stop signal comes)
    assert res["sent"]["requests"] - 2 <= st["path_requests"] <= res["sent"]["requests"]
    assert st["path_requests"] > 300
    in_flood = [p for p in res["paths"] if p["phase"] == 1]
    assert 2 <= len(in_flood) <= 4  # 2.5 s of requests, the interval counted from the publication at start
    assert st["path_answers"] == len(res["paths"])  # the start one included
    assert st["loop_heap_allocations"] == 0


def test_path_bombs_on_the_path_channel_are_refused_and_a_good_path_is_then_taken(lcm_scenario):
    pts = [[0.0, 0.0, 1.5], [0.0, 20.0, 1.5]]
    res = lcm_scenario({"args": ["--path-channel", "QUADPATH_REF", "--path-wait", "10", "--max-path-points", "1000",
                                 "--rate", str(RATE), "--status-rate", "5"],
                        "signal": "SIGINT", "startup": 0.3,
                        "phases": [{"kind": "hostile", "mix": {"path": 1}, "duration": 1.0, "rate": 100,
                                    "max_points": 1000},
                                   {"kind": "path", "points": pts, "duration": 0.2, "rate": 5},
                                   {"kind": "states", "duration": 0.6, "pose": (0.4, 5.0, 1.5, 1.5707963)}]})
    assert res["rc"] == 0, res["stderr"]
    assert res["phases"][0]["alive"]
    sent = res["sent"]["hostile_path"]
    st = res["stats"]
    assert 0.9 * sent <= st["paths_refused"] <= sent  # each bomb refused (UDP may lose the odd 32 KB one)
    assert PATH_REFUSAL[st["path_refusal"]] in ("undecodable", "too large", "invalid")
    last = res["statuses"][-1]
    assert last["paths_refused"] == st["paths_refused"] and last["path_refusal"] == st["path_refusal"]
    tracking = [c for c in res["commands"] if c["status"] == C.STATUS_TRACKING]
    assert len(tracking) >= 15 and tracking[-1]["ref"][1] == pytest.approx(5.0, abs=0.1)
    assert st["loop_heap_allocations"] == 0


def test_only_a_path_bomb_is_an_error_naming_the_limit(lcm_scenario):
    bomb = [[0.0, 0.0, 1.0], [1e6, 0.0, 1.0]]  # 2e7 points once resampled at 5 cm
    res = lcm_scenario({"args": ["--path-channel", "QUADPATH_REF", "--path-wait", "1.0"], "stats": False,
                        "phases": [{"kind": "path", "points": bomb, "duration": 0.5, "rate": 10}]})
    assert res["rc"] == 2
    err = res["stderr"].strip().splitlines()
    assert len(err) == 1 and "QUADPATH_REF" in err[0] and "--max-path-points 100000" in err[0], err
    assert "QUADPATH_COMMAND" not in res["channels_seen"]


def test_status_and_path_codes_are_named():
    assert set(STATUS) >= {C.STATUS_TRACKING, C.STATUS_STALE_STATE, C.STATUS_STALLED}
    assert PATH_REFUSAL[controller_status_t.PATH_TOO_LARGE] == "too large"
    assert signal.SIGPIPE not in [getattr(signal, s) for s in CATCHABLE]
