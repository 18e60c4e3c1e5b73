"""Runs one LCM scenario against the real quadpath-node inside a private network namespace and prints JSON.

Used by test_node*.py through quadpath.netns.netns_command; not a test module itself. The scenario (JSON on
argv[1]) lists the node's arguments and phases of what is published on the state channel; the harness
records every command, status and path message with the phase it arrived in.
"""
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time

import lcm

from quadpath.apps import find_executable
from quadpath.msgs import controller_status_t, path_t, vehicle_state_t, velocity_command_t


def state_msg(seq, pose, nan=False, source="harness"):
    s = vehicle_state_t()
    s.utime = int(time.time() * 1e6)
    s.seq = seq
    s.position = [float("nan") if nan else pose[0], pose[1], pose[2]]
    s.yaw = pose[3]
    s.source = source
    return s.encode()


def garbage(rng, k):
    """Undecodable payloads: random bytes, empty, a right fingerprint with a truncated or corrupt body."""
    good = state_msg(0, (1.0, 2.0, 3.0, 0.0))
    kind = k % 4
    if kind == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 200)))
    if kind == 1:
        return good[: rng.randint(8, len(good) - 1)]  # truncated
    if kind == 2:
        b = bytearray(good)
        b[-len("harness") - 5:-len("harness") - 1] = (0x7FFFFFF0).to_bytes(4, "big")  # huge string length
        return bytes(b)
    b = bytearray(good)
    b[-len("harness") - 5:-len("harness") - 1] = (0).to_bytes(4, "big")  # zero string length
    return bytes(b)


def main():
    spec = json.loads(sys.argv[1])
    url = os.environ["LCM_DEFAULT_URL"]
    listen_url = spec.get("listen_url", url)
    lc = lcm.LCM(listen_url)
    pub = lc if listen_url == url else lcm.LCM(url)
    channels = spec.get("channels", {})
    state_ch = channels.get("state", "QUADPATH_STATE")
    command_ch = channels.get("command", "QUADPATH_COMMAND")
    phase = [-1]
    t0 = time.monotonic()
    commands, statuses, paths, others = [], [], [], []

    def on_command(ch, data):
        c = velocity_command_t.decode(data)
        commands.append({"t": time.monotonic() - t0, "phase": phase[0], "status": c.status, "v": list(c.velocity_body),
                         "vd": c.desired_speed, "ref": list(c.reference), "err": list(c.error), "seq": c.seq,
                         "utime": c.utime, "state_seq": c.state_seq, "state_utime": c.state_utime, "progress": c.progress})

    def on_status(ch, data):
        s = controller_status_t.decode(data)
        statuses.append({"phase": phase[0], "cycles": s.cycles, "states_received": s.states_received,
                         "states_rejected": s.states_rejected, "status": s.status, "rate_hz": s.rate_hz})

    def on_path(ch, data):
        p = path_t.decode(data)
        keep = None if spec.get("full_paths") else 5  # every point only when asked (the path parity test)
        paths.append({"phase": phase[0], "n": p.num_points, "x": list(p.x[:keep]), "y": list(p.y[:keep]),
                      "z": list(p.z[:keep]), "yaw": list(p.yaw[:keep]), "closed": p.closed, "name": p.name})

    def on_any(ch, data):
        others.append(ch)

    lc.subscribe(command_ch, on_command)
    lc.subscribe("QUADPATH_STATUS", on_status)
    lc.subscribe("QUADPATH_PATH", on_path)
    lc.subscribe(".*", on_any)

    stats = tempfile.NamedTemporaryFile(suffix=".json", delete=False).name
    os.remove(stats)
    args = [find_executable(spec.get("exe", "quadpath-node")), *spec.get("args", [])]
    if spec.get("stats", True):
        args += ["--stats-json", stats]
    node = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(spec.get("startup", 0.3))

    rng = random.Random(7)
    sent = {"states": 0, "nan": 0, "garbage": 0, "paths": 0}
    seq = 0
    phase_times = []
    phase_walls = []  # per phase: [wall start, wall end] [us], first and last state seq sent (None if none)
    for i, ph in enumerate(spec.get("phases", [])):
        phase[0] = i
        phase_times.append(time.monotonic() - t0)
        phase_walls.append({"start_us": int(time.time() * 1e6), "first_seq": None, "last_seq": None})
        end = time.monotonic() + ph["duration"]
        rate = ph.get("rate", 100.0)
        k = 0
        next_t = time.monotonic()
        while time.monotonic() < end:
            kind = ph["kind"]
            if kind in ("states", "nan"):
                pub.publish(state_ch, state_msg(seq, ph.get("pose", (8.1, 0.0, 1.0, math.pi / 2)), nan=kind == "nan"))
                if kind == "states":
                    if phase_walls[-1]["first_seq"] is None:
                        phase_walls[-1]["first_seq"] = seq
                    phase_walls[-1]["last_seq"] = seq
                seq += 1
                sent["states" if kind == "states" else "nan"] += 1
            elif kind == "garbage":
                pub.publish(state_ch, garbage(rng, k))
                sent["garbage"] += 1
            elif kind == "long_source":  # a well-formed state whose `source` string is longer than ph["length"]
                pub.publish(state_ch, state_msg(seq, ph.get("pose", (8.1, 0.0, 1.0, math.pi / 2)),
                                                source="s" * ph.get("length", 300)))
                seq += 1
                sent["long_source"] = sent.get("long_source", 0) + 1
            elif kind == "request":  # one message on a channel (e.g. the node's path request channel)
                if k == 0:
                    pub.publish(ph["channel"], b"\x00")
                    sent["requests"] = sent.get("requests", 0) + 1
            elif kind == "path":
                p = path_t()
                p.num_points = len(ph["points"])
                p.x = [q[0] for q in ph["points"]]
                p.y = [q[1] for q in ph["points"]]
                p.z = [q[2] for q in ph["points"]]
                p.yaw = [0.0] * p.num_points
                p.closed = bool(ph.get("closed", False))
                p.name = "harness"
                pub.publish(ph.get("channel", "QUADPATH_REF"), p.encode())
                sent["paths"] += 1
                if ph.get("then_states"):
                    pub.publish(state_ch, state_msg(seq, ph["then_states"]))
                    seq += 1
                    sent["states"] += 1
            k += 1
            next_t += 1.0 / rate
            while True:
                left = next_t - time.monotonic()
                if left <= 0:
                    break
                lc.handle_timeout(max(1, int(left * 1000)))
        phase_walls[-1]["end_us"] = int(time.time() * 1e6)
    phase[0] = len(spec.get("phases", []))
    if spec.get("signal") and node.poll() is None:
        node.send_signal(getattr(signal, spec["signal"]))
    try:
        out, err = node.communicate(timeout=spec.get("timeout", 15))
    except subprocess.TimeoutExpired:
        node.kill()
        out, err = node.communicate()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        lc.handle_timeout(20)
    result = {"rc": node.returncode, "stdout": out, "stderr": err, "commands": commands, "statuses": statuses,
              "paths": paths, "sent": sent, "phase_times": phase_times, "phases": phase_walls, "channels_seen": sorted(set(others)),
              "messages_seen": len(others)}
    if os.path.exists(stats):
        with open(stats) as f:
            result["stats"] = json.load(f)
        os.remove(stats)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
