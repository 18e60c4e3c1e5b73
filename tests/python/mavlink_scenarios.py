"""MAVLink scenarios run inside a private network namespace; each prints one JSON line (the last of stdout).

Used by test_mavlink_*.py through quadpath.onboard.netns.netns_command; not a test module itself.

    python mavlink_scenarios.py NAME [JSON options]

The processes are the real ones: quadpath-sim-vehicle --mavlink (the PX4-style autopilot, links to the relay and
to a ground-station port), quadpath-mavlink (the bridge, listening on 14540 as PX4's offboard API does), and in
between quadpath.onboard.fly.MavlinkTap, which records every frame to a .tlog read back here with pymavlink. The node's
commands are published here on LCM, so their values are known exactly.
"""
import json
import math
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

import lcm

from quadpath.onboard.apps import find_executable
from quadpath.onboard.fly import BRIDGE_PORT, GCS_PORT, TAP_PORT, GroundStation, MavlinkTap, px4_mode_name, read_tlog
from quadpath.onboard.msgs import battery_state_t, vehicle_state_t, velocity_command_t

PX4_OFFBOARD, PX4_POSCTL, PX4_LOITER = 6 << 16, 3 << 16, (4 << 16) | (3 << 24)
LOCK_WINDOW_S = 1.5  # quadpath-mavlink's default --lock-window


class CommandPublisher:
    """Publishes velocity_command_t at `rate` on LCM, with the values and status set on it, stamped now."""

    def __init__(self, lc, rate=50.0):
        self.lc, self.period = lc, 1.0 / rate
        self.velocity, self.status, self.on = [0.0] * 4, 0, False
        self.seq, self.sent = 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        nxt = time.monotonic()
        while not self._stop.is_set():
            if self.on:
                c = velocity_command_t()
                c.utime = int(time.time() * 1e6)
                c.seq = self.seq
                c.velocity_body = list(self.velocity)
                c.status = self.status
                c.state_seq = -1
                self.lc.publish("QUADPATH_COMMAND", c.encode())
                self.seq += 1
                self.sent += 1
            nxt += self.period
            time.sleep(max(0.0, nxt - time.monotonic()))

    def close(self):
        self._stop.set()
        self._thread.join(2)


