"""Fly a path with quadpath-node against quadpath-sim-vehicle over real LCM, record it, say what happened.

    quadpath-fly [--path ellipse] [--duration 80] [--out DIR] ...     (or: python -m quadpath.onboard.fly ...)
    quadpath-fly --mavlink ...     node -> quadpath-mavlink -> the simulated vehicle as a PX4-style MAVLink autopilot

Everything runs inside a private network namespace (LCM traffic never leaves this machine): the simulated
vehicle (the simulator's dynamics, Fig. 4 adaptation, power and LiPo battery, in real time), the node at a
fixed rate, ``lcm-logger`` writing ``flight.lcmlog`` and ``quadpath-record`` writing ``flight.mcap``. After
``--duration`` seconds the state stream is cut (the vehicle process stops) and the node must fall back to
hover commands; then everything is stopped and the MCAP recording is analysed: RMSE to the path, travelled
distance, energy, command rate, jitter, NaNs, hover after the cut. ``--switch-path SPEC@T`` sends the node a new
path T seconds into the flight (on its ``--path-channel``) and checks the switch: announced by the node, the
vehicle converged onto the new path, no command gap.

With ``--mavlink`` the vehicle speaks MAVLink 2 (``quadpath-sim-vehicle --mavlink``, PX4 style), starts on the
ground beside the path, and ``quadpath-mavlink --arm --takeoff Z --offboard`` bridges it to the node's LCM: the
bridge arms it, takes off to the path's height, streams the node's commands and switches to OFFBOARD. The MAVLink
traffic between the two passes through a relay in this process that writes ``flight.tlog`` (pymavlink's
telemetry log format: an 8-byte big-endian timestamp in microseconds since the epoch, then the raw frame; written
here, read back with pymavlink). After ``--duration`` s in OFFBOARD a ground station (this process, MAVLink
system 255) switches the vehicle to POSCTL, as a pilot would: the bridge must stop sending setpoints at once;
then the vehicle is cut as above. The checks add the mode handshake, the setpoints' frame and type mask, and the
override stop, all from the .tlog; and ``quadpath-analyze`` on the .tlog (quadpath.io's tlog reader) must agree with
it on the MCAP within 2 % (distance and energy over the same wall-clock window, OFFBOARD to the pilot's switch).

Exit codes: 0 the flight met every check, 1 a check failed (the report says which), 2 bad arguments or an
existing output directory, 3 a process or the network namespace could not be set up.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from typing import Optional

import numpy as np

from .apps import ExecutableNotFound, find_executable
from ..errors import FlightError, QuadpathError  # noqa: F401 (FlightError named here too)

#: A check's tolerance on the command rate (issue 4: "commands at the target rate within 1 %").
RATE_TOLERANCE = 0.01
#: The flight check: converged RMSE [m] under the paper's own figure on the ellipse (Table II, 0.30 m).
CONVERGED_RMSE_BOUND_M = 0.30
def _channels() -> dict:
    from .msgs import CHANNELS  # the generated LCM types, imported when a flight is analysed

    return CHANNELS


#: The channel quadpath-fly gives the node's --path-channel for --switch-path (the node has no default: off).
SWITCH_CHANNEL = "QUADPATH_PATH_IN"
#: A switch check: the command interval across the switch, by the node's own stamps, below this many periods.
SWITCH_GAP_PERIODS = 2.0


def default_start(path_spec: str, offset: float = 0.5):
    """Hover pose [x, y, z, yaw] `offset` [m] to the right of the path's first point, facing along it
    (the paper brings the vehicle near the start by radio control before the controller takes over)."""
    from .. import paths

    p = paths.from_spec(path_spec)
    pts = np.asarray(p.points)
    t = pts[1] - pts[0]
    t = t / np.linalg.norm(t)
    yaw = math.atan2(t[1], t[0])
    right = np.array([t[1], -t[0], 0.0])
    if np.linalg.norm(right) < 1e-9:
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    s = pts[0] + offset * right
    return [float(s[0]), float(s[1]), float(s[2]), yaw]


def switch_message(spec: str, utime: int) -> bytes:
    """The path_t quadpath-fly sends for --switch-path: the spec's waypoints (the node resamples them as its own
    --path), or, with a per-point yaw, the resampled points and their yaw; stamped `utime` [us], which identifies it
    in the node's status (path_utime) and its republished path."""
    from .. import paths
    from . import msgs

    p = paths.from_spec(spec)
    pts = np.asarray(p.points if p.has_yaw else p.waypoints, dtype=float)
    m = msgs.path_t()
    m.utime, m.num_points, m.closed, m.name = int(utime), len(pts), bool(p.closed), spec[:255]
    m.x, m.y, m.z = pts[:, 0].tolist(), pts[:, 1].tolist(), pts[:, 2].tolist()
    m.has_yaw, m.yaw = bool(p.has_yaw), (np.asarray(p.yaw).tolist() if p.has_yaw else [0.0] * len(pts))
    return m.encode()


def _switch_report(path_log, status_msgs, commands, t_ns, position, cut_ns, settle_s):
    """Each path the node switched to in flight, from the recording: when its path_t (a new utime) first appeared,
    whether a status announced it (path_utime), the converged RMSE to it, and the command interval across it by the
    node's own stamps (commands sorted by seq; `commands` are (log time, message) pairs)."""
    from .. import paths
    from ..analysis.metrics import path_errors, rmse

    out = []
    by_seq = sorted(commands, key=lambda x: x[1].seq)
    for k, (at, msg) in enumerate(path_log[1:], start=1):
        end = path_log[k + 1][0] if k + 1 < len(path_log) else cut_ns
        sel = (t_ns >= at + int(settle_s * 1e9)) & (t_ns < end)
        n = int(msg.num_points)
        p = paths.from_points(np.column_stack([msg.x[:n], msg.y[:n], msg.z[:n]]), closed=bool(msg.closed))
        win = [c for t, c in by_seq if abs(t - at) <= 1e9]
        gaps = [(b.utime - a.utime) * 1e-3 for a, b in zip(win, win[1:]) if b.seq == a.seq + 1]
        out.append({"utime": int(msg.utime), "name": msg.name, "at_ns": int(at), "points": n,
                    "announced": any(s.path_utime == msg.utime and s.path_switches >= k for s in status_msgs),
                    "rmse_converged_m": rmse(path_errors(p, position[sel])) if sel.any() else float("nan"),
                    "max_command_gap_ms": max(gaps) if gaps else float("nan"),
                    "commands_missing": sum(b.seq - a.seq - 1 for a, b in zip(win, win[1:]))})
    return out


def _switch_checks(sent: list, recorded: list, settle: float, rate: float) -> dict:
    """The checks of each path sent in flight (matched to the recording by its utime, stored in sent[i]["recorded"]):
    announced by the node, converged onto, no command gap."""
    checks = {}
    for sw in sent:
        got = sw["recorded"] = next((x for x in recorded if x["utime"] == sw["utime"]), None)
        name = f"switched to {sw['spec']} at {sw['at_s']:g} s"
        checks[f"{name}: announced by the node"] = bool(got and got["announced"])
        checks[f"{name}: converged onto it (RMSE after {settle:g} s < {CONVERGED_RMSE_BOUND_M:.2f} m)"] = \
            bool(got and got["rmse_converged_m"] < CONVERGED_RMSE_BOUND_M)
        checks[f"{name}: no command gap (under {SWITCH_GAP_PERIODS:g} periods, none missing)"] = \
            bool(got and got["max_command_gap_ms"] < SWITCH_GAP_PERIODS * 1e3 / rate and got["commands_missing"] == 0)
    return checks


