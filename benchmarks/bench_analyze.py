"""Benchmark of quadpath-analyze against the raw read of the same file, in the same run.

A synthetic one-hour flight at 200 Hz (state + battery: 720,000 samples of each, 1.44 M messages) is
written through the real writers as
  - MCAP (ROS 2 CDR: nav_msgs/Odometry /odom + sensor_msgs/BatteryState /battery, zstd chunks),
  - a ROS 2 bag (rosbags rosbag2 writer, sqlite3 storage, same topics),
  - an LCM eventlog (lcm.EventLog: quadpath_msgs vehicle_state_t + battery_state_t),
  - a PX4 ULog (quadpath.io.autopilot_writers: vehicle_local_position + battery_status, NED, as PX4 logs).
For each file, in fresh child processes (so peak memory is per run), it times
  - the raw read: iterating every message with mcap (make_reader().iter_messages(), and also the linear
    StreamReader quadpath itself uses) / rosbags (AnyReader.messages()) / lcm (EventLog) without decoding;
    for the ULog, pyulog's own read (ULog(path): every topic parsed into numpy arrays), and
  - the analyzer: quadpath.analysis.analyze_file (read, decode, dead reckoning, closest points, energy),
and prints the medians over --repeat runs, the ratio analyzer / raw read, and each run's peak RSS.
Targets (issue 5): <= 2x the raw read time and <= 200 MB peak memory.

    python benchmarks/bench_analyze.py [--minutes 60] [--rate 200] [--repeat 3] [--keep DIR]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

START_NS = 1_700_000_000_000_000_000
#: A pack big enough for the hour (the paper's 1050 mAh pack lasts ~12 min): 3S 10.5 Ah.
CAPACITY_MAH = 10500.0


def synthetic_flight(minutes: float, rate: float):
    """The paper's ellipse (a = 8, b = 4, z = 1 m) flown at ~1.5 m/s, with a 3S pack drawing ~4.6 A."""
    n = int(minutes * 60 * rate) + 1
    t = np.arange(n) / rate
    a, b, v = 8.0, 4.0, 1.5
    omega = v / math.sqrt((a * a + b * b) / 2)  # ~ constant speed on average
    th = omega * t
    # a radial tracking error of ~0.1-0.2 m wandering along the lap, so RMSE is not trivially 0
    r = 1.0 + 0.015 * np.sin(7.0 * th) + 0.01 * np.sin(0.05 * t)
    x, y = a * r * np.cos(th), b * r * np.sin(th)
    dx, dy = np.gradient(x, t), np.gradient(y, t)
    yaw = np.arctan2(dy, dx)
    speed = np.hypot(dx, dy)
    rng = np.random.default_rng(1)
    current = 4.6 + 0.2 * rng.standard_normal(n)
    voltage = 12.4 - 1.2 * t / t[-1] - 0.02 * rng.standard_normal(n)
    soc = 100.0 - np.cumsum(current) / rate / 3.6 / CAPACITY_MAH * 100.0
    return dict(t=t, x=x, y=y, z=np.ones(n), yaw=yaw, vx=speed, vy=np.zeros(n), vz=np.zeros(n),
                wz=np.gradient(np.unwrap(yaw), t), current=current, voltage=voltage, soc=soc)


def _template_rows(ts, msgtype: str, msg, n: int):
    """n copies of one serialized message, as an (n, L) uint8 array, and the layout of its fields."""
    data = ts.serialize_cdr(msg, msgtype)
    return np.tile(np.frombuffer(data, np.uint8), (n, 1)), data


def _patch(rows: np.ndarray, data: bytes, ts, msgtype: str, values: dict):
    """Writes columns into the rows at the fields' offsets (found by the analyzer's own layout walker on
    the template, then cross-checked by decoding a few rows with rosbags)."""
    from quadpath.analysis.fastdecode import _ros_walk

    lay = _ros_walk(data, ts, msgtype, True, set(values))
    for path, col in values.items():
        off, kind = lay.leaves[path]
        size = np.dtype(kind).itemsize
        rows[:, off:off + size] = np.ascontiguousarray(col, dtype=kind).view(np.uint8).reshape(-1, size)