class Rig:
    """The autopilot, the relay and (optionally) the bridge, with LCM for the node's side."""

    def __init__(self, start="0,0,1,0", bridge_args=None, sim_args=None, bridge=True):
        self.dir = tempfile.mkdtemp(prefix="mavlink_")
        self.tlog = os.path.join(self.dir, "flight.tlog")
        self.tap = MavlinkTap(self.tlog).start()
        self.sim = subprocess.Popen(
            [find_executable("quadpath-sim-vehicle"), "--mavlink", f"udpout:127.0.0.1:{TAP_PORT}",
             "--mavlink", f"udp:127.0.0.1:{GCS_PORT}", "--start", start, "--stats-json",
             os.path.join(self.dir, "sim.json"), *(sim_args or [])],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lc = lcm.LCM(os.environ["LCM_DEFAULT_URL"])
        self.states = []
        self.lc.subscribe("QUADPATH_STATE", self._on_state)
        self.batteries = 0
        self.battery_msgs = []  # (voltage, current, soc, energy_wh, charge_mah) of each battery_state_t
        self.lc.subscribe("QUADPATH_BATTERY", self._on_battery)
        self._stop = threading.Event()
        self._lcm_thread = threading.Thread(target=self._spin, daemon=True)
        self._lcm_thread.start()
        self.commands = CommandPublisher(self.lc)
        self.bridge = None
        if bridge:
            self.start_bridge(bridge_args or [])

    def start_bridge(self, args):
        self.bridge_stats = os.path.join(self.dir, "bridge.json")
        self.bridge = subprocess.Popen(
            [find_executable("quadpath-mavlink"), "--mavlink", f"udp:127.0.0.1:{BRIDGE_PORT}",
             "--stats-json", self.bridge_stats, *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def _spin(self):
        while not self._stop.is_set():
            self.lc.handle_timeout(50)

    def _on_state(self, ch, data):
        s = vehicle_state_t.decode(data)
        self.states.append({"t": time.time(), "position": list(s.position), "yaw": s.yaw, "seq": s.seq,
                            "velocity_body": list(s.velocity_body), "yaw_rate": s.yaw_rate,
                            "attitude": list(s.attitude), "source": s.source, "utime": s.utime})

    def _on_battery(self, ch, data):
        self.batteries += 1
        b = battery_state_t.decode(data)
        self.battery_msgs.append((b.voltage, b.current, b.soc, b.energy_wh, b.charge_mah))

    def wait_mode(self, mode, timeout):
        return self.tap.wait_for_mode(mode, timeout)

    def stop_bridge(self, sig=signal.SIGINT, timeout=15):
        if self.bridge is None:
            return None
        if self.bridge.poll() is None:
            self.bridge.send_signal(sig)
        try:
            out, err = self.bridge.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.bridge.kill()
            out, err = self.bridge.communicate()
        stats = json.load(open(self.bridge_stats)) if os.path.exists(self.bridge_stats) else None
        return {"rc": self.bridge.returncode, "stdout": out, "stderr": err, "stats": stats}

    def close(self):
        self.commands.close()
        bridge = self.stop_bridge()
        if self.sim.poll() is None:
            self.sim.send_signal(signal.SIGINT)
        out, err = self.sim.communicate(timeout=15)
        self._stop.set()
        self._lcm_thread.join(2)
        self.tap.close()
        sim_path = os.path.join(self.dir, "sim.json")
        sim_stats = json.load(open(sim_path)) if os.path.exists(sim_path) else None
        return bridge, {"rc": self.sim.returncode, "stderr": err, "stats": sim_stats}


def tlog_summary(path, since=0.0):
    """Setpoints, requests, acks and modes of the .tlog (pymavlink's reader)."""
    setpoints, requests, modes, acks, batteries = [], [], [], [], []
    last = None
    for t, m in read_tlog(path):
        kind, comp = m.get_type(), m.get_srcComponent()
        if t < since:
            continue
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and comp == 191:
            setpoints.append({"t": t, "frame": m.coordinate_frame, "mask": m.type_mask,
                              "v": [m.vx, m.vy, m.vz, m.yaw_rate], "target": [m.target_system, m.target_component],
                              "pos": [m.x, m.y, m.z], "yaw": m.yaw})
        elif kind == "COMMAND_LONG" and comp == 191:
            requests.append({"t": t, "command": m.command, "p": [m.param1, m.param2, m.param3, m.param7]})
        elif kind == "COMMAND_ACK" and comp == 1:
            acks.append({"t": t, "command": m.command, "result": m.result, "target": [m.target_system, m.target_component]})
        elif kind == "BATTERY_STATUS" and comp == 1:
            batteries.append({"t": t, "id": m.id, "voltages": list(m.voltages), "current_cA": m.current_battery,
                              "remaining": m.battery_remaining, "energy_hJ": m.energy_consumed,
                              "consumed_mAh": m.current_consumed})
        elif kind == "HEARTBEAT" and comp == 1 and m.custom_mode != last:
            modes.append({"t": t, "mode": px4_mode_name(m.custom_mode), "armed": bool(m.base_mode & 128)})
            last = m.custom_mode
    return {"setpoints": setpoints, "requests": requests, "acks": acks, "modes": modes, "batteries": batteries}


def nan_safe(x):
    return json.loads(json.dumps(x, default=str).replace("NaN", "null"))


# ---- scenarios ----

def handshake(opt):
    """On the ground: --arm --takeoff 1 --offboard; known commands; a hover; then the commands stop."""
    r = Rig(start="2,3,0,0.5", bridge_args=["--autopilot", "px4", "--arm", "--takeoff", "1.0", "--offboard"])
    r.commands.velocity = [0.0, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 20)
    t_offboard = time.time()
    r.commands.velocity = [0.5, 0.3, 0.2, 0.1]  # forward, left, up, counter-clockwise
    time.sleep(2.0)
    t_hover = time.time()
    r.commands.status = 3  # the node's stale-state hover, with a (wrong) non-zero velocity
    time.sleep(1.0)
    t_cut = time.time()
    r.commands.on = False  # the node's commands stop: the stream stops, PX4 holds after COM_OF_LOSS_T
    held = r.wait_mode(PX4_LOITER, 5)
    time.sleep(1.5)
    bridge, sim = r.close()
    return {"offboard": offboard, "held": held, "t_offboard": t_offboard, "t_hover": t_hover, "t_cut": t_cut,
            "tlog": tlog_summary(r.tlog), "bridge": bridge, "sim": sim, "states": r.states[-5:], "n_states": len(r.states),
            "battery_msgs": r.battery_msgs,
            "state_at_offboard": state_at(r.states, t_offboard), "state_at_hover": state_at(r.states, t_hover)}


def state_at(states, t):
    """The last state received before wall time t."""
    before = [s for s in states if s["t"] <= t]
    return before[-1] if before else None


def override(opt):
    """Airborne in Hold, --offboard; the pilot switches to POSCTL from a ground station."""
    r = Rig(start="0,0,1,0", bridge_args=["--offboard"])
    r.commands.velocity = [0.4, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 15)
    time.sleep(1.5)
    gcs = GroundStation()
    t_switch = time.time()
    ack = gcs.set_px4_mode(3)
    posctl = r.wait_mode(PX4_POSCTL, 3)
    time.sleep(2.0)  # the node keeps commanding: nothing may reach the autopilot
    gcs.close()
    bridge = r.stop_bridge()
    _, sim = r.close()
    return {"offboard": offboard, "posctl": posctl, "ack": ack, "t_switch": t_switch, "tlog": tlog_summary(r.tlog),
            "bridge": bridge, "sim": sim}


def stop_signal(opt):
    """Airborne, --offboard, flying; SIGINT/SIGTERM to the bridge: zero velocity, then Hold."""
    r = Rig(start="0,0,1,0", bridge_args=["--offboard"])
    r.commands.velocity = [0.8, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 15)
    time.sleep(2.0)
    t_signal = time.time()
    if opt.get("twice"):  # a second signal during the stop: out at once
        r.bridge.send_signal(signal.SIGINT)
        time.sleep(0.1)
    bridge = r.stop_bridge(getattr(signal, opt.get("signal", "SIGINT")))
    bridge["exit_after_s"] = time.time() - t_signal
    r.commands.on = False
    held = r.wait_mode(PX4_LOITER, 2)
    time.sleep(1.5)  # the vehicle holds: it must not fall or drift away
    last = r.states[-1] if r.states else None
    _, sim = r.close()
    return {"offboard": offboard, "held": held, "t_signal": t_signal, "tlog": tlog_summary(r.tlog), "bridge": bridge,
            "sim": sim, "last_state": last}


def no_flags(opt):
    """No --arm/--takeoff/--offboard: the bridge streams but never asks; the pilot switches to OFFBOARD."""
    r = Rig(start="0,0,1,0", bridge_args=[])
    r.commands.velocity = [0.0, 0.5, 0.0, 0.0]
    r.commands.on = True
    time.sleep(4.0)
    mode_before = px4_mode_name(r.tap.vehicle_mode) if r.tap.vehicle_mode is not None else None
    gcs = GroundStation()
    ack = gcs.set_px4_mode(6)
    offboard = r.wait_mode(PX4_OFFBOARD, 3)
    time.sleep(2.0)
    gcs.close()
    t_close = time.time()
    bridge, sim = r.close()
    return {"mode_before": mode_before, "ack": ack, "offboard": offboard, "t_close": t_close, "tlog": tlog_summary(r.tlog),
            "bridge": bridge, "sim": sim}


def garbage_datagrams(rng, good_frames):
    """Datagrams that must not make the bridge send anything: random bytes, truncated and corrupted frames (of
    the autopilot's system), unknown messages, frames of another system (a forged OFFBOARD heartbeat and an ack
    from system 42)."""
    from pymavlink.dialects.v20 import common as m2

    forger = m2.MAVLink(None, srcSystem=42, srcComponent=1)
    forged_hb = m2.MAVLink_heartbeat_message(2, 12, 129, PX4_OFFBOARD, 4, 3).pack(forger)
    ack = m2.MAVLink_command_ack_message(176, 0, 0, 0, 1, 191).pack(forger)
    out = []
    count = 600
    for k in range(count):
        kind = k % 8
        g = rng.choice(good_frames)
        if kind == 0:
            out.append(bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 300))))
        elif kind == 1:
            out.append(g[: rng.randint(1, len(g) - 1)])  # truncated
        elif kind == 2:
            b = bytearray(g)
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)  # one bit flipped: CRC fails
            out.append(bytes(b))
        elif kind == 3:
            out.append(forged_hb)  # another system claiming OFFBOARD: not the autopilot the bridge follows
        elif kind == 4:
            b = bytearray(g)
            b[7:10] = rng.getrandbits(24).to_bytes(3, "little")  # unknown message id: no CRC_EXTRA, dropped
            out.append(bytes(b))
        elif kind == 5:
            out.append(b"\xfd" * rng.randint(1, 400))  # start bytes only
        elif kind == 6:
            # a truncated frame, then a whole one (of system 42: ignored) in the same datagram. A whole frame
            # with the autopilot's own system id would be believed: MAVLink without signing cannot tell.
            out.append(g[: len(g) // 2] + forged_hb)
        else:
            out.append(ack)
    return out


def garbage(opt):
    """No node command: garbage and truncated MAVLink (and LCM) reach the bridge; nothing may be sent; then
    real commands still flow."""
    r = Rig(start="0,0,1,0", bridge_args=["--offboard"])
    time.sleep(1.5 + LOCK_WINDOW_S)  # the bridge locked on the autopilot (its first heartbeat + the lock window)
    rng = random.Random(opt.get("seed", 3))
    from pymavlink.dialects.v20 import common as m2

    mav = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    good = [m2.MAVLink_heartbeat_message(2, 12, 157, PX4_OFFBOARD, 4, 3).pack(mav),
            m2.MAVLink_local_position_ned_message(1, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3).pack(mav),
            m2.MAVLink_attitude_message(1, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(mav)]
    sent = 0
    t_end = time.monotonic() + opt.get("duration", 3.0)
    datagrams = garbage_datagrams(rng, good)
    i = 0
    while time.monotonic() < t_end:
        r.tap.send_to_bridge(datagrams[i % len(datagrams)])
        i += 1
        sent += 1
        if i % 20 == 0:  # garbage on the LCM command channel too
            r.lc.publish("QUADPATH_COMMAND", bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 120))))
        time.sleep(0.002)
    alive_after_garbage = r.bridge.poll() is None
    setpoints_during = r.tap.setpoints
    r.commands.velocity = [0.3, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 10)
    time.sleep(1.0)
    bridge, sim = r.close()
    return {"sent": sent, "alive_after_garbage": alive_after_garbage, "setpoints_during_garbage": setpoints_during,
            "offboard_after": offboard, "setpoints_total": r.tap.setpoints, "bridge": bridge, "sim": sim}