def _wait_for_file(path: str, proc: subprocess.Popen, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if os.path.exists(path):
            return
        if proc.poll() is not None:
            raise FlightError(f"{proc.args[0]} exited with {proc.returncode} during start-up")
        time.sleep(0.02)
    raise FlightError(f"{proc.args[0]} did not become ready within {timeout} s")


def _stop(proc: Optional[subprocess.Popen], sig=signal.SIGINT, timeout: float = 10.0) -> Optional[int]:
    if proc is None:
        return None
    if proc.poll() is None:
        # Each process runs in its own session (spawn): the signal goes to its whole group, so a wrapper (the
        # PyPI lcm wheel's `lcm-logger` is a Python script that runs the real binary as its child) never
        # leaves an orphan behind.
        _signal_group(proc, sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
    return proc.returncode


def _signal_group(proc: subprocess.Popen, sig) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def analyze_flight(mcap_path: str, cut_time_ns: int, target_rate_hz: float, state_timeout_s: float,
                   settle_s: float = 5.0, tracking_from_ns: Optional[int] = None,
                   tracking_until_ns: Optional[int] = None) -> dict:
    """Metrics of a recorded flight (LCM-in-MCAP) from the recording alone.

    The flight metrics (RMSE, travelled distance, airborne time, mean speed, energy) are the analyzer's,
    computed by its own code on the same file: they are the numbers ``quadpath-analyze`` prints for it.
    The converged RMSE is the analyzer's path error over the states between ``settle_s`` after the node's
    first command and the cut. What is left here is node-specific: command rate, losses, NaNs, statuses and
    the hover after the cut, judged from the node's own stamps."""
    from . import msgs
    from ..analysis import AnalyzeOptions, FlightOptions, analyze_file
    from .record import iter_log

    commands, batteries, path_msg, status_msgs, last_state, path_log = [], [], None, [], None, []
    undecodable = n_states = nan_states = 0
    read_warnings: list[str] = []
    for m in iter_log(mcap_path, warnings=read_warnings):
        try:
            msg = m.decode()
        except ValueError:
            undecodable += 1
            continue
        if isinstance(msg, msgs.vehicle_state_t):
            n_states += 1
            nan_states += sum(not math.isfinite(v) for v in (*msg.position, msg.yaw, *msg.velocity_body,
                                                              msg.yaw_rate))
            if last_state is None or m.log_time_ns >= last_state[0]:
                last_state = (m.log_time_ns, msg)
        elif isinstance(msg, msgs.velocity_command_t):
            commands.append((m.log_time_ns, msg))
        elif isinstance(msg, msgs.battery_state_t):
            batteries.append((m.log_time_ns, msg))
        elif isinstance(msg, msgs.path_t):
            path_msg = msg
            # the node's path in use (not what was sent to it); a new utime is a new path (requests repeat the last)
            if m.channel == msgs.CHANNELS["path"] and (not path_log or path_log[-1][1].utime != msg.utime):
                path_log.append((m.log_time_ns, msg))
        elif isinstance(msg, msgs.controller_status_t):
            status_msgs.append(msg)
    if last_state is None or not commands:
        raise FlightError(f"{mcap_path}: no states or no commands were recorded")
    if path_msg is None:
        raise FlightError(f"{mcap_path}: the node's path message (QUADPATH_PATH) was not recorded")
    commands.sort(key=lambda x: x[0])

    keep: dict = {}
    res = analyze_file(mcap_path, AnalyzeOptions(), keep=keep)  # the path comes from the log, as for the user
    if res.get("error"):
        raise FlightError(f"{mcap_path}: the analyzer could not analyse the flight: {res['error']}")
    metrics, flight, path = res["metrics"], keep["flight"], keep["path"]
    report_html = None
    try:  # the flight's report beside its recording (issue 23), created exclusively
        from ..report import FlightReport

        report_html = FlightReport(res, flight, path).write(
            os.path.join(os.path.dirname(os.path.abspath(mcap_path)), "report.html"))
    except (ImportError, OSError) as e:
        res["notes"].append(f"report.html not written: {e}")
    # The converged window: from settle_s after the first command (with MAVLink: after the OFFBOARD entry,
    # `tracking_from_ns`) to the cut (or the pilot's override, `tracking_until_ns`), and before the first path
    # switch: each new path is judged in `switches`, on its own.
    first_cmd_ns = commands[0][0] if tracking_from_ns is None else tracking_from_ns
    until_ns = cut_time_ns if tracking_until_ns is None else min(cut_time_ns, tracking_until_ns)
    t_ns = flight.t0_ns + np.round(flight.t * 1e9).astype(np.int64)
    switches = _switch_report(path_log, status_msgs, commands, t_ns, flight.position, until_ns, settle_s)
    first_path = None
    if switches:  # the first path until the first switch (the analyzer takes the last one of a log)
        from .. import paths

        first, n0 = path_log[0][1], int(path_log[0][1].num_points)
        first_path = paths.from_points(np.column_stack([first.x[:n0], first.y[:n0], first.z[:n0]]),
                                       closed=bool(first.closed))
    conv_until_ns = min(until_ns, switches[0]["at_ns"]) if switches else until_ns
    # the converged window, in the analyzer's terms (seconds since the log's first sample): the analyzer's
    # own --from/--to computes the converged RMSE, so `quadpath-analyze FILE --from A --to B` prints it too
    # (with a path switch, against the first path: --path)
    t_from = round((first_cmd_ns + int(settle_s * 1e9) - flight.t0_ns) * 1e-9, 3)
    t_to = round((conv_until_ns - flight.t0_ns) * 1e-9, 3)
    conv = analyze_file(mcap_path, AnalyzeOptions(flight=FlightOptions(t_from=t_from, t_to=t_to)),
                        reference_path=first_path) if t_to > t_from else {"error": "empty window"}
    if conv.get("error"):
        rmse_conv = max_conv = float("nan")
    else:
        rmse_conv = float(conv["metrics"]["rmse_m"])
        max_conv = float(conv["metrics"]["max_error_m"])

    t_c = np.array([t for t, _ in commands], dtype=np.int64)
    vel = np.array([c.velocity_body for _, c in commands], dtype=float)
    status = np.array([c.status for _, c in commands], dtype=int)
    # every number a command carries: velocity, V_d, error, reference, progress
    cmd_numbers = np.array([[*c.velocity_body, c.desired_speed, *c.error, *c.reference, c.progress]
                            for _, c in commands], dtype=float)
    cmd_before = t_c < cut_time_ns
    tc = t_c[cmd_before]
    rate = (len(tc) - 1) / ((tc[-1] - tc[0]) * 1e-9) if len(tc) > 2 else float("nan")
    intervals = np.diff(tc) * 1e-6 if len(tc) > 2 else np.array([float("nan")])
    seqs = np.array([c.seq for _, c in commands], dtype=np.int64)
    lost_commands = int(seqs[-1] - seqs[0] + 1 - len(seqs)) if len(seqs) else 0
    # Hover after the cut, judged from the node's own stamps (no recorder receive times): a command computed
    # from a state older than the timeout (command utime - state utime, both the machine's wall clock, so the
    # delivery delay only adds to it) plus a period and a generous 0.1 s for that delay must be a hover with
    # stale status. The final "stopping" hover is a hover too, reported apart.
    age_s = np.array([(c.utime - c.state_utime) * 1e-6 if c.state_seq >= 0 else -1.0 for _, c in commands])
    C = msgs.velocity_command_t
    after_stream = (age_s > state_timeout_s + 1.0 / target_rate_hz + 0.1) & (status != C.STATUS_STOPPING)
    hover_ok = bool(after_stream.any() and np.all(status[after_stream] == C.STATUS_STALE_STATE)
                    and np.all(vel[after_stream] == 0.0))
    last_seq = int(last_state[1].seq)
    first_hover = next((c for _, c in commands if c.status == C.STATUS_STALE_STATE and c.state_seq == last_seq), None)
    soc = [b.soc for _, b in batteries if _ < cut_time_ns]
    energy = [b.energy_wh for _, b in batteries if _ < cut_time_ns]
    power = [b.power for _, b in batteries if _ < cut_time_ns]
    statuses, counts = np.unique(status, return_counts=True)
    # Stalled commands where the vehicle should be following the path: the converged window. Before it the
    # vehicle may rightly not follow (with MAVLink: on the ground, taking off, before OFFBOARD).
    in_window = (t_c >= first_cmd_ns + int(settle_s * 1e9)) & (t_c < until_ns)
    stalled_in_window = int(np.sum(status[in_window] == C.STATUS_STALLED))
    # An open path (one path for the whole flight) is expected to be flown to its end when the flight lasts 1.5x
    # its length over the mean V_d while tracking (issue 9's bound); then an end-reached command must be seen.
    following = (t_c >= first_cmd_ns) & (t_c < until_ns) & np.isin(
        status, (C.STATUS_TRACKING, C.STATUS_END_REACHED, C.STATUS_STALLED))
    vd = np.array([c.desired_speed for _, c in commands], dtype=float)[following]
    mean_vd = float(np.mean(vd[vd > 0])) if np.any(vd > 0) else float("nan")
    end_expected_s = (1.5 * float(path.length) / mean_vd
                      if not path.closed and len(path_log) <= 1 and mean_vd > 0 else None)
    end_reached = bool(np.any(status[t_c < until_ns] == C.STATUS_END_REACHED))
    return {
        "states": n_states,
        "commands": len(commands),
        "battery_messages": len(batteries),
        "undecodable_messages": undecodable,
        "read_warnings": read_warnings + [w for w in res.get("warnings", []) if w not in read_warnings],
        "path_points": int((path_log[0][1] if path_log else path_msg).num_points),  # the first path in use
        "path_length_m": float(path.length),
        # the analyzer's metrics of the file (quadpath-analyze prints the same numbers)
        "flight_time_s": float(metrics["airborne_s"]),
        "rmse_m": float(metrics["rmse_m"]),
        "travelled_m": float(metrics["distance_m"]),
        "mean_speed_mps": float(metrics["mean_speed_mps"]),
        "analyzer_energy_wh": metrics.get("energy_wh"),
        "analyzer_energy_source": metrics.get("energy_source"),
        "position_source": res.get("position_source"),
        "rmse_converged_m": rmse_conv,
        "max_error_converged_m": max_conv,
        "settle_s": settle_s,
        "converged_window_s": [t_from, t_to],  # quadpath-analyze FILE --from A --to B gives the same RMSE
        "max_speed_mps": float(metrics["max_speed_mps"]),
        "command_rate_hz": float(rate),
        "target_rate_hz": target_rate_hz,
        "command_rate_error": float(abs(rate - target_rate_hz) / target_rate_hz),
        "command_interval_ms": {"p50": float(np.nanpercentile(intervals, 50)),
                                "p99": float(np.nanpercentile(intervals, 99)),
                                "max": float(np.nanmax(intervals))},
        "commands_lost": lost_commands,
        "nan_in_commands": int(np.sum(~np.isfinite(cmd_numbers))),
        "nan_in_states": int(nan_states),
        "status_counts": {msgs.STATUS.get(int(s), str(s)): int(n) for s, n in zip(statuses, counts)},
        "stalled_commands_converged": stalled_in_window,
        "open_path": not bool(path.closed),
        "end_reached": end_reached,
        # 1.5 x length / mean V_d [s] for a single open path (None: closed, switched, or never tracked)
        "end_expected_within_s": end_expected_s,
        "tracking_window_s": float((until_ns - first_cmd_ns) * 1e-9),
        "hover_after_cut": hover_ok,
        "hover_commands_after_cut": int(after_stream.sum()),
        # age of the last state when the node first said "stale" [s] (the node's stamps)
        "first_hover_after_cut_s": (first_hover.utime - first_hover.state_utime) * 1e-6 if first_hover else None,
        "soc_start_percent": soc[0] if soc else None,
        "report_html": report_html,
        "soc_end_percent": soc[-1] if soc else None,
        "consumed_soc_percent": (soc[0] - soc[-1]) if soc else None,
        "energy_wh": energy[-1] if energy else None,
        "mean_power_w": float(np.mean(power)) if power else None,
        "node_status_messages": len(status_msgs),
        "path_switches": switches,
    }


def _count_lcm_log(path: str) -> dict:
    """Events per channel of an eventlog: counted by the reader, none routed out (nothing is copied)."""
    from ..io import open_log

    log = open_log(path)
    for _ in log.iter_messages(topics=()):
        pass
    counts: dict[str, int] = {}
    for ch in log.channels.values():
        counts[ch.topic] = counts.get(ch.topic, 0) + ch.count
    return counts


def _make_fresh_dir(out_dir: str) -> None:
    """Creates out_dir exclusively (no check-then-create race): an existing empty directory is taken over
    (rmdir succeeds only when it is empty), anything else existing there is refused, never overwritten."""
    parent = os.path.dirname(os.path.abspath(out_dir))
    os.makedirs(parent, exist_ok=True)
    try:
        os.mkdir(out_dir)
        return
    except FileExistsError:
        pass
    if not os.path.isdir(out_dir) or os.path.islink(out_dir):
        raise FileExistsError(f"output path {out_dir!r} exists and is not a directory: refusing to overwrite it")
    try:
        os.rmdir(out_dir)
    except OSError:
        raise FileExistsError(f"output directory {out_dir!r} exists and is not empty: refusing to overwrite it") from None
    os.mkdir(out_dir)


# ---- MAVLink: the relay that records flight.tlog, the ground station, and what the .tlog shows ----

#: Fixed ports inside the flight's private network namespace, as PX4 SITL uses them: the offboard API listens on
#: 14540 (the bridge), the autopilot's onboard link sends from 14580 (here the relay's vehicle side), a ground
#: station listens on 14550 (here the simulated autopilot's second link, where the "pilot" switches modes).
BRIDGE_PORT, TAP_PORT, GCS_PORT = 14540, 14580, 14550
#: MAVLink component of quadpath-mavlink (MAV_COMP_ID_ONBOARD_COMPUTER) and of the autopilot (AUTOPILOT1).
BRIDGE_COMPONENT, AUTOPILOT_COMPONENT = 191, 1
#: The setpoint quadpath-mavlink sends: MAV_FRAME_BODY_NED, velocity + yaw rate (position, acceleration, yaw ignored).
SETPOINT_FRAME, SETPOINT_TYPE_MASK = 8, 0x05C7
#: A setpoint this long after the first heartbeat that shows the pilot's mode counts as sent after the override
#: (one may be in flight through the relay when the heartbeat passes it) [s].
OVERRIDE_GRACE_S = 0.02

def px4_mode_name(custom_mode: int) -> str:
    """PX4's name of a HEARTBEAT custom_mode (main mode << 16 | sub mode << 24), as quadpath-mavlink prints it
    (the table is the analyzer's: quadpath.analysis.autopilot.PX4_CUSTOM_MODES)."""
    from ..analysis.autopilot import px4_custom_mode_name

    return px4_custom_mode_name(custom_mode, px4_names=True)


def _mavlink_frames(datagram: bytes) -> list:
    """The good MAVLink frames of one datagram (pymavlink's parser, fresh for each: a frame never spans two)."""
    try:
        from pymavlink.dialects.v20 import common as mavlink2
    except ImportError:
        raise ImportError("quadpath-fly --mavlink needs the pymavlink package: pip install pymavlink",
                          name="pymavlink") from None

    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(datagram) or []
    except mavlink2.MAVError:
        return []
    return [m for m in msgs if m.get_type() != "BAD_DATA"]


class MavlinkTap:
    """A UDP relay between a MAVLink autopilot and quadpath-mavlink that writes every good frame, both ways, to a
    .tlog: pymavlink's telemetry-log format, each record an 8-byte big-endian timestamp [us since the epoch]
    followed by the frame's bytes (written here, small and self-contained; read back with pymavlink's own
    reader). Datagrams are forwarded unchanged, garbage included. It also remembers the autopilot's last
    heartbeat, so a flight can wait for a mode."""

    def __init__(self, tlog_path: str, listen_port: int = TAP_PORT, bridge_port: int = BRIDGE_PORT,
                 host: str = "127.0.0.1"):
        import socket
        import threading

        self._vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._vehicle_side.bind((host, listen_port))
        self._bridge_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._bridge_side.bind((host, 0))
        self._bridge_addr = (host, bridge_port)
        self._vehicle_addr = None
        self._tlog = open(tlog_path, "xb")
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="mavlink-tap", daemon=True)
        self.frames = {"vehicle": 0, "bridge": 0}
        self.datagrams = {"vehicle": 0, "bridge": 0}
        self.vehicle_mode: Optional[int] = None
        self.vehicle_armed = False
        self.mode_since: dict[int, float] = {}   # custom_mode -> wall time [s] of its first heartbeat
        self.setpoints = 0

    def start(self) -> "MavlinkTap":
        self._thread.start()
        return self

    def send_to_bridge(self, datagram: bytes) -> None:
        """Sends bytes to the bridge from the vehicle's side of the relay (recorded only if they hold frames)."""
        self._bridge_side.sendto(datagram, self._bridge_addr)

    def _record(self, datagram: bytes, t_us: int, side: str) -> None:
        frames = _mavlink_frames(datagram)
        with self._lock:
            for m in frames:
                self._tlog.write(t_us.to_bytes(8, "big") + bytes(m.get_msgbuf()))
                self.frames[side] += 1
                if side == "vehicle" and m.get_type() == "HEARTBEAT" and m.get_srcComponent() == AUTOPILOT_COMPONENT:
                    self.vehicle_mode = m.custom_mode
                    self.vehicle_armed = bool(m.base_mode & 128)
                    self.mode_since.setdefault(m.custom_mode, t_us * 1e-6)
                elif side == "bridge" and m.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                    self.setpoints += 1

    def _run(self) -> None:
        import select

        socks = [self._vehicle_side, self._bridge_side]
        while not self._stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.1)
            for s in ready:
                data, addr = s.recvfrom(65536)
                t_us = time.time_ns() // 1000
                if s is self._vehicle_side:
                    self._vehicle_addr = addr
                    self._bridge_side.sendto(data, self._bridge_addr)
                    self.datagrams["vehicle"] += 1
                    self._record(data, t_us, "vehicle")
                elif self._vehicle_addr is not None:
                    self._vehicle_side.sendto(data, self._vehicle_addr)
                    self.datagrams["bridge"] += 1
                    self._record(data, t_us, "bridge")

    def wait_for_mode(self, custom_mode: int, timeout: float, procs: Optional[dict] = None) -> bool:
        """True once the autopilot's heartbeat shows `custom_mode` (waits at most `timeout` s)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.vehicle_mode == custom_mode:
                return True
            for name, p in (procs or {}).items():
                if p.poll() is not None:
                    raise FlightError(f"{name} exited early with code {p.returncode}")
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        with self._lock:
            self._tlog.close()
        self._vehicle_side.close()
        self._bridge_side.close()


class GroundStation:
    """A ground station on the autopilot's GCS link (MAVLink system 255), for the pilot's mode switch."""

    def __init__(self, port: int = GCS_PORT, host: str = "127.0.0.1"):
        try:
            from pymavlink import mavutil
        except ImportError:
            raise ImportError("quadpath-fly --mavlink needs the pymavlink package: pip install pymavlink",
                              name="pymavlink") from None

        self._conn = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=255, source_component=190,
                                                dialect="common")
        self._conn.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID

    def set_px4_mode(self, main_mode: int, sub_mode: int = 0, timeout: float = 3.0) -> Optional[int]:
        """Sends DO_SET_MODE (PX4 custom mode) to system 1; the COMMAND_ACK result, None if unanswered."""
        self._conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        self._conn.mav.command_long_send(1, 1, 176, 0, 1, main_mode, sub_mode, 0, 0, 0, 0)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self._conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
            if m is not None and m.command == 176:
                return int(m.result)
        return None

    def close(self) -> None:
        self._conn.close()


def read_tlog(path: str) -> list:
    """Every frame of a .tlog with its time, by pymavlink's own reader: [(t [s since the epoch], message)]."""
    try:
        from pymavlink import mavutil
    except ImportError:
        raise ImportError("reading a tlog needs the pymavlink package: pip install pymavlink",
                          name="pymavlink") from None

    log = mavutil.mavlink_connection(path, dialect="common", robust_parsing=True)
    out = []
    while True:
        m = log.recv_match()
        if m is None:
            break
        if m.get_type() != "BAD_DATA":
            out.append((float(m._timestamp), m))
    return out


