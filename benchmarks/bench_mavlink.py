"""MAVLink bridge benchmark (issue 12): the latency from an LCM velocity_command_t to its MAVLink
SET_POSITION_TARGET_LOCAL_NED, through quadpath-mavlink (C++) and through the same relay in Python with
pymavlink (bench_mavlink_python.py), measured in the same run over real LCM (UDP multicast on loopback) and real
UDP MAVLink, in a private network namespace.

A probe (this script) plays the node and the autopilot: it sends the autopilot's heartbeat (PX4, OFFBOARD,
armed) to the relay's UDP port, publishes velocity_command_t at --rate on absolute deadlines with vx encoding
the command's seq, and times each setpoint that comes back: latency = setpoint received - command published
(CLOCK_MONOTONIC; LCM, the relay and the UDP hop included, and the probe's own Python receive path, the same for
both relays). Each relay also measures its own part: the command received to the setpoint sent.

    python benchmarks/bench_mavlink.py [--duration 20] [--rate 50]

Prints p50 / p99 / max in microseconds and the Python / C++ ratios. Target (issue 12): <= 2 ms p99 at 50 Hz.
The C++ bridge runs twice in the same run: at default scheduling and with --realtime (SCHED_FIFO + mlockall,
issue 25); when this machine refuses SCHED_FIFO the script says so and reports the default one only.
"""
import argparse
import os
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time

import lcm
import numpy as np

from _common import read_json, wait_stderr, write_json
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import velocity_command_t
from quadpath.onboard.netns import reexec_in_private_netns

HERE = os.path.dirname(os.path.abspath(__file__))
RELAY_PORT, PROBE_PORT = 14540, 14580


def heartbeat_bytes():
    from pymavlink.dialects.v20 import common as m2

    mav = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    return m2.MAVLink_heartbeat_message(2, 12, 129 | 1, 6 << 16, 4, 3).pack(mav)  # PX4 OFFBOARD, armed


def setpoint_vx(datagram: bytes):
    """vx of a MAVLink 2 SET_POSITION_TARGET_LOCAL_NED frame (msg id 84), else None."""
    if len(datagram) < 10 + 20 or datagram[0] != 0xFD:
        return None
    if int.from_bytes(datagram[7:10], "little") != 84:
        return None
    return struct.unpack_from("<f", datagram, 10 + 16)[0]  # payload: time_boot_ms, x, y, z, vx, ...


def probe(relay_cmd, stats_file, duration, rate, warmup=1.0):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", PROBE_PORT))
    sock.setblocking(False)
    hb = heartbeat_bytes()
    relay = subprocess.Popen(relay_cmd + ["--stats-json", stats_file], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    lc = lcm.LCM()
    period = 1.0 / rate
    n_total = int((duration + warmup) * rate)
    sent_at = {}
    latencies = []
    c = velocity_command_t()
    c.status = 0
    t_start = time.monotonic()
    next_hb = t_start
    next_cmd = t_start + 0.5
    seq = 0
    end = next_cmd + n_total * period + 0.5
    while time.monotonic() < end:
        now = time.monotonic()
        if now >= next_hb:
            sock.sendto(hb, ("127.0.0.1", RELAY_PORT))
            next_hb += 1.0
        if seq < n_total and now >= next_cmd:
            c.utime = int(time.time() * 1e6)
            c.seq = seq
            c.velocity_body = [seq * 1e-3, 0.0, 0.0, 0.0]
            data = c.encode()
            sent_at[seq] = time.monotonic_ns()
            lc.publish("QUADPATH_COMMAND", data)
            seq += 1
            next_cmd += period
        timeout = max(0.0, min(next_cmd, next_hb) - time.monotonic())
        ready, _, _ = select.select([sock], [], [], timeout)
        if ready:
            t = time.monotonic_ns()
            while True:
                try:
                    d = sock.recv(2048)
                except BlockingIOError:
                    break
                vx = setpoint_vx(d)
                if vx is None:
                    continue
                k = int(round(vx * 1e3))
                if k in sent_at and k >= warmup * rate:
                    latencies.append((t - sent_at.pop(k)) * 1e-3)
    relay.send_signal(2)
    err = wait_stderr(relay, timeout=15)
    stats = read_json(stats_file)
    us = np.array(latencies)
    measured = int(n_total - warmup * rate)
    stats["round_trip_us"] = {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)),
                              "max": float(us.max()), "count": int(len(us))} if len(us) else None
    stats["lost"] = measured - len(us)
    stats["stderr"] = err.strip()[-500:]
    sock.close()
    return stats


