"""Onboard loop benchmark (issue 4): quadpath-node (C++) against the same loop in Python with `lcm`
(bench_loop_python.py), measured in the same run, at 100 Hz and 1 kHz, over real LCM (UDP multicast on
loopback) in a private network namespace.

For each rate and loop, two runs with a state stream at the loop's rate from quadpath-loop-probe:
- timer (the node's default): a command every period on absolute deadlines. Jitter = wake-up lateness
  after the deadline (the loop's own measurement); compute = wake-up to command sent.
- state (--trigger state): a command the moment each state arrives. Latency = state received by the loop
  to command sent (the loop's own clock), and round trip = state published by quadpath-loop-probe (C++)
  to its command received back by the probe (CLOCK_MONOTONIC; LCM transport both ways included).
In timer mode a state waits for the next deadline (0 to one period: the phase), so its state-to-command
time is reported too but is dominated by the period, not by the loop.

    python benchmarks/bench_loop.py [--duration 5] [--realtime]

Prints medians, p99 and max in microseconds and the Python / C++ ratios. Targets (issue 4): p99 jitter
<= 100 us and latency p99 <= 200 us at 1 kHz, and >= 10x better than the Python loop.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time


from _common import read_json, wait_stderr, write_json
from quadpath.onboard.apps import find_executable
from quadpath.onboard.netns import reexec_in_private_netns

HERE = os.path.dirname(os.path.abspath(__file__))


def harness(loop_cmd, rate, duration, stats_file, realtime=False):
    """Starts a loop, then quadpath-loop-probe (C++: states at `rate` on absolute deadlines, every command
    timed) for `duration` seconds; returns the loop's own statistics plus the probe's."""
    probe_json = stats_file + ".probe.json"
    proc = subprocess.Popen(loop_cmd + ["--duration", str(duration + 1.5), "--stats-json", stats_file],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    probe = subprocess.run([find_executable("quadpath-loop-probe"), "--rate", str(rate), "--duration", str(duration),
                            "--warmup", "0.5", "--json", probe_json] + (["--realtime"] if realtime else []), capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        raise RuntimeError(f"quadpath-loop-probe failed: {probe.stderr}")
    err = wait_stderr(proc, timeout=30)
    stats = read_json(stats_file)
    pr = read_json(probe_json)
    stats["round_trip_us"] = pr["round_trip_us"]
    stats["command_interval_us"] = pr["command_interval_us"]
    stats["stderr"] = err.strip()
    return stats


def run(duration, realtime, spin_us):
    node = find_executable("quadpath-node")
    py = [sys.executable, os.path.join(HERE, "bench_loop_python.py")]
    rt = (["--realtime"] if realtime else []) + (["--spin-us", str(spin_us)] if spin_us > 0 else [])
    results = {}
    tmp = tempfile.mkdtemp(prefix="bench_loop_")
    for rate in (100.0, 1000.0):
        for name, base in (("cpp", [node, "--quiet", "--status-rate", "1"]), ("python", py)):
            for trigger in ("timer", "state"):
                cmd = base + ["--rate", str(rate), "--trigger", trigger] + rt
                stats = harness(cmd, rate, duration, os.path.join(tmp, f"{name}-{rate:g}-{trigger}.json"), realtime)
                results[(rate, name, trigger)] = stats
    return results


def fmt(d):
    return f"{d['p50']:8.1f} {d['p99']:8.1f} {d['max']:9.1f}"


def ratio(py, cpp):
    return py / cpp if cpp > 0 else float("inf")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per run (default 5)")
    ap.add_argument("--realtime", action="store_true", help="ask both loops for SCHED_FIFO")
    ap.add_argument("--spin-us", type=float, default=0.0, help="both loops wake this early and spin (default 0)")
    ap.add_argument("--json", help="also write the raw results here")
    a = ap.parse_args()
    reexec_in_private_netns()
    r = run(a.duration, a.realtime, a.spin_us)
    warn = {s.get("stderr", "") for s in r.values()} | {w for s in r.values() for w in s.get("warnings", [])}
    print("quadpath onboard loop vs the same loop in Python (lcm package),"
          f" {a.duration:g} s per run, {'SCHED_FIFO requested' if a.realtime else 'normal scheduling'}, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    print("all figures in microseconds: p50 / p99 / max")
    for rate in (100.0, 1000.0):
        c, p = r[(rate, "cpp", "timer")], r[(rate, "python", "timer")]
        cs, ps = r[(rate, "cpp", "state")], r[(rate, "python", "state")]
        print(f"\n== {rate:g} Hz ==")
        print(f"{'':44s}{'C++ node':>27s}   {'Python loop':>27s}   ratio p50 / p99")
        rows = [
            ("timer: jitter (lateness after deadline)", c["jitter_us"], p["jitter_us"]),
            ("timer: compute (wake-up to command sent)", c["compute_us"], p["compute_us"]),
            ("timer: work (wake-up to encoded, no send)", c["work_us"], p["work_us"]),
            ("timer: state-to-command incl. phase wait", c["state_to_command_us"], p["state_to_command_us"]),
            ("state: latency (state received to sent)", cs["state_to_command_us"], ps["state_to_command_us"]),
            ("state: round trip (probe to probe)", cs["round_trip_us"], ps["round_trip_us"]),
        ]
        for label, x, y in rows:
            print(f"{label:44s}{fmt(x)}   {fmt(y)}   {ratio(y['p50'], x['p50']):5.1f}x / {ratio(y['p99'], x['p99']):5.1f}x")
        print(f"{'timer: achieved rate [Hz], overruns':44s}{c['rate_hz']:17.2f} {c['overruns']:9d}   "
              f"{p['rate_hz']:17.2f} {p['overruns']:9d}")
    c1, cs1 = r[(1000.0, "cpp", "timer")], r[(1000.0, "cpp", "state")]
    p1, ps1 = r[(1000.0, "python", "timer")], r[(1000.0, "python", "state")]
    print("\ntargets at 1 kHz:")
    print(f"  jitter p99 <= 100 us: {c1['jitter_us']['p99']:.1f} us -> {'met' if c1['jitter_us']['p99'] <= 100 else 'MISSED'}")
    print(f"  latency p99 <= 200 us: {cs1['state_to_command_us']['p99']:.1f} us in the loop, "
          f"{cs1['round_trip_us']['p99']:.1f} us round trip -> "
          f"{'met' if cs1['state_to_command_us']['p99'] <= 200 else 'MISSED'} (in the loop)")
    print(f"  >= 10x the Python loop: jitter p99 {ratio(p1['jitter_us']['p99'], c1['jitter_us']['p99']):.1f}x, "
          f"latency p99 {ratio(ps1['state_to_command_us']['p99'], cs1['state_to_command_us']['p99']):.1f}x, "
          f"round trip p99 {ratio(ps1['round_trip_us']['p99'], cs1['round_trip_us']['p99']):.1f}x")
    for w in sorted(x for x in warn if x):
        print(f"note: {w}")
    write_json(a.json, {f"{k[0]:g}-{k[1]}-{k[2]}": v for k, v in r.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