def analyze_mavlink(tlog_path: str, override_request_s: Optional[float], node_rate_hz: float) -> dict:
    """The mode handshake, the setpoints and the override stop, from the .tlog alone."""
    frames = read_tlog(tlog_path)
    modes, setpoints, requests, acks = [], [], [], []
    bridge_heartbeats = 0
    last_mode = None
    clock_offset_us = None  # tlog time - the autopilot's time_boot_ms, the least over its ATTITUDE messages [us]
    for t, m in frames:
        kind, comp = m.get_type(), m.get_srcComponent()
        if kind == "ATTITUDE" and comp == AUTOPILOT_COMPONENT:
            d = round(t * 1e6) - int(m.time_boot_ms) * 1000
            clock_offset_us = d if clock_offset_us is None else min(clock_offset_us, d)
        if kind == "HEARTBEAT" and comp == AUTOPILOT_COMPONENT:
            if m.custom_mode != last_mode:
                modes.append({"t": t, "mode": px4_mode_name(m.custom_mode), "armed": bool(m.base_mode & 128)})
                last_mode = m.custom_mode
        elif kind == "HEARTBEAT" and comp == BRIDGE_COMPONENT:
            bridge_heartbeats += 1
        elif kind == "SET_POSITION_TARGET_LOCAL_NED" and comp == BRIDGE_COMPONENT:
            setpoints.append((t, m))
        elif kind == "COMMAND_LONG" and comp == BRIDGE_COMPONENT:
            name = {400: "arm", 22: "takeoff", 176: "set mode"}.get(m.command, str(m.command))
            if m.command == 176:
                name = "set mode " + px4_mode_name((int(m.param2) << 16) | (int(m.param3) << 24 if int(m.param2) == 4 else 0))
            requests.append({"t": t, "request": name, "command": int(m.command), "confirmation": int(m.confirmation)})
        elif kind == "COMMAND_ACK" and comp == AUTOPILOT_COMPONENT and m.target_component == BRIDGE_COMPONENT:
            acks.append({"t": t, "command": int(m.command), "result": int(m.result)})
    offboard_t = next((x["t"] for x in modes if x["mode"] == "OFFBOARD"), None)
    offboard_request = next((r for r in requests if r["request"] == "set mode OFFBOARD"), None)
    first_sp = setpoints[0][0] if setpoints else None
    in_offboard = [(t, m) for t, m in setpoints if offboard_t is not None and t >= offboard_t]
    override_t = None
    if override_request_s is not None:
        override_t = next((x["t"] for x in modes if x["t"] >= override_request_s and x["mode"] != "OFFBOARD"), None)
    after_override = [t for t, _ in setpoints if override_t is not None and t > override_t + OVERRIDE_GRACE_S]
    sp_until = override_t if override_t is not None else (setpoints[-1][0] if setpoints else None)
    offboard_sps = [t for t, _ in in_offboard if sp_until is None or t <= sp_until]
    sp_rate = ((len(offboard_sps) - 1) / (offboard_sps[-1] - offboard_sps[0])) if len(offboard_sps) > 2 else float("nan")
    sequence = [r["request"] for r in requests if r["confirmation"] == 0]
    return {
        "frames": len(frames),
        "clock_offset_us": clock_offset_us,
        "modes": modes,
        "requests": requests,
        "acks": acks,
        "request_sequence": sequence,
        "all_requests_accepted": bool(acks) and all(a["result"] == 0 for a in acks),
        "bridge_heartbeats": bridge_heartbeats,
        "setpoints": len(setpoints),
        "setpoint_frames": sorted({int(m.coordinate_frame) for _, m in setpoints}),
        "setpoint_type_masks": sorted({int(m.type_mask) for _, m in setpoints}),
        "setpoints_nonfinite": int(sum(1 for _, m in setpoints
                                       if not all(math.isfinite(v) for v in (m.vx, m.vy, m.vz, m.yaw_rate)))),
        "offboard_at_s": offboard_t,
        "stream_before_offboard_request_s": (offboard_request["t"] - first_sp) if offboard_request and first_sp else None,
        "setpoint_rate_in_offboard_hz": float(sp_rate),
        "node_rate_hz": node_rate_hz,
        "override_request_s": override_request_s,
        "override_at_s": override_t,
        "setpoints_after_override": len(after_override),
        "last_setpoint_after_override_ms": ((max(t for t, _ in setpoints) - override_t) * 1e3
                                            if override_t is not None and setpoints else None),
    }