def fmt(d):
    return f"{d['p50']:8.1f} {d['p99']:8.1f} {d['max']:9.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds measured per relay (default 20)")
    ap.add_argument("--rate", type=float, default=50.0, help="command rate [Hz] (default 50, the node's)")
    ap.add_argument("--json", help="also write the raw results here")
    a = ap.parse_args()
    reexec_in_private_netns()
    tmp = tempfile.mkdtemp(prefix="bench_mavlink_")
    # --target-system 1: the probe's autopilot is locked on at its first heartbeat (no lock window to wait out).
    bridge = [find_executable("quadpath-mavlink"), "--mavlink", f"udp:127.0.0.1:{RELAY_PORT}", "--quiet",
              "--target-system", "1", "--duration", str(a.duration + 4)]
    relays = {
        "cpp": bridge,
        "cpp_rt": bridge + ["--realtime"],
        "python": [sys.executable, os.path.join(HERE, "bench_mavlink_python.py"), "--mavlink",
                   f"udpin:127.0.0.1:{RELAY_PORT}", "--duration", str(a.duration + 4)],
    }
    r = {name: probe(cmd, os.path.join(tmp, f"{name}.json"), a.duration, a.rate) for name, cmd in relays.items()}
    rt = r["cpp_rt"] if r["cpp_rt"].get("sched_fifo") else None
    print(f"LCM command -> MAVLink setpoint: quadpath-mavlink (C++) vs the same relay in Python (pymavlink), "
          f"{a.rate:g} Hz for {a.duration:g} s each, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print("all figures in microseconds: p50 / p99 / max")
    print(f"{'':46s}{'quadpath-mavlink':>27s}   {'Python + pymavlink':>27s}   ratio p50 / p99")
    rows = [("in the relay (command received to sent)", r["cpp"]["command_to_setpoint_us"],
             r["python"]["command_to_setpoint_us"]),
            ("probe to probe (LCM publish to setpoint recv)", r["cpp"]["round_trip_us"], r["python"]["round_trip_us"])]
    for label, x, y in rows:
        print(f"{label:46s}{fmt(x)}   {fmt(y)}   {y['p50'] / x['p50']:5.1f}x / {y['p99'] / x['p99']:5.1f}x")
    print(f"{'setpoints measured, lost':46s}{r['cpp']['round_trip_us']['count']:17d} {r['cpp']['lost']:9d}   "
          f"{r['python']['round_trip_us']['count']:17d} {r['python']['lost']:9d}")
    p99 = r["cpp"]["round_trip_us"]["p99"]
    print(f"\ntarget: <= 2 ms p99 at {a.rate:g} Hz: {p99 / 1e3:.3f} ms probe to probe -> {'met' if p99 <= 2000 else 'MISSED'}")
    print()
    if rt is None:
        print("quadpath-mavlink --realtime: SCHED_FIFO refused on this machine, so only the default scheduling is "
              f"reported above ({r['cpp_rt']['stderr'].splitlines()[0] if r['cpp_rt']['stderr'] else 'no warning'})")
    else:
        print(f"{'quadpath-mavlink scheduling':46s}{'default':>27s}   {'--realtime (SCHED_FIFO)':>27s}   "
              "default / realtime p50, p99")
        for label, key in (("in the relay (command received to sent)", "command_to_setpoint_us"),
                           ("probe to probe (LCM publish to setpoint recv)", "round_trip_us")):
            x, y = r["cpp"][key], rt[key]
            print(f"{label:46s}{fmt(x)}   {fmt(y)}   {x['p50'] / y['p50']:5.2f}x / {x['p99'] / y['p99']:5.2f}x")
        print(f"{'setpoints measured, lost':46s}{r['cpp']['round_trip_us']['count']:17d} {r['cpp']['lost']:9d}   "
              f"{rt['round_trip_us']['count']:17d} {rt['lost']:9d}")
        print("(the probe itself, in Python, runs at normal priority: its receive path is part of the probe-to-probe "
              "figures, not of the relay's)")
    write_json(a.json, r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
