"""New path in flight benchmark (issue 9): what switching paths costs quadpath-node's loop, against the same node
and the same state stream without new paths, measured in the same run over real LCM (UDP multicast on loopback) in
a private network namespace.

For each path size (about 1k, 10k and 100k points once resampled: a straight line sent as two waypoints, so the
datagram is small and the builder does the resampling) the node runs at --rate with a 100 Hz state stream, and a
new path arrives every --every seconds, alternating between two parallel lines; the baseline is the same run with
no new path. Every figure is the node's own clock:
- the command interval: consecutive commands' utime stamps, p50 / p99 / max over the run, and at each switch (the
  first command on the new path against the one before it);
- the switch cycle (path_switch_us): wake-up to command sent in the cycle that swapped the path in, the first
  update on the new path included (its whole-path search is done on the builder's worker, which also republishes
  the path on its own LCM instance: path_publish_last_us is that send, off the loop);
- the loop's jitter and its heap allocations.

    python benchmarks/bench_path_switch.py [--rate 250] [--duration 6] [--every 0.5] [--realtime]

Prints the figures in microseconds and the switching / baseline ratios of the interval p99 and max.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import read_json, write_json
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import controller_status_t, path_t, vehicle_state_t, velocity_command_t
from quadpath.onboard.netns import reexec_in_private_netns

SPACING = 0.05  # the node's default --spacing [m]
SIZES = (1000, 10000, 99000)  # resampled points of each new path (the node's default --max-path-points is 100000)
POSE = (1.0, 0.5, 1.0, 0.0)
CHANNEL = "QUADPATH_PATH_IN"


def line(points, y):
    p = path_t()
    p.utime = int(time.time() * 1e6)
    length = (points - 1) * SPACING
    p.num_points = 2
    p.x, p.y, p.z, p.yaw = [0.0, length], [y, y], [1.0, 1.0], [0.0, 0.0]
    p.has_yaw, p.closed, p.name = False, False, f"line {points}"
    return p.encode()


def run(points, switching, rate, duration, every, realtime):
    import lcm

    lc = lcm.LCM()
    commands, statuses = [], []
    lc.subscribe("QUADPATH_COMMAND", lambda ch, d: commands.append(velocity_command_t.decode(d)))
    lc.subscribe("QUADPATH_STATUS", lambda ch, d: statuses.append(controller_status_t.decode(d)))
    stats_file = tempfile.NamedTemporaryFile(suffix=".json", delete=False).name
    args = [find_executable("quadpath-node"), "--quiet", "--path", f"line:start=0,0,1,end={(points - 1) * SPACING:g},0,1",
            "--path-channel", CHANNEL, "--path-switch-interval", "0", "--rate", str(rate), "--status-rate", "1",
            "--stall-timeout", "0", "--duration", str(duration + 1.0), "--stats-json", stats_file]
    node = subprocess.Popen(args + (["--realtime"] if realtime else []), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    start = time.monotonic()
    while time.monotonic() < start + 0.5:  # listening meanwhile: liblcm queues 30 messages per subscription
        lc.handle_timeout(10)
    t0 = time.monotonic()
    seq, next_state, next_path, k = 0, t0, t0 + 1.0, 0
    while time.monotonic() < t0 + duration:
        now = time.monotonic()
        if now >= next_state:
            s = vehicle_state_t()
            s.utime, s.seq = int(time.time() * 1e6), seq
            s.position, s.yaw, s.source = list(POSE[:3]), POSE[3], "bench"
            lc.publish("QUADPATH_STATE", s.encode())
            seq += 1
            next_state += 0.01
        if switching and now >= next_path:
            k += 1
            lc.publish(CHANNEL, line(points, 1.0 if k % 2 else 0.0))
            next_path += every
        lc.handle_timeout(max(1, int(1000 * (min(next_state, next_path if switching else next_state) - time.monotonic()))))
    _, err = node.communicate(timeout=60)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        lc.handle_timeout(20)
    st = read_json(stats_file)
    os.remove(stats_file)
    commands = sorted((c for c in commands if c.status != velocity_command_t.STATUS_STOPPING), key=lambda c: c.seq)
    utime = np.array([c.utime for c in commands], dtype=np.int64)
    seqs = np.array([c.seq for c in commands], dtype=np.int64)
    # intervals between consecutive commands only: one this listener lost would read as a gap of the node's
    intervals = np.diff(utime)[np.diff(seqs) == 1].astype(float)
    at_switch = []
    for n in range(1, st["path_switches"] + 1):  # the announcement's cycle: the last command stamped before it
        ann = next((s for s in statuses if s.path_switches == n), None)
        if ann is not None:
            i = int(np.searchsorted(utime, ann.utime, side="right")) - 1
            if i >= 1 and seqs[i] - seqs[i - 1] == 1:
                at_switch.append(float(utime[i] - utime[i - 1]))
    return {"stats": st, "intervals": intervals, "at_switch": np.array(at_switch), "sent": k, "stderr": err.strip(),
            "lost": int(commands[-1].seq - commands[0].seq + 1 - len(commands)) if commands else -1}


def pct(a, q):
    return float(np.percentile(a, q)) if len(a) else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rate", type=float, default=250.0, help="the node's command rate [Hz] (default 250)")
    ap.add_argument("--duration", type=float, default=6.0, help="seconds per run (default 6)")
    ap.add_argument("--every", type=float, default=0.5, help="a new path every this many seconds (default 0.5)")
    ap.add_argument("--realtime", action="store_true", help="ask the node for SCHED_FIFO")
    ap.add_argument("--json", help="also write the raw figures here")
    a = ap.parse_args()
    reexec_in_private_netns()
    period = 1e6 / a.rate
    print(f"quadpath-node with a new path every {a.every:g} s vs without, {a.rate:g} Hz (period {period:.0f} us), "
          f"{a.duration:g} s per run, {'SCHED_FIFO requested' if a.realtime else 'normal scheduling'}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print("command interval by the node's own stamps [us]: p50 / p99 / max; at a switch: median / max")
    out = {}
    notes = set()
    for points in SIZES:
        base = run(points, False, a.rate, a.duration, a.every, a.realtime)
        sw = run(points, True, a.rate, a.duration, a.every, a.realtime)
        notes |= {base["stderr"], sw["stderr"]}
        b, s, st = base["intervals"], sw["intervals"], sw["stats"]
        print(f"\n== new paths of {points} points (sent {sw['sent']}, switched {st['path_switches']}, refused "
              f"{st['paths_refused']}) ==")
        print(f"  baseline interval        {pct(b, 50):9.1f} {pct(b, 99):9.1f} {b.max():9.1f}")
        print(f"  switching interval       {pct(s, 50):9.1f} {pct(s, 99):9.1f} {s.max():9.1f}   "
              f"ratio p99 {pct(s, 99) / pct(b, 99):.2f}x, max {s.max() / b.max():.2f}x")
        print(f"  interval at a switch     {pct(sw['at_switch'], 50):9.1f} {'':9s} {np.max(sw['at_switch']) if len(sw['at_switch']) else float('nan'):9.1f}"
              f"   ({len(sw['at_switch'])} switches)")
        psw = st["path_switch_us"]
        print(f"  switch cycle (wake-up to command sent on the new path): p50 {psw['p50']:.1f}, max {psw['max']:.1f}; "
              f"the worker's send of the last path republished: {st['path_publish_last_us']:.1f}")
        print(f"  loop jitter p99 {base['stats']['jitter_us']['p99']:.1f} (baseline) / {st['jitter_us']['p99']:.1f} "
              f"(switching); overruns {base['stats']['overruns']} / {st['overruns']}; commands lost "
              f"{base['lost']} / {sw['lost']}; loop heap allocations {base['stats']['loop_heap_allocations']} / "
              f"{st['loop_heap_allocations']}")
        out[points] = {"baseline": base["stats"], "switching": st, "interval_at_switch_us": sw["at_switch"].tolist(),
                       "baseline_interval_us": {"p50": pct(b, 50), "p99": pct(b, 99), "max": float(b.max())},
                       "switching_interval_us": {"p50": pct(s, 50), "p99": pct(s, 99), "max": float(s.max())}}
    for w in sorted(x for x in notes if x):
        print(f"note: {w}")
    write_json(a.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