#: quadpath-analyze on the flight's .tlog agrees with it on its MCAP: distance and energy within this fraction.
TLOG_AGREEMENT = 0.02


def _figures(res: dict) -> dict:
    m = res.get("metrics") or {}
    return {"error": res.get("error"), "distance_m": m.get("distance_m"), "energy_wh": m.get("energy_wh"),
            "energy_mah": m.get("energy_mah"), "airborne_s": m.get("airborne_s"),
            "energy_source": m.get("energy_source"), "position_source": res.get("position_source"),
            "modes": [name for _, _, name in res.get("mode_segments", [])]}


def _difference(a, b) -> Optional[float]:
    """|a - b| / |b|, None when either is missing or not finite (or b is 0)."""
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (a, b)) or b == 0:
        return None
    return abs(a - b) / abs(b)


#: With these, the tlog's analysis takes the pack from BATTERY_STATUS: the messages the bridge forwards to the MCAP
#: as battery_state_t (by default it prefers SYS_STATUS, which this autopilot sends ten times as often).
TLOG_BATTERY_STATUS_MAPPING = ("current=BATTERY_STATUS:current_battery@A*0.01",
                               "voltage=BATTERY_STATUS:voltages[0]@mV")
#: The compared window reaches this far beyond the MCAP's first and last battery message in it [s] (more than a
#: position period at 30 Hz, so that the airborne span inside it holds both messages).
TLOG_WINDOW_MARGIN_S = 0.05


