"""The onboard loop of quadpath-node written in Python with the `lcm` package: the baseline of bench_loop.py.

Same design and the same definitions as the C++ node: absolute deadlines on CLOCK_MONOTONIC (waiting in
select() on the LCM socket, so states are handled the moment they arrive), the same controller (the
quadpath bindings), the same watchdog and hover, the same statistics (lateness after the deadline, wake-up
to command sent, state received to command sent). Timer slack is set to 1 ns as in the node.

    python bench_loop_python.py --rate HZ --duration S --stats-json FILE [--trigger timer|state] [--realtime]
"""
import argparse
import ctypes
import json
import math
import os
import select
import signal
import sys
import time

import lcm
import numpy as np

import quadpath
from _common import decode_or_none
from quadpath import paths
from quadpath.onboard.msgs import velocity_command_t, vehicle_state_t


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rate", type=float, default=50.0)
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--state-timeout", type=float, default=0.2)
    p.add_argument("--trigger", choices=["timer", "state"], default="timer")
    p.add_argument("--stats-json", required=True)
    p.add_argument("--realtime", action="store_true")
    p.add_argument("--spin-us", type=float, default=0.0)
    a = p.parse_args()
    ctypes.CDLL(None).prctl(29, ctypes.c_ulong(1), 0, 0, 0)  # PR_SET_TIMERSLACK = 1 ns
    warnings = []
    if a.realtime:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
        except OSError as e:
            warnings.append(f"SCHED_FIFO refused: {e}")
    lc = lcm.LCM()
    controller = quadpath.PathFollowingController(paths.ellipse())
    period = int(round(1e9 / a.rate))
    spin = int(a.spin_us * 1e3)
    timeout = int(a.state_timeout * 1e9)
    st = {"latest": None, "rx": 0, "fresh": False, "bad": False}
    lateness, compute, s2c, work = [], [], [], []
    work_start = [0]
    cmd = velocity_command_t()
    cmd.seq = -1
    counts = {"states": 0, "invalid": 0, "undecodable": 0, "commands": 0, "hover": 0}

    def publish(status, out=None, state=None):
        cmd.utime = time.time_ns() // 1000
        cmd.seq += 1
        if out is None:
            cmd.velocity_body = [0.0, 0.0, 0.0, 0.0]
            cmd.desired_speed = 0.0
            counts["hover"] += 1
        else:
            cmd.velocity_body = list(out.command_body)
            cmd.desired_speed = out.desired_speed
            cmd.error = list(out.error)
            cmd.reference = list(out.reference)
            cmd.progress = out.progress
            cmd.index = out.index
        if state is not None:
            cmd.state_utime, cmd.state_seq = state.utime, state.seq
        cmd.status = status
        data = cmd.encode()
        if work_start[0]:
            work.append(time.monotonic_ns() - work_start[0])
            work_start[0] = 0
        lc.publish("QUADPATH_COMMAND", data)
        counts["commands"] += 1

    def control(now):
        work_start[0] = now
        s = st["latest"]
        if st["bad"]:
            status = 2
        elif s is None:
            status = 4
        elif now - st["rx"] > timeout:
            status = 3
        else:
            out = controller.update(np.array([s.position[0], s.position[1], s.position[2], s.yaw]))
            publish(0 if out.status == quadpath.Status.Tracking else 1, out, s)
            if st["fresh"]:
                s2c.append(time.monotonic_ns() - st["rx"])
                st["fresh"] = False
            return 0
        publish(status, None, s)
        return status

    def on_state(channel, data):
        now = time.monotonic_ns()
        counts["states"] += 1
        s = decode_or_none(vehicle_state_t, data)
        if s is None:
            counts["undecodable"] += 1
            st["bad"] = True
            return
        if not all(math.isfinite(v) for v in (*s.position, s.yaw, *s.velocity_body, s.yaw_rate, *s.attitude)):
            counts["invalid"] += 1
            st["bad"] = True
            return
        st.update(latest=s, rx=now, fresh=True, bad=False)
        if a.trigger == "state":
            control(now)
            compute.append(time.monotonic_ns() - now)

    lc.subscribe("QUADPATH_STATE", on_state)
    fd = lc.fileno()
    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    start = time.monotonic_ns() + period
    k = 0
    cycles = overruns = 0
    max_cycles = int(round(a.duration * a.rate))
    first_wake = last_wake = 0
    while not stop[0] and cycles < max_cycles:
        deadline = start + k * period
        now = time.monotonic_ns()
        if now < deadline - spin:
            r, _, _ = select.select([fd], [], [], (deadline - spin - now) * 1e-9)
            if r:
                lc.handle()
            continue
        while now < deadline:
            now = time.monotonic_ns()
        wake = now
        first_wake = first_wake or wake
        last_wake = wake
        lateness.append(wake - deadline)
        missed = (wake - deadline) // period  # deadlines already gone: skipped, never made up
        overruns += missed
        k += 1 + missed
        cycles += 1
        if a.trigger == "timer":
            control(wake)
            compute.append(time.monotonic_ns() - wake)
        elif st["bad"] or st["latest"] is None or wake - st["rx"] > timeout:
            control(wake)
    publish(5)

    def pct(v):
        v = np.asarray(v, dtype=float) * 1e-3
        if v.size == 0:
            return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "count": 0}
        return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max()),
                "count": int(v.size)}

    span = (cycles - 1 + overruns) * period * 1e-9
    with open(a.stats_json, "w") as f:
        json.dump({"rate_hz": (cycles - 1) / span if span > 0 else 0.0, "cycles": cycles, "overruns": int(overruns),
                   "jitter_us": pct(lateness), "compute_us": pct(compute), "work_us": pct(work), "state_to_command_us": pct(s2c),
                   "states_received": counts["states"], "commands_sent": counts["commands"], "warnings": warnings}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