def ros2_messages(f):
    """(t_ns, odom bytes, battery bytes) arrays for the flight, CDR, built vectorised from templates."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    n = len(f["t"])
    t_ns = START_NS + np.round(f["t"] * 1e9).astype(np.int64)
    sec, nsec = (t_ns // 10**9).astype(np.int32), (t_ns % 10**9).astype(np.uint32)
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="odom")
    V3, P, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    z36 = np.zeros(36)
    odom = T["nav_msgs/msg/Odometry"](
        header=hdr, child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
            position=P(x=0.0, y=0.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0)), covariance=z36),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
            linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)), covariance=z36))
    rows, data = _template_rows(ts, "nav_msgs/msg/Odometry", odom, n)
    _patch(rows, data, ts, "nav_msgs/msg/Odometry", {
        "header.stamp.sec": sec, "header.stamp.nanosec": nsec,
        "pose.pose.position.x": f["x"], "pose.pose.position.y": f["y"], "pose.pose.position.z": f["z"],
        "pose.pose.orientation.z": np.sin(f["yaw"] / 2), "pose.pose.orientation.w": np.cos(f["yaw"] / 2),
        "twist.twist.linear.x": f["vx"], "twist.twist.linear.y": f["vy"], "twist.twist.linear.z": f["vz"],
        "twist.twist.angular.z": f["wz"]})
    bat = T["sensor_msgs/msg/BatteryState"](
        header=hdr, voltage=0.0, temperature=math.nan, current=0.0, charge=math.nan, capacity=math.nan,
        design_capacity=10.5, percentage=0.0, power_supply_status=2, power_supply_health=1,
        power_supply_technology=3, present=True, cell_voltage=np.zeros(0, np.float32),
        cell_temperature=np.zeros(0, np.float32), location="", serial_number="")
    brows, bdata = _template_rows(ts, "sensor_msgs/msg/BatteryState", bat, n)
    _patch(brows, bdata, ts, "sensor_msgs/msg/BatteryState", {
        "header.stamp.sec": sec, "header.stamp.nanosec": nsec, "voltage": f["voltage"],
        "current": -f["current"], "percentage": f["soc"] / 100.0})
    # cross-check a few rows with rosbags' own deserializer
    for i in (0, n // 2, n - 1):
        o = ts.deserialize_cdr(rows[i].tobytes(), "nav_msgs/msg/Odometry")
        assert abs(o.pose.pose.position.x - f["x"][i]) < 1e-12 and o.header.stamp.sec == sec[i]
        b = ts.deserialize_cdr(brows[i].tobytes(), "sensor_msgs/msg/BatteryState")
        assert abs(b.current + f["current"][i]) < 1e-5
    return ts, t_ns, rows, brows


def write_mcap(f, out: Path):
    from mcap.writer import Writer

    ts, t_ns, rows, brows = ros2_messages(f)
    with open(out, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="quadpath-bench")
        ids = {}
        for topic, mtype in (("/odom", "nav_msgs/msg/Odometry"), ("/battery", "sensor_msgs/msg/BatteryState")):
            text, _ = ts.generate_msgdef(mtype, ros_version=2)
            sid = w.register_schema(name=mtype, encoding="ros2msg", data=text.encode())
            ids[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
        for i in range(len(t_ns)):
            t = int(t_ns[i])
            w.add_message(ids["/odom"], log_time=t, data=rows[i].tobytes(), publish_time=t)
            w.add_message(ids["/battery"], log_time=t, data=brows[i].tobytes(), publish_time=t)
        w.finish()


def write_ros2(f, out: Path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts, t_ns, rows, brows = ros2_messages(f)
    with Writer(out, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        cb = w.add_connection("/battery", "sensor_msgs/msg/BatteryState", typestore=ts)
        for i in range(len(t_ns)):
            t = int(t_ns[i])
            w.write(co, t, rows[i].tobytes())
            w.write(cb, t, brows[i].tobytes())


def write_lcm(f, out: Path):
    import lcm
    from quadpath.io.writers import _lcm_classes

    classes, _ = _lcm_classes()
    VS, BS = classes["vehicle_state_t"], classes["battery_state_t"]
    log = lcm.EventLog(str(out), "w", overwrite=False)
    ut = (START_NS // 1000 + np.round(f["t"] * 1e6)).astype(np.int64)
    s, b = VS(), BS()
    s.attitude = [0.0, 0.0, 0.0]
    s.source = "bench"
    b.energy_wh = b.charge_mah = 0.0
    for i in range(len(ut)):
        s.utime = b.utime = int(ut[i])
        s.position = [f["x"][i], f["y"][i], f["z"][i]]
        s.yaw = f["yaw"][i]
        s.velocity_body = [f["vx"][i], f["vy"][i], f["vz"][i]]
        s.yaw_rate = f["wz"][i]
        log.write_event(s.utime, "QUADPATH_STATE", s.encode())
        b.voltage, b.current, b.soc = f["voltage"][i], f["current"][i], f["soc"][i]
        b.power = b.voltage * b.current
        log.write_event(b.utime, "QUADPATH_BATTERY", b.encode())
    log.close()


def write_ulog(f, out: Path):
    from quadpath.io.autopilot_writers import write_ulog as _write

    ts = (10_000_000 + np.round(f["t"] * 1e6)).astype(np.uint64)
    heading = np.pi / 2 - f["yaw"]  # NED: clockwise from north
    ve = np.cos(f["yaw"]) * f["vx"]
    vn = np.sin(f["yaw"]) * f["vx"]
    dt = 1.0 / (len(ts) / (f["t"][-1] - f["t"][0]))
    _write(out, {
        "vehicle_local_position": {"timestamp": ts, "xy_valid": 1, "z_valid": 1, "v_xy_valid": 1, "v_z_valid": 1,
                                   "x": f["y"], "y": f["x"], "z": -f["z"], "vx": vn, "vy": ve, "vz": -f["vz"],
                                   "heading": heading},
        "battery_status": {"timestamp": ts, "voltage_v": f["voltage"], "current_a": f["current"],
                           "discharged_mah": np.cumsum(f["current"]) * dt / 3.6, "remaining": f["soc"] / 100.0,
                           "connected": 1}})


# ---- the measured work, run in a child process ----
def _raw_stream(path: str) -> int:
    """MCAP's linear StreamReader over every record (what quadpath's MCAP reader uses), no decoding."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = 0
    with open(path, "rb") as fh:
        for rec in StreamReader(fh).records:
            if isinstance(rec, Message):
                n += 1
    return n