def compare_tlog_mcap(tlog_path: str, mcap_path: str, from_ns: int, until_ns: int, clock_offset_us: int) -> dict:
    """``quadpath-analyze`` on the flight's .tlog and on its MCAP over the same wall-clock window, and over each
    whole log (printed only: the two airborne spans differ, the tlog's from EXTENDED_SYS_STATE, the MCAP's from the
    height). Distance and energy must agree within TLOG_AGREEMENT where both have them.

    The window: from the MCAP's first battery message at or after `from_ns` (OFFBOARD) to its last one at or before
    `until_ns` (the pilot's switch), TLOG_WINDOW_MARGIN_S wider on each side; [from_ns, until_ns] when the MCAP has
    fewer than two. The analyzer integrates the current between the samples inside a window, and the MCAP has them
    at BATTERY_STATUS's 0.5 Hz: so its energy covers the window whole only when the window starts and ends at its
    samples. The energy compared is the tlog's from those same BATTERY_STATUS messages (TLOG_BATTERY_STATUS_MAPPING);
    its default (SYS_STATUS, 5 Hz) is reported beside it. The MCAP's log time is the recorder's wall clock; the
    tlog's times are the autopilot's boot clock: the wall clock minus `clock_offset_us`, taken from pymavlink's
    reading of the same tlog (not from quadpath's tlog reader, which is what is checked)."""
    from ..analysis import AnalyzeOptions, FlightOptions, analyze_file
    from ..analysis.signals import parse_mapping

    out: dict = {"tolerance": TLOG_AGREEMENT}
    runs = {}
    for name, path in (("mcap", mcap_path), ("tlog", tlog_path)):
        keep: dict = {}
        whole = analyze_file(path, AnalyzeOptions(), keep=keep)
        out[name] = {"whole": _figures(whole)}
        runs[name] = None if whole.get("error") else keep["flight"]
    mcap = runs["mcap"]
    margin = 0
    if mcap is not None and "current" in mcap.electrical:
        tb = mcap.t0_ns + np.round(mcap.electrical["current"][0] * 1e9).astype(np.int64)
        inside = tb[(tb >= from_ns) & (tb <= until_ns)]
        if len(inside) >= 2:
            from_ns, until_ns, margin = int(inside[0]), int(inside[-1]), int(TLOG_WINDOW_MARGIN_S * 1e9)
    out["window_wall_ns"] = [int(from_ns), int(until_ns)]
    mapping = [parse_mapping(m) for m in TLOG_BATTERY_STATUS_MAPPING]
    for name, path, shift_ns in (("mcap", mcap_path, 0), ("tlog", tlog_path, int(clock_offset_us) * 1000)):
        fl = runs[name]
        if fl is None:
            out[name]["window"] = {"error": out[name]["whole"]["error"]}
            continue
        a = round((from_ns - margin - shift_ns - fl.t0_ns) * 1e-9, 3)
        b = round((until_ns + margin - shift_ns - fl.t0_ns) * 1e-9, 3)
        out[name]["window_s"] = [a, b]
        win = FlightOptions(t_from=a, t_to=b)
        out[name]["window"] = _figures(analyze_file(path, AnalyzeOptions(flight=win)))
        if name == "tlog":
            out[name]["window_battery_status"] = _figures(analyze_file(path, AnalyzeOptions(flight=win,
                                                                                            mapping=mapping)))
    w_t, w_m = out["tlog"]["window"], out["mcap"]["window"]
    out["distance_difference"] = _difference(w_t.get("distance_m"), w_m.get("distance_m"))
    out["energy_difference"] = _difference(out["tlog"].get("window_battery_status", {}).get("energy_wh"),
                                           w_m.get("energy_wh"))
    out["energy_difference_default"] = _difference(w_t.get("energy_wh"), w_m.get("energy_wh"))
    out["agree"] = (out["distance_difference"] is not None and out["distance_difference"] <= TLOG_AGREEMENT
                    and (out["energy_difference"] is None or out["energy_difference"] <= TLOG_AGREEMENT))
    return out