def odometry(opt):
    """The state from ODOMETRY instead of LOCAL_POSITION_NED + ATTITUDE: the same vehicle_state_t."""
    r = Rig(start="2,3,1,0.5", bridge_args=["--state-source", opt.get("source", "odometry")])
    time.sleep(2.0 + LOCK_WINDOW_S)  # states are published once the bridge locked on the autopilot
    bridge, sim = r.close()
    return {"states": r.states[-3:], "n_states": len(r.states), "batteries": r.batteries, "bridge": bridge}


def mavsdk(opt):
    """MAVSDK (the autopilot's own SDK) against quadpath-sim-vehicle --mavlink: connect, telemetry, arm,
    offboard, a velocity setpoint, stop."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.offboard import Offboard, OffboardError, VelocityBodyYawspeed
    from mavsdk.plugins.telemetry import FlightMode, LandedState, Telemetry

    def mode():
        return FlightMode(int(tel.flight_mode())).name

    def landed():
        return LandedState(int(tel.landed_state())).name

    d = tempfile.mkdtemp(prefix="mavsdk_")
    sim = subprocess.Popen([find_executable("quadpath-sim-vehicle"), "--mavlink", "udpout:127.0.0.1:14540",
                            "--start", "2,3,0,0.5", "--stats-json", os.path.join(d, "sim.json")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    res = {}
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    res["connection"] = int(m.add_any_connection("udpin://0.0.0.0:14540"))
    system = m.first_autopilot(10.0)
    res["connected"] = system is not None
    tel, act, off = Telemetry(system), Action(system), Offboard(system)

    def wait(pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.05)
        return False

    def pv():
        p = tel.position_velocity_ned()
        return [p.position.north_m, p.position.east_m, p.position.down_m,
                p.velocity.north_m_s, p.velocity.east_m_s, p.velocity.down_m_s]

    wait(lambda: tel.battery().voltage_v > 0, 5)
    res["initial"] = {"pv": pv(), "yaw_deg": tel.attitude_euler().yaw_deg, "flight_mode": mode(),
                      "armed": tel.armed(), "landed_state": landed(), "in_air": tel.in_air(),
                      "battery_v": tel.battery().voltage_v, "battery_percent": tel.battery().remaining_percent}
    try:
        off.start()
        res["offboard_without_setpoint"] = "started"
    except OffboardError as e:
        res["offboard_without_setpoint"] = str(e)
    act.arm()
    res["armed"] = wait(lambda: tel.armed(), 3)
    off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, -1.0, 0.0))  # up 1 m/s
    off.start()
    res["offboard_active"] = off.is_active()
    res["mode_after_start"] = mode() if wait(lambda: mode() == "OFFBOARD", 3) else mode()
    wait(lambda: pv()[2] < -2.0, 6)
    res["after_climb"] = {"pv": pv(), "in_air": tel.in_air(), "landed_state": landed()}
    off.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))  # forward 1 m/s
    time.sleep(3.0)
    res["after_forward"] = {"pv": pv(), "yaw_deg": tel.attitude_euler().yaw_deg, "pitch_deg": tel.attitude_euler().pitch_deg}
    off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))  # yaw clockwise 30 deg/s
    yaw0 = tel.attitude_euler().yaw_deg
    time.sleep(1.0)
    res["yaw_change_deg"] = ((tel.attitude_euler().yaw_deg - yaw0 + 180) % 360) - 180
    off.stop()
    res["mode_after_stop"] = mode() if wait(lambda: mode() == "HOLD", 3) else mode()
    m.destroy()
    sim.send_signal(signal.SIGINT)
    out, err = sim.communicate(timeout=10)
    res["sim_rc"] = sim.returncode
    res["sim_stats"] = json.load(open(os.path.join(d, "sim.json")))
    return res


class Rogue:
    """Another MAVLink sender on its own UDP port (not the autopilot's address): sends frames to the bridge with
    the ids it is given, and counts every datagram the bridge sends it (none may come)."""

    def __init__(self, system, component=1):
        from pymavlink.dialects.v20 import common as m2

        self.m2 = m2
        self.mav = m2.MAVLink(None, srcSystem=system, srcComponent=component)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.received = 0
        self.sent = 0

    def send(self, msg):
        self.sock.sendto(msg.pack(self.mav), ("127.0.0.1", BRIDGE_PORT))
        self.sent += 1

    def heartbeat(self, mode):
        self.send(self.m2.MAVLink_heartbeat_message(2, 12, 157, mode, 4, 3))  # quadrotor, PX4, armed

    def drain(self):
        while True:
            try:
                self.sock.recv(65536)
            except BlockingIOError:
                return self.received
            self.received += 1

    def close(self):
        self.drain()
        self.sock.close()


def rogue_first(opt):
    """A rogue heartbeat (system 42 on another port, claiming an armed PX4 in OFFBOARD) before the autopilot's,
    then at 5 Hz: without --target-system the bridge refuses to choose; with it, it follows the autopilot only."""
    r = Rig(start="0,0,1,0", bridge=False)
    rogue = Rogue(42)
    r.commands.velocity = [0.4, 0.0, 0.0, 0.0]
    r.commands.on = True
    t_start = time.time()
    r.start_bridge(opt.get("bridge_args", []))
    end = time.monotonic() + opt.get("duration", 6.0)
    k = 0
    while time.monotonic() < end and r.bridge.poll() is None:
        rogue.heartbeat(PX4_OFFBOARD)
        if k % 2 == 0:  # and its "positions"
            rogue.send(rogue.m2.MAVLink_attitude_message(1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            rogue.send(rogue.m2.MAVLink_local_position_ned_message(1, 1e30, -1e30, -500.0, 3.0, 0.0, 0.0))
        rogue.drain()
        k += 1
        time.sleep(0.05 if k < 20 else 0.2)  # 20 Hz while the bridge starts, so the rogue is heard first
    exit_after = time.time() - t_start if r.bridge.poll() is not None else None
    offboard = r.tap.vehicle_mode == PX4_OFFBOARD
    bridge = r.stop_bridge()
    states = list(r.states)
    rogue.close()
    _, sim = r.close()
    return {"exit_after_s": exit_after, "offboard": offboard, "bridge": bridge, "sim": sim,
            "rogue_sent": rogue.sent, "rogue_received": rogue.received, "setpoints": r.tap.setpoints,
            "n_states": len(states), "max_abs_position": max((max(abs(v) for v in s["position"]) for s in states),
                                                              default=None),
            "sources": sorted({s["source"] for s in states}), "tlog": tlog_summary(r.tlog)}


def rogue_port(opt):
    """Flying in OFFBOARD under the bridge; then a rogue on another port with the autopilot's own ids (system 1,
    component 1): a POSCTL heartbeat (an override, if believed), positions at 1e30 m, a flood of refusing acks;
    and the same flood of acks from the autopilot's own address. Nothing of it may be followed or flood stderr."""
    r = Rig(start="0,0,1,0", bridge_args=["--offboard"])
    r.commands.velocity = [0.3, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 15)
    from pymavlink.dialects.v20 import common as m2

    rogue = Rogue(1)
    own = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    ack = m2.MAVLink_command_ack_message(176, 4, 0, 0, 1, 191)  # MAV_RESULT_FAILED for DO_SET_MODE, to the bridge
    t_rogue = time.time()
    end = time.monotonic() + opt.get("duration", 3.0)
    acks = 0
    k = 0
    while time.monotonic() < end:
        if k % 50 == 0:
            rogue.heartbeat(PX4_POSCTL)
            rogue.send(m2.MAVLink_local_position_ned_message(1, 1e30, 1e30, -1e30, 0.0, 0.0, 0.0))
        rogue.send(ack)
        r.tap.send_to_bridge(ack.pack(own))  # the autopilot's address and ids: acks of nothing pending
        acks += 2
        rogue.drain()
        k += 1
        time.sleep(0.0005)
    t_end = time.time()
    still_offboard = r.tap.vehicle_mode == PX4_OFFBOARD
    time.sleep(0.5)
    states = [s for s in r.states if s["t"] >= t_rogue]
    bridge = r.stop_bridge()
    rogue.close()
    _, sim = r.close()
    return {"offboard": offboard, "still_offboard": still_offboard, "acks": acks, "rogue_sent": rogue.sent,
            "rogue_received": rogue.received, "bridge": bridge, "sim": sim, "t_rogue": t_rogue, "t_end": t_end,
            "n_states": len(states), "max_abs_position": max((max(abs(v) for v in s["position"]) for s in states),
                                                              default=None),
            "setpoints_during": len(between_t(tlog_summary(r.tlog)["setpoints"], t_rogue, t_end))}