def _raw_read(path: str) -> int:
    p = Path(path)
    n = 0
    if p.suffix == ".mcap":
        from mcap.reader import make_reader

        with open(p, "rb") as fh:
            for _ in make_reader(fh).iter_messages():
                n += 1
    elif p.is_dir():
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        with AnyReader([p], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
            for _ in r.messages():
                n += 1
    elif p.suffix == ".ulg":
        from pyulog import ULog

        n = sum(len(d.data["timestamp"]) for d in ULog(str(p)).data_list)
    else:
        import lcm

        for _ in lcm.EventLog(str(p), "r"):
            n += 1
    return n


def _analyze(path: str) -> int:
    from quadpath.analysis import AnalyzeOptions, EnergyOptions, analyze_file

    r = analyze_file(path, AnalyzeOptions(path_spec="ellipse", energy=EnergyOptions(capacity_mah=CAPACITY_MAH)))
    if r["exit_code"] != 0:
        raise SystemExit(f"analysis failed: {r.get('error')}")
    m = r["metrics"]
    print(json.dumps({"td": m["distance_m"], "rmse": m["rmse_m"], "energy": m["energy_soc_pct"],
                      "source": m["energy_source"], "messages": r["summary"]["messages"]}), file=sys.stderr)
    return r["summary"]["messages"]


def child(kind: str, path: str) -> None:
    if kind in ("analyze", "imports"):  # import cost outside the timing, as for the raw readers
        import quadpath.analysis
        import quadpath.analysis.fastdecode  # noqa: F401
    else:
        import lcm  # noqa: F401
        import mcap.reader  # noqa: F401
        import pyulog  # noqa: F401
        import rosbags.highlevel  # noqa: F401
    t0 = time.perf_counter()
    n = {"raw": _raw_read, "stream": _raw_stream, "analyze": _analyze, "imports": lambda p: 0}[kind](path)
    wall = time.perf_counter() - t0
    print(json.dumps({"wall": wall, "rss_mb": _peak_rss_mb(), "messages": n}))


def _peak_rss_mb() -> float:
    """Peak resident set of this process [MB]: VmHWM of /proc/self/status. (ru_maxrss would not do: Linux
    carries the parent's high-water mark across fork + exec.)"""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _run_child(kind: str, path: Path) -> dict:
    r = subprocess.run([sys.executable, __file__, "--child", kind, str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{kind} {path}: {r.stderr}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if kind == "analyze":
        out["result"] = json.loads(r.stderr.strip().splitlines()[-1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", help="write the logs into this folder (kept) instead of a temporary one")
    ap.add_argument("--only", help="only the formats whose name contains this (e.g. ULog)")
    ap.add_argument("--json", help="also write the figures here (benchmarks/perf_table.py reads them)")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "PATH"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        child(*a.child)
        return 0
    tmp = None
    if a.keep:
        d = Path(a.keep)
        d.mkdir(parents=True, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="quadpath-bench-")
        d = Path(tmp.name)
    f = synthetic_flight(a.minutes, a.rate)
    n = len(f["t"])
    print(f"synthetic flight: {a.minutes:g} min at {a.rate:g} Hz = {n} samples x 2 topics "
          f"({2 * n} messages); python {sys.version.split()[0]}, {os.cpu_count()} cores")
    files = {"MCAP (ROS 2 CDR)": (d / "flight.mcap", write_mcap),
             "ROS 2 bag (sqlite3)": (d / "flight_ros2", write_ros2),
             "LCM eventlog": (d / "flight.lcmlog", write_lcm),
             "PX4 ULog": (d / "flight.ulg", write_ulog)}
    if a.only:
        files = {k: v for k, v in files.items() if a.only.lower() in k.lower()}
    for name, (p, writer) in files.items():
        if not p.exists():
            t0 = time.perf_counter()
            writer(f, p)
            size = sum(x.stat().st_size for x in p.iterdir()) if p.is_dir() else p.stat().st_size
            print(f"  wrote {name}: {size / 1e6:.0f} MB in {time.perf_counter() - t0:.1f} s")
    base = _run_child("imports", d)
    print(f"  RSS after importing quadpath + the readers (no work): {base['rss_mb']:.0f} MB "
          "(numpy, quadpath and the readers; pandas is imported lazily, not here)")
    print(f"\n{'format':22} {'raw read [s]':>13} {'analyze [s]':>12} {'ratio':>6} "
          f"{'raw RSS [MB]':>13} {'analyze RSS [MB]':>17}   result")
    worst = 0.0
    figures = {"messages": 2 * n, "minutes": a.minutes, "rate_hz": a.rate, "repeat": a.repeat, "formats": {}}
    for name, (p, _) in files.items():
        raw, ana, stream = [], [], []
        for _ in range(a.repeat):
            raw.append(_run_child("raw", p))
            ana.append(_run_child("analyze", p))
            if p.suffix == ".mcap":
                stream.append(_run_child("stream", p))
        rt = statistics.median(r["wall"] for r in raw)
        at = statistics.median(r["wall"] for r in ana)
        rr = max(r["rss_mb"] for r in raw)
        ar = max(r["rss_mb"] for r in ana)
        res = ana[-1]["result"]
        assert raw[0]["messages"] == res["messages"] == 2 * n, (raw[0]["messages"], res["messages"])
        worst = max(worst, at / rt)
        peer = {"MCAP (ROS 2 CDR)": "mcap make_reader", "ROS 2 bag (sqlite3)": "rosbags AnyReader",
                "LCM eventlog": "lcm EventLog", "PX4 ULog": "pyulog ULog()"}[name]
        figures["formats"][name] = {"analyze_s": at, "raw_s": rt, "peer": peer, "analyze_rss_mb": ar,
                                    "messages_per_s": 2 * n / at}
        print(f"{name:22} {rt:13.2f} {at:12.2f} {at / rt:6.2f} {rr:13.0f} {ar:17.0f}   "
              f"TD {res['td']:.0f} m, RMSE {res['rmse']:.3f} m, energy {res['energy']:.1f} %")
        if stream:
            st = statistics.median(r["wall"] for r in stream)
            worst = max(worst, at / st)
            figures["formats"][name].update(stream_s=st)
            print(f"{'  (mcap StreamReader)':22} {st:13.2f} {at:12.2f} {at / st:6.2f} "
                  f"{max(r['rss_mb'] for r in stream):13.0f}   raw = linear StreamReader, as quadpath reads")
    print(f"\nmedians of {a.repeat} runs each; peak RSS = VmHWM, max over runs (whole child process: "
          "interpreter, numpy, quadpath and the readers included)")
    print(f"target: analyze <= 2x raw read, <= 200 MB peak; worst ratio here {worst:.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