def fly(path: str = "ellipse", duration: float = 80.0, rate: float = 50.0, state_rate: float = 100.0,
        out_dir: str = "quadpath-flight", hold_after_cut: float = 1.0, state_timeout: float = 0.2,
        start: Optional[list] = None, settle: float = 5.0, node_args: Optional[list] = None,
        use_netns: bool = True, log=print, mavlink: bool = False, bridge_args: Optional[list] = None,
        handshake_timeout: float = 30.0, switches: Optional[list] = None) -> dict:
    """Runs one flight and returns the summary (also written to OUT/summary.json). With `mavlink`, through
    quadpath-mavlink and the simulated vehicle as a PX4-style autopilot (see the module's doc). `switches`:
    (spec, t) pairs, a new path sent to the node t seconds into the flight."""
    from .netns import LOOPBACK_URL, NetnsError, in_private_netns

    node_exe = find_executable("quadpath-node")
    sim_exe = find_executable("quadpath-sim-vehicle")
    bridge_exe = find_executable("quadpath-mavlink") if mavlink else None
    if use_netns and not in_private_netns():
        raise NetnsError("fly() must run inside a private network namespace (see quadpath.onboard.netns)")
    url = os.environ.get("LCM_DEFAULT_URL") or LOOPBACK_URL
    _make_fresh_dir(out_dir)
    files = {k: os.path.join(out_dir, v) for k, v in {
        "mcap": "flight.mcap", "lcmlog": "flight.lcmlog", "node_stats": "node_stats.json",
        "sim_stats": "sim_vehicle_stats.json", "node_log": "node.log", "sim_log": "sim_vehicle.log",
        "summary": "summary.json", "ready": ".recorder-ready", "tlog": "flight.tlog",
        "bridge_stats": "bridge_stats.json", "bridge_log": "bridge.log"}.items()}
    if not mavlink:
        for k in ("tlog", "bridge_stats", "bridge_log"):
            files.pop(k)
    if start is None:
        start = default_start(path)
        if mavlink:
            start = [start[0], start[1], 0.0, start[3]]  # on the ground below the start: the bridge takes off
    takeoff_z = default_start(path)[2]
    env = dict(os.environ, LCM_DEFAULT_URL=url)
    procs: dict[str, subprocess.Popen] = {}
    logs = []
    tap: Optional[MavlinkTap] = None
    gcs: Optional[GroundStation] = None
    offboard_ns = override_ns = None
    override_request_s = None
    override_result = None

    def spawn(name, args, logfile=None):
        out = open(logfile, "w") if logfile else subprocess.DEVNULL
        if logfile:
            logs.append(out)
        procs[name] = subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        return procs[name]

    try:
        rec = spawn("recorder", [sys.executable, "-m", "quadpath.onboard.record", files["mcap"], "--ready-file", files["ready"]],
                    os.path.join(out_dir, "recorder.log"))
        _wait_for_file(files["ready"], rec, 20.0)
        logger = shutil.which("lcm-logger")
        if logger:
            spawn("lcm-logger", [logger, "-q", f"--lcm-url={url}", files["lcmlog"]], os.path.join(out_dir, "lcm-logger.log"))
        else:
            log("quadpath-fly: lcm-logger not found (Debian: liblcm-bin): no .lcmlog written")
        time.sleep(0.5)
        sim_args = [sim_exe, "--rate", str(state_rate), "--start", ",".join(f"{v:.6f}" for v in start),
                    "--stats-json", files["sim_stats"]]
        if mavlink:
            tap = MavlinkTap(files["tlog"]).start()
            sim_args += ["--mavlink", f"udpout:127.0.0.1:{TAP_PORT}", "--mavlink", f"udp:127.0.0.1:{GCS_PORT}"]
        spawn("sim", sim_args, files["sim_log"])
        time.sleep(0.3)
        if mavlink:
            climb = [] if start[2] > 0.0 else ["--arm", "--takeoff", f"{takeoff_z:g}"]
            spawn("bridge", [bridge_exe, "--mavlink", f"udp:127.0.0.1:{BRIDGE_PORT}", "--autopilot", "px4", *climb,
                             "--offboard", "--stats-json", files["bridge_stats"], *(bridge_args or [])],
                  files["bridge_log"])
            time.sleep(0.3)
        pending = sorted(switches or [], key=lambda x: x[1])
        switch_args = ["--path-channel", SWITCH_CHANNEL] if pending else []
        spawn("node", [node_exe, "--path", path, "--rate", str(rate), "--state-timeout", str(state_timeout),
                       "--stats-json", files["node_stats"], *switch_args, *(node_args or [])], files["node_log"])
        if mavlink:
            log(f"quadpath-fly: MAVLink: node -> quadpath-mavlink -> PX4-style autopilot, start "
                f"{', '.join(f'{v:.2f}' for v in start)}; waiting for OFFBOARD (arm, take-off to {takeoff_z:g} m)")
            if not tap.wait_for_mode(6 << 16, handshake_timeout, procs):
                raise FlightError(f"the vehicle did not reach OFFBOARD within {handshake_timeout:g} s (see "
                                  f"{files['bridge_log']})")
            offboard_ns = time.time_ns()
        log(f"quadpath-fly: flying {path} for {duration:g} s at {rate:g} Hz (vehicle state at "
            f"{'30 Hz over MAVLink' if mavlink else f'{state_rate:g} Hz'}), "
            f"start {', '.join(f'{v:.2f}' for v in start)}; LCM {url} in a private network namespace")
        t_start = time.monotonic()
        t_end, sent, lc = t_start + duration, [], None
        while time.monotonic() < t_end:
            if pending and time.monotonic() >= t_start + pending[0][1]:
                try:
                    import lcm
                except ImportError:
                    raise ImportError("quadpath-fly --switch-path needs the lcm package: pip install lcm",
                                      name="lcm") from None

                lc = lc or lcm.LCM(url)
                spec, at = pending.pop(0)
                sent.append({"spec": spec, "at_s": at, "utime": time.time_ns() // 1000})
                lc.publish(SWITCH_CHANNEL, switch_message(spec, sent[-1]["utime"]))
                log(f"quadpath-fly: sent the node a new path at {at:g} s: {spec}")
            for name, p in procs.items():
                if p.poll() is not None:
                    raise FlightError(f"{name} exited early with code {p.returncode} (see {out_dir})")
            time.sleep(0.05)
        if mavlink:
            # The pilot takes over: a ground station switches the autopilot to POSCTL.
            gcs = GroundStation()
            override_ns = time.time_ns()
            override_request_s = override_ns * 1e-9
            log("quadpath-fly: the pilot switches the autopilot to POSCTL (from a ground station)")
            override_result = gcs.set_px4_mode(3)
            if not tap.wait_for_mode(3 << 16, 3.0, procs):
                raise FlightError("the autopilot did not show POSCTL within 3 s of the pilot's switch")
            time.sleep(hold_after_cut)
        cut_ns = time.time_ns()
        log(f"quadpath-fly: cutting the state stream (stopping the vehicle); holding {hold_after_cut:g} s")
        _stop(procs["sim"])
        time.sleep(hold_after_cut)
        node_code = _stop(procs["node"])
        bridge_code = _stop(procs.get("bridge"))
        time.sleep(0.3)
        _stop(procs.get("lcm-logger"))
        rec_code = _stop(procs["recorder"])
    finally:
        for p in procs.values():
            _stop(p, signal.SIGTERM, 5.0)
        for f in logs:
            f.close()
        if tap is not None:
            tap.close()
        if gcs is not None:
            gcs.close()
        if os.path.exists(files["ready"]):
            os.remove(files["ready"])
    if node_code != 0:
        raise FlightError(f"quadpath-node exited with {node_code} (see {files['node_log']})")
    if rec_code != 0:
        raise FlightError(f"quadpath-record exited with {rec_code}")
    summary = {"path": path, "duration_s": duration, "files": {k: v for k, v in files.items() if k != "ready"}}
    summary["flight"] = analyze_flight(files["mcap"], cut_ns, rate, state_timeout, settle,
                                       tracking_from_ns=offboard_ns, tracking_until_ns=override_ns)
    with open(files["node_stats"]) as f:
        summary["node"] = json.load(f)
    with open(files["sim_stats"]) as f:
        summary["sim_vehicle"] = json.load(f)
    if os.path.exists(files["lcmlog"]):
        summary["lcmlog_counts"] = _count_lcm_log(files["lcmlog"])
    fl = summary["flight"]
    due = fl["end_expected_within_s"]
    summary["checks"] = {
        "command rate within 1 % of target": fl["command_rate_error"] <= RATE_TOLERANCE,
        "no NaN in commands or states": fl["nan_in_commands"] == 0 and fl["nan_in_states"] == 0,
        "hover commands after the state stream was cut": fl["hover_after_cut"],
        f"never stalled while tracking (no stalled command after {settle:g} s)": fl["stalled_commands_converged"] == 0,
        f"converged to the path (RMSE after {settle:g} s < {CONVERGED_RMSE_BOUND_M:.2f} m)":
            bool(fl["rmse_converged_m"] < CONVERGED_RMSE_BOUND_M),
        **({f"reached the open path's end (due within 1.5 x length / mean V_d = {due:.1f} s)": fl["end_reached"]}
           if due is not None and fl["tracking_window_s"] >= due else {}),
        "node loop allocated nothing": summary["node"]["loop_heap_allocations"] == 0,
        "lcm-logger wrote the flight": bool(summary.get("lcmlog_counts", {}).get(_channels()["command"])),
    }
    if mavlink:
        with open(files["bridge_stats"]) as f:
            summary["bridge"] = json.load(f)
        summary["bridge"]["exit_code"] = bridge_code
        mv = summary["mavlink"] = analyze_mavlink(files["tlog"], override_request_s, rate)
        mv["pilot_switch_ack"] = override_result
        tl = summary["tlog_vs_mcap"] = compare_tlog_mcap(files["tlog"], files["mcap"], offboard_ns,
                                                         min(cut_ns, override_ns), mv["clock_offset_us"] or 0)
        expected = (["arm", "takeoff"] if start[2] <= 0.0 else []) + ["set mode OFFBOARD"]
        summary["checks"].update({
            "mode handshake: " + ", ".join(expected) + ", each accepted, then OFFBOARD":
                mv["request_sequence"] == expected and mv["all_requests_accepted"] and mv["offboard_at_s"] is not None,
            "setpoint stream ran >= 1 s before OFFBOARD was asked for":
                (mv["stream_before_offboard_request_s"] or 0.0) >= 1.0,
            "setpoints in MAV_FRAME_BODY_NED, velocity + yaw rate only, finite":
                mv["setpoint_frames"] == [SETPOINT_FRAME] and mv["setpoint_type_masks"] == [SETPOINT_TYPE_MASK]
                and mv["setpoints_nonfinite"] == 0,
            "setpoints at the node's rate in OFFBOARD (within 5 %)":
                abs(mv["setpoint_rate_in_offboard_hz"] - rate) <= 0.05 * rate,
            "no setpoint after the pilot's switch to POSCTL, the bridge in override":
                mv["override_at_s"] is not None and mv["setpoints_after_override"] == 0
                and summary["bridge"]["state"] == "override" and bridge_code == 5,
            f"quadpath-analyze agrees on the tlog and the MCAP within {100 * TLOG_AGREEMENT:g} % "
            "(distance, energy; OFFBOARD to the pilot's switch)": tl["agree"],
        })
    summary["switches"] = sent
    summary["checks"].update(_switch_checks(sent, fl["path_switches"], settle, rate))
    with open(files["summary"], "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def _last_setpoint_text(ms: Optional[float]) -> str:
    if ms is None:
        return ""
    return f" (the last one {abs(ms):.1f} ms {'before' if ms <= 0 else 'after'} it)"


def _num(v, fmt: str) -> str:
    return format(v, fmt) if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def _pct(v) -> str:
    return f"{100 * v:.2f} %" if v is not None else "-"


def _tlog_vs_mcap_lines(tl: dict) -> list:
    """The tlog's and the MCAP's figures side by side (tlog / MCAP)."""
    lines = []
    span = (tl["window_wall_ns"][1] - tl["window_wall_ns"][0]) * 1e-9
    for label, key in ((f"the same {span:.1f} s in OFFBOARD", "window"),
                       ("whole logs, each its airborne span", "whole")):
        t, m = tl["tlog"].get(key, {}), tl["mcap"].get(key, {})
        if t.get("error") or m.get("error"):
            lines.append(f"  tlog vs MCAP ({label}): {t.get('error') or m.get('error')}")
            continue
        line = (f"  tlog vs MCAP ({label}): distance {_num(t['distance_m'], '.2f')} / {_num(m['distance_m'], '.2f')} m"
                f" ({_pct(tl['distance_difference']) if key == 'window' else ''})".replace(" ()", ""))
        if key == "window":
            bs = tl["tlog"].get("window_battery_status", {})
            line += (f", energy {_num(bs.get('energy_wh'), '.4f')} / {_num(m['energy_wh'], '.4f')} Wh from the same "
                     f"BATTERY_STATUS messages ({_pct(tl['energy_difference'])}; at most {100 * tl['tolerance']:g} %)"
                     f", the tlog's SYS_STATUS gives {_num(t['energy_wh'], '.4f')} Wh")
        else:
            line += (f", energy {_num(t['energy_wh'], '.4f')} / {_num(m['energy_wh'], '.4f')} Wh"
                     f", airborne {_num(t['airborne_s'], '.1f')} / {_num(m['airborne_s'], '.1f')} s")
        lines.append(line)
    return lines


def format_summary(s: dict) -> str:
    fl, nd = s["flight"], s["node"]
    lines = [
        f"flight: {s['path']} ({fl['path_length_m']:.1f} m, {fl['path_points']} points), {fl['flight_time_s']:.1f} s flown",
        f"  tracking: RMSE {fl['rmse_m']:.3f} m over the flight"
        + (" (to the last path: the analyzer takes one per log)" if fl.get("path_switches") else "")
        + f", {fl['rmse_converged_m']:.3f} m after {fl['settle_s']:g} s "
        f"(max {fl['max_error_converged_m']:.3f} m; quadpath-analyze {s.get('files', {}).get('mcap', 'flight.mcap')} "
        f"--from {fl['converged_window_s'][0]:g} --to {fl['converged_window_s'][1]:g}"
        + (" --path <the first path>" if fl.get("path_switches") else "") + " gives the same)",
        f"  travelled {fl['travelled_m']:.1f} m, mean speed {fl['mean_speed_mps']:.2f} m/s "
        f"(max {fl['max_speed_mps']:.2f} m/s)",
    ]
    if fl.get("report_html"):
        lines.append(f"  report: {fl['report_html']} (the flight's interactive page)")
    if fl["soc_start_percent"] is not None:
        lines.append(f"  battery: SOC {fl['soc_start_percent']:.2f} % -> {fl['soc_end_percent']:.2f} % "
                     f"({fl['consumed_soc_percent']:.2f} % consumed, {fl['energy_wh']:.3f} Wh, mean {fl['mean_power_w']:.1f} W)")
    lines += [
        f"  commands: {fl['commands']} recorded at {fl['command_rate_hz']:.3f} Hz (target {fl['target_rate_hz']:g} Hz, "
        f"error {100 * fl['command_rate_error']:.3f} %), {fl['commands_lost']} lost; interval p50 "
        f"{fl['command_interval_ms']['p50']:.2f} ms, p99 {fl['command_interval_ms']['p99']:.2f} ms",
        f"  node loop: {nd['rate_hz']:.3f} Hz, jitter p50 {nd['jitter_us']['p50']:.0f} us, p99 {nd['jitter_us']['p99']:.0f} us, "
        f"max {nd['jitter_us']['max']:.0f} us, {nd['overruns']} overruns, {nd['loop_heap_allocations']} heap allocations",
        f"  after the cut: first hover command {fl['first_hover_after_cut_s']:.3f} s after the last state, "
        f"{fl['hover_commands_after_cut']} hover commands" if fl["first_hover_after_cut_s"] is not None
        else "  after the cut: no hover command seen",
        f"  statuses: " + ", ".join(f"{k} {v}" for k, v in fl["status_counts"].items()),
        *[f"  switch at {w['at_s']:g} s to {w['spec']}: RMSE after settling {r['rmse_converged_m']:.3f} m, command "
          f"interval across it {r['max_command_gap_ms']:.2f} ms at most, {'announced' if r['announced'] else 'NOT announced'}"
          if (r := w.get("recorded")) else f"  switch at {w['at_s']:g} s to {w['spec']}: not seen in the recording"
          for w in s.get("switches", [])],
        "  recorded: " + ", ".join(f"{v}" for v in (s["files"]["mcap"], s["files"]["lcmlog"], s["files"].get("tlog", ""))
                                   if v and os.path.exists(v)),
    ]
    if "mavlink" in s:
        mv, br = s["mavlink"], s["bridge"]
        lines += [
            "  MAVLink: modes " + " -> ".join(m["mode"] for m in mv["modes"]) +
            f"; requests {', '.join(mv['request_sequence']) or 'none'}; {mv['setpoints']} setpoints "
            f"(frame {mv['setpoint_frames']}, type mask {[hex(x) for x in mv['setpoint_type_masks']]}), "
            f"{mv['setpoint_rate_in_offboard_hz']:.2f} Hz in OFFBOARD",
            f"  bridge: {br['state']} ({br['reason']}); command to setpoint p50 {br['command_to_setpoint_us']['p50']:.1f} us, "
            f"p99 {br['command_to_setpoint_us']['p99']:.1f} us; after the heartbeat that showed the pilot's switch: "
            f"{mv['setpoints_after_override']} setpoints" + _last_setpoint_text(mv['last_setpoint_after_override_ms']),
        ]
    if "tlog_vs_mcap" in s:
        lines += _tlog_vs_mcap_lines(s["tlog_vs_mcap"])
    lines.append("checks:")
    lines += [f"  [{'ok' if ok else 'FAILED'}] {name}" for name, ok in s["checks"].items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="quadpath-fly", description=__doc__.split("\n\n")[0])
    p.add_argument("--path", default="ellipse", help="path spec for quadpath-node (default: the paper's ellipse)")
    p.add_argument("--duration", type=float, default=80.0, help="flight time before the cut [s] (default 80, Table II)")
    p.add_argument("--rate", type=float, default=50.0, help="command rate [Hz] (default 50)")
    p.add_argument("--state-rate", type=float, default=100.0, help="simulated vehicle state rate [Hz] (default 100)")
    p.add_argument("--state-timeout", type=float, default=0.2, help="node watchdog [s] (default 0.2)")
    p.add_argument("--hold", type=float, default=1.0, help="seconds to watch the hover after the cut (default 1)")
    p.add_argument("--settle", type=float, default=5.0, help="seconds excluded from the converged RMSE (default 5)")
    p.add_argument("--start", help="initial hover pose X,Y,Z,YAW (default 0.5 m beside the path's start)")
    p.add_argument("--out", help="output directory (default ./quadpath-flight-<time>); never overwritten")
    p.add_argument("--realtime", action="store_true",
                   help="run the node with SCHED_FIFO + mlockall when permitted (it warns when not)")
    p.add_argument("--mavlink", action="store_true",
                   help="fly through quadpath-mavlink and the simulated vehicle as a PX4-style MAVLink autopilot: "
                        "arm, take-off and OFFBOARD by the bridge, the pilot's switch to POSCTL after --duration, "
                        "MAVLink recorded to flight.tlog")
    p.add_argument("--bridge-arg", action="append", default=[], metavar="ARG",
                   help="with --mavlink: one more quadpath-mavlink argument (repeatable)")
    p.add_argument("--switch-path", action="append", default=[], metavar="SPEC@T",
                   help="send the node a new path SPEC (a --path spec) T seconds into the flight, and check the "
                        "switch; repeatable")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("node_args", nargs=argparse.REMAINDER, help="after --: extra quadpath-node options")
    a = p.parse_args(argv)
    if not (a.duration > 0 and a.rate > 0 and a.state_rate > 0 and a.hold > 0):
        p.error("--duration, --rate, --state-rate and --hold must be > 0")
    start = None
    if a.start:
        try:
            start = [float(v) for v in a.start.split(",")]
        except ValueError:
            start = []
        if len(start) != 4 or not all(math.isfinite(v) for v in start):
            p.error(f"--start: expected X,Y,Z,YAW, got {a.start!r}")
    switches = []
    for sw in a.switch_path:
        spec, _, at = sw.rpartition("@")
        try:
            t = float(at)
        except ValueError:
            t = float("nan")
        if not spec or not 0.0 < t < a.duration:
            p.error(f"--switch-path: expected SPEC@T with 0 < T < --duration, got {sw!r}")
        try:
            switch_message(spec, 0)
        except (QuadpathError, ValueError, OSError) as exc:
            p.error(f"--switch-path {sw!r}: {exc}")
        switches.append((spec, t))
    out = a.out or time.strftime("quadpath-flight-%Y%m%d-%H%M%S")
    if os.path.lexists(out) and not os.path.isdir(out):
        print(f"quadpath-fly: error: output path {out!r} exists and is not a directory: refusing to overwrite it",
              file=sys.stderr)
        return 2
    if os.path.isdir(out) and os.listdir(out):
        print(f"quadpath-fly: error: output directory {out!r} exists and is not empty: refusing to overwrite it",
              file=sys.stderr)
        return 2
    from .netns import NetnsError, reexec_in_private_netns

    try:
        reexec_in_private_netns()  # LCM stays on this machine: the flight runs in its own network namespace
    except NetnsError as exc:
        print(f"quadpath-fly: error: {exc}", file=sys.stderr)
        return 3
    node_args = a.node_args[1:] if a.node_args[:1] == ["--"] else a.node_args
    if a.realtime:
        node_args = ["--realtime", *node_args]
    try:
        s = fly(a.path, a.duration, a.rate, a.state_rate, out, a.hold, a.state_timeout, start, a.settle, node_args,
                log=(lambda *x: print(*x, file=sys.stderr)) if a.json else print, mavlink=a.mavlink,
                bridge_args=a.bridge_arg, switches=switches)
    except (FileExistsError, QuadpathError, ValueError) as exc:
        code = 3 if isinstance(exc, (FlightError, ExecutableNotFound)) or type(exc).__name__ == "NetnsError" else 2
        print(f"quadpath-fly: error: {exc}", file=sys.stderr)
        return code
    print(json.dumps(s, indent=2) if a.json else format_summary(s))
    return 0 if all(s["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
