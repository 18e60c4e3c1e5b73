"""The LCM -> MAVLink relay of quadpath-mavlink written in Python with pymavlink: the baseline of
bench_mavlink.py. Same job on the hot path: each velocity_command_t from LCM is decoded, converted FLU -> FRD
and sent at once as SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_BODY_NED, velocity + yaw rate) to the autopilot
that last sent a heartbeat; one thread, select() over the LCM and MAVLink sockets. No state machine: it
forwards every command (the C++ bridge forwards them in its Offboard state, which the probe's heartbeat
puts it in).

    python bench_mavlink_python.py --mavlink udpin:127.0.0.1:14540 --duration S --stats-json FILE
"""
import argparse
import json
import math
import select
import signal
import time

import lcm
import numpy as np
from pymavlink import mavutil

from _common import decode_or_none
from quadpath.onboard.msgs import velocity_command_t

MASK = 0x05C7  # position, acceleration and yaw ignored


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--mavlink", default="udpin:127.0.0.1:14540")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--stats-json", required=True)
    a = p.parse_args()
    stop = [False]
    signal.signal(signal.SIGINT, lambda *_: stop.__setitem__(0, True))
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    mav = mavutil.mavlink_connection(a.mavlink, source_system=1, source_component=191, dialect="common")
    lc = lcm.LCM()
    t0 = time.monotonic()
    latency = []
    target = [0, 0]
    counts = {"commands": 0, "setpoints": 0, "heartbeats": 0}

    def on_command(channel, data):
        t = time.monotonic_ns()
        counts["commands"] += 1
        c = decode_or_none(velocity_command_t, data)
        if c is None:
            return
        if target[0] == 0:
            return
        v = [c.velocity_body[0], -c.velocity_body[1], -c.velocity_body[2], -c.velocity_body[3]]
        if c.status in (2, 3, 4, 5) or not all(math.isfinite(x) for x in v):
            v = [0.0, 0.0, 0.0, 0.0]
        nan = float("nan")
        mav.mav.set_position_target_local_ned_send(int((time.monotonic() - t0) * 1e3), target[0], target[1], 8, MASK,
                                                   nan, nan, nan, v[0], v[1], v[2], nan, nan, nan, nan, v[3])
        counts["setpoints"] += 1
        latency.append(time.monotonic_ns() - t)

    lc.subscribe("QUADPATH_COMMAND", on_command)
    fds = [lc.fileno(), mav.fd]
    next_hb = time.monotonic()
    while not stop[0] and time.monotonic() - t0 < a.duration:
        if time.monotonic() >= next_hb:
            mav.mav.heartbeat_send(18, 8, 0, 0, 4)  # MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID
            next_hb += 1.0
        ready, _, _ = select.select(fds, [], [], 0.1)
        if lc.fileno() in ready:
            lc.handle_timeout(0)
        if mav.fd in ready:
            while True:
                m = mav.recv_msg()
                if m is None:
                    break
                if m.get_type() == "HEARTBEAT" and m.autopilot != 8:
                    target[:] = [m.get_srcSystem(), m.get_srcComponent()]
                    counts["heartbeats"] += 1
    us = np.array(latency, dtype=float) * 1e-3
    summary = ({"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max()),
                "count": int(len(us))} if len(us) else {"p50": 0.0, "p99": 0.0, "max": 0.0, "count": 0})
    with open(a.stats_json, "w") as f:
        json.dump({"command_to_setpoint_us": summary, "counters": counts}, f)


if __name__ == "__main__":
    main()