def absurd_state(opt):
    """Flying in OFFBOARD; the autopilot's own address and ids report LOCAL_POSITION_NED at 1e30 m, ten times as
    often as its real ones, for a while: the bridge sends the node's commands as zero velocity meanwhile."""
    r = Rig(start="0,0,1,0", bridge_args=["--offboard"])
    r.commands.velocity = [0.3, 0.0, 0.0, 0.0]
    r.commands.on = True
    offboard = r.wait_mode(PX4_OFFBOARD, 15)
    from pymavlink.dialects.v20 import common as m2

    far = m2.MAVLink_local_position_ned_message(1, 1e30, 0.0, -1.0, 0.0, 0.0, 0.0).pack(
        m2.MAVLink(None, srcSystem=1, srcComponent=1))
    t0 = time.time()
    sent = 0
    end = time.monotonic() + opt.get("duration", 1.5)
    while time.monotonic() < end:
        r.tap.send_to_bridge(far)
        sent += 1
        time.sleep(0.002)
    t1 = time.time()
    time.sleep(1.0)
    states = list(r.states)
    bridge, sim = r.close()
    setpoints = tlog_summary(r.tlog)["setpoints"]
    during = between_t(setpoints, t0 + 0.05, t1)
    after = between_t(setpoints, t1 + 0.3, t1 + 1.0)
    return {"offboard": offboard, "sent": sent, "bridge": bridge, "sim": sim,
            "during": len(during), "zero_during": sum(1 for x in during if x["v"] == [0.0, 0.0, 0.0, 0.0]),
            "after": len(after), "moving_after": sum(1 for x in after if x["v"][0] != 0.0),
            "absurd_published": sum(1 for x in states if max(abs(v) for v in x["position"]) >= 1e29)}


def between_t(items, t0, t1):
    return [x for x in items if t0 <= x["t"] <= t1]



SCENARIOS = {f.__name__: f for f in (handshake, override, stop_signal, no_flags, garbage, odometry, mavsdk, rogue_first,
                                     rogue_port, absurd_state)}


def main():
    name = sys.argv[1]
    opt = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    result = SCENARIOS[name](opt)
    print(json.dumps(nan_safe(result), default=str))


if __name__ == "__main__":
    main()
