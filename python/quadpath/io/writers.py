"""The writers: LCM traffic into MCAP (quadpath's LCM-in-MCAP convention) and into LCM eventlogs, and a
flight record into any format through the real writers (mcap, mcap_ros2, rosbags ROS 1 / ROS 2, lcm).

- :class:`McapLcmWriter`: LCM messages into MCAP per the LCM-in-MCAP convention (log-formats.md): message
  encoding ``lcm``, schema encoding ``lcm``, schema name = the LCM type's full name, schema data = the
  ``.lcm`` source text. A type quadpath does not know is kept on a channel without schema (schema id 0)
  whose metadata holds the fingerprint. ``quadpath-record`` writes with it.
- :class:`LcmLogWriter`: an LCM eventlog (the format of ``lcm-logger``) through ``lcm.EventLog``.
Both create their file exclusively: an existing file (or a symlink, even a dangling one) is never
overwritten unless ``overwrite`` is given, and then the name is replaced (a symlink itself, never its target).

:func:`write_log` exports a :class:`FlightRecord` (used by the round-trip tests and the benchmark, and
handy to give a simulated flight to other tools). Formats (:data:`WRITE_FORMATS`):

- ``mcap-ros2``: nav_msgs/Odometry ``/odom`` + sensor_msgs/BatteryState ``/battery`` (+ std_msgs/Float64
  ``/desired_speed``), CDR via ``mcap_ros2.writer``.
- ``mcap-lcm``: quadpath_msgs vehicle_state_t / battery_state_t / velocity_command_t / path_t in MCAP with
  quadpath's LCM-in-MCAP convention (encoding ``lcm``, schema = the .lcm source).
- ``mcap-json``: a JSON channel ``/state`` (needs a user mapping; tests the generic path).
- ``ros1``: rosbags ROS 1 writer, same topics as mcap-ros2. ``ros2-sqlite3`` / ``ros2-mcap``: rosbags
  rosbag2 writer (version 9), same topics. ``lcm``: ``lcm.EventLog`` with the quadpath types.
- ``navdata-ros1``: ardrone_autonomy/Navdata ``/ardrone/navdata`` only (velocities in mm/s, rotZ in
  degrees, altd in mm, batteryPercent), the AR.Drone driver's own message.
All refuse to overwrite an existing path.
"""
from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RecordError  # noqa: F401 (raised here, named here too)
from .files import create_exclusive, replace_exclusive

MESSAGE_ENCODING = "lcm"
SCHEMA_ENCODING = "lcm"
#: MCAP chunk size of the writers [bytes, before compression]: a damaged chunk (a flipped bit fails its
#: CRC, a truncation cuts it) loses only its own messages, and the readers resume at the next one.
MCAP_CHUNK_SIZE = 64 * 1024
#: Longest span of log time one chunk of :class:`McapLcmWriter` covers [s]: at a low data rate 64 KiB
#: would hold many seconds, so a chunk is also closed (and written out) once it spans this long.
MCAP_CHUNK_SECONDS = 0.5


def _utime_ns(data: bytes) -> int | None:
    # Every quadpath type starts with `int64_t utime` right after the fingerprint.
    if len(data) >= 16:
        (utime,) = struct.unpack(">q", data[8:16])
        if utime > 0:
            return utime * 1000
    return None


def _create(path: str, overwrite: bool):
    """The new output file: created exclusively, or with ``overwrite`` (--force) replacing whatever name is
    there, a symlink itself included (its target is never written)."""
    try:
        return replace_exclusive(path) if overwrite else create_exclusive(path)
    except FileExistsError:
        raise RecordError(f"{path!r} exists: refusing to overwrite it (use --force)") from None


class _Writer:
    """A context manager that closes the writer."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:  # pragma: no cover - each writer closes its own file
        raise NotImplementedError


class McapLcmWriter(_Writer):
    """Writes LCM messages into an MCAP file per the LCM-in-MCAP convention. Refuses an existing file
    unless ``overwrite``. Use as a context manager, or call :meth:`close`.

    Chunks hold at most ``chunk_size`` bytes (:data:`MCAP_CHUNK_SIZE`) and ``chunk_seconds`` of log time
    (:data:`MCAP_CHUNK_SECONDS`), each with its message index, and the summary repeats the schemas and
    channels: one damaged chunk, or a recording cut short, loses less than ``chunk_seconds`` of messages
    (plus the chunk being written), and every chunk closed is already on disk."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False, library: str = "quadpath-record",
                 chunk_size: int | None = None, chunk_seconds: float | None = None):
        try:
            from mcap.writer import IndexType, Writer
        except ImportError:
            raise ImportError("writing MCAP needs the mcap package: pip install mcap",
                              name="mcap") from None

        from . import lcm_messages as msgs

        self.path = os.fspath(path)
        self._file = _create(self.path, overwrite)
        self._writer = Writer(self._file, chunk_size=chunk_size or MCAP_CHUNK_SIZE, index_types=IndexType.ALL,
                              repeat_channels=True, repeat_schemas=True)
        span = MCAP_CHUNK_SECONDS if chunk_seconds is None else chunk_seconds
        self._chunk_ns = int(span * 1e9) if span > 0 else None
        self._chunk_t0: int | None = None  # log time of the first message of the chunk being written
        self._writer.start(profile="", library=library)
        self._known = msgs.by_fingerprint()
        self._schemas: dict[bytes, int] = {}
        self._channels: dict[tuple[str, bytes], int] = {}
        self._seq: dict[int, int] = {}
        self.counts: dict[str, int] = {}
        self._msgs = msgs

    def _channel_id(self, channel: str, fingerprint: bytes) -> int:
        key = (channel, fingerprint)
        cid = self._channels.get(key)
        if cid is not None:
            return cid
        cls = self._known.get(fingerprint)
        if cls is not None:
            sid = self._schemas.get(fingerprint)
            if sid is None:
                sid = self._writer.register_schema(name=self._msgs.full_name(cls), encoding=SCHEMA_ENCODING,
                                                   data=self._msgs.type_source(cls).encode())
                self._schemas[fingerprint] = sid
            metadata = {}
        else:
            sid = 0
            metadata = {"lcm_fingerprint": fingerprint.hex()}
        cid = self._writer.register_channel(topic=channel, message_encoding=MESSAGE_ENCODING, schema_id=sid,
                                            metadata=metadata)
        self._channels[key] = cid
        return cid

    def write(self, channel: str, data: bytes, log_time_ns: int) -> None:
        """Adds one LCM message received on `channel` at `log_time_ns` [ns since the epoch]."""
        data = bytes(data)
        fingerprint = data[:8]
        cid = self._channel_id(channel, fingerprint)
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        if self._chunk_ns is not None:
            if self._chunk_t0 is None:
                self._chunk_t0 = log_time_ns
            elif not 0 <= log_time_ns - self._chunk_t0 < self._chunk_ns:
                self._writer.flush()  # closes the chunk (with its index) and writes it out
                self._chunk_t0 = log_time_ns
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, data=data,
                                 publish_time=self._publish_time(fingerprint, data, log_time_ns), sequence=seq)
        self.counts[channel] = self.counts.get(channel, 0) + 1

    def _publish_time(self, fingerprint: bytes, data: bytes, log_time_ns: int) -> int:
        # Only quadpath's own types are known to start with `int64_t utime`; any other type's first bytes
        # mean something else, so its publish time is the receive time.
        if fingerprint in self._known:
            return _utime_ns(data) or log_time_ns
        return log_time_ns

    def close(self) -> None:
        if self._file is not None:
            self._writer.finish()
            self._file.close()
            self._file = None


class LcmLogWriter(_Writer):
    """Writes an LCM eventlog with ``lcm.EventLog`` (what lcm-logger writes), into a file created
    exclusively unless ``overwrite``. Use as a context manager, or call :meth:`close`."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False):
        try:
            import lcm
        except ImportError:
            raise ImportError("writing an LCM log needs the lcm package: pip install lcm",
                              name="lcm") from None

        self.path = os.fspath(path)
        _create(self.path, overwrite).close()  # a new file (never through a symlink); the EventLog writes into it
        try:
            self._log = lcm.EventLog(self.path, "w", overwrite=True)
        except Exception as exc:  # the lcm wheel raises IOError/ValueError with no path in it
            os.remove(self.path)
            raise OSError(f"cannot create LCM log {self.path!r}: {exc}") from None
        self.counts: dict[str, int] = {}

    def write(self, channel: str, data: bytes, log_time_ns: int) -> None:
        """Adds one event received on `channel` at `log_time_ns` [ns since the epoch] (stored in us)."""
        self._log.write_event(log_time_ns // 1000, channel, data)
        self.counts[channel] = self.counts.get(channel, 0) + 1

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


WRITE_FORMATS = ("mcap-ros2", "mcap-lcm", "mcap-json", "ros1", "ros2-sqlite3", "ros2-mcap", "lcm", "navdata-ros1")


@dataclass
class FlightRecord:
    """A flight as arrays: the simulator's own record, written to logs and compared with the analysis."""

    t: np.ndarray              #: time [s] from the start
    position: np.ndarray       #: (N, 3) world [m]
    yaw: np.ndarray            #: (N,) [rad]
    velocity_body: np.ndarray  #: (N, 3) v_ax, v_ay, v_az [m/s]
    yaw_rate: np.ndarray       #: (N,) [rad/s]
    desired_speed: np.ndarray | None = None  #: (N,) V_d [m/s]
    voltage: np.ndarray | None = None        #: (N,) [V]
    current: np.ndarray | None = None        #: (N,) discharge [A]
    soc: np.ndarray | None = None            #: (N,) [%]
    path_points: np.ndarray | None = None    #: (M, 3) reference path [m]
    path_closed: bool = False
    start_ns: int = 1_700_000_000_000_000_000

    def __len__(self) -> int:
        return len(self.t)


def record_from_kinematic(result: dict, path=None, desired_speed=None) -> FlightRecord:
    """A FlightRecord from ``quadpath.simulate_kinematic``'s dict (perfect velocity tracking, eq. (1))."""
    pose = np.asarray(result["pose"])
    cmd = np.asarray(result["command"])
    cmd = np.vstack([cmd, cmd[-1:]])  # the command applied over step i; repeat the last one
    vd = np.asarray(result["desired_speed"])
    vd = np.concatenate([vd, vd[-1:]])
    return FlightRecord(t=np.asarray(result["time"]), position=pose[:, :3].copy(), yaw=pose[:, 3].copy(),
                        velocity_body=cmd[:, :3].copy(), yaw_rate=cmd[:, 3].copy(), desired_speed=vd,
                        path_points=None if path is None else np.asarray(path.points).copy(),
                        path_closed=bool(path.closed) if path is not None else False)


def record_from_simulation(record, path=None) -> FlightRecord:
    """A FlightRecord from the sim's record (``quadpath.simulate(...).record`` DataFrame, or the
    ``simulate_flight`` array with columns ``RECORD_COLUMNS``): dynamics, adaptation stage, power and
    battery models (issue 3)."""
    if hasattr(record, "columns"):
        cols = {c: np.asarray(record[c], dtype=float) for c in record.columns}
    else:
        from .. import _core

        cols = dict(zip(_core.RECORD_COLUMNS, np.asarray(record, dtype=float).T))
    return FlightRecord(
        t=cols["time"].copy(), position=np.column_stack([cols["x"], cols["y"], cols["z"]]),
        yaw=cols["yaw"].copy(), velocity_body=np.column_stack([cols["v_ax"], cols["v_ay"], cols["v_az"]]),
        yaw_rate=cols["w_az"].copy(), desired_speed=cols["desired_speed"].copy(),
        voltage=cols["voltage_v"].copy(), current=cols["current_a"].copy(), soc=cols["soc"] * 100.0,
        path_points=None if path is None else np.asarray(path.points).copy(),
        path_closed=bool(path.closed) if path is not None else False)


def _quat(yaw: float):
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def _check_new(path: Path) -> None:
    if path.exists():
        raise FileExistsError(f"{path} exists: refusing to overwrite")


def write_log(record: FlightRecord, path, fmt: str, navdata_msgdef: str | None = None) -> Path:
    """Writes ``record`` to ``path`` in format ``fmt`` (see module doc); returns the path to analyze."""
    path = Path(path)
    _check_new(path)
    if fmt == "mcap-ros2":
        _write_mcap_ros2(record, path)
    elif fmt == "mcap-lcm":
        _write_mcap_lcm(record, path)
    elif fmt == "mcap-json":
        _write_mcap_json(record, path)
    elif fmt in ("ros1", "navdata-ros1"):
        _write_ros1(record, path, navdata_msgdef if fmt == "navdata-ros1" else None)
    elif fmt in ("ros2-sqlite3", "ros2-mcap"):
        _write_ros2(record, path, fmt.split("-")[1])
    elif fmt == "lcm":
        _write_lcm(record, path)
    else:
        raise ValueError(f"fmt must be one of {WRITE_FORMATS}, got {fmt!r}")
    return path


# ---- ROS message dicts (rosbags typestore classes) ----
def _ros_messages(record: FlightRecord, ts, i: int, ros1: bool):
    """Yields (topic, msgtype, message) for sample i."""
    T = ts.types
    t_ns = record.start_ns + int(round(record.t[i] * 1e9))
    Time = T["builtin_interfaces/msg/Time"]
    stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
    Header = T["std_msgs/msg/Header"]
    hdr = Header(seq=i, stamp=stamp, frame_id="odom") if ros1 else Header(stamp=stamp, frame_id="odom")
    V3, P, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    x, y, z = (float(v) for v in record.position[i])
    qx, qy, qz, qw = _quat(float(record.yaw[i]))
    vb = record.velocity_body[i]
    cov = np.zeros(36)
    odom = T["nav_msgs/msg/Odometry"](
        header=hdr, child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=P(x=x, y=y, z=z), orientation=Q(x=qx, y=qy, z=qz, w=qw)),
            covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=V3(x=float(vb[0]), y=float(vb[1]), z=float(vb[2])),
                                               angular=V3(x=0.0, y=0.0, z=float(record.yaw_rate[i]))),
            covariance=cov))
    yield "/odom", "nav_msgs/msg/Odometry", odom
    if record.voltage is not None:
        kw = dict(header=hdr, voltage=float(record.voltage[i]), current=-float(record.current[i]),
                  charge=math.nan, capacity=math.nan, design_capacity=1.05,
                  percentage=float(record.soc[i]) / 100.0, power_supply_status=2, power_supply_health=1,
                  power_supply_technology=3, present=True, cell_voltage=np.zeros(0, np.float32),
                  location="", serial_number="")
        if "temperature" in [f[0] for f in ts.fielddefs["sensor_msgs/msg/BatteryState"][1]]:
            kw["temperature"] = math.nan
        if not ros1 or "cell_temperature" in [f[0] for f in ts.fielddefs["sensor_msgs/msg/BatteryState"][1]]:
            kw["cell_temperature"] = np.zeros(0, np.float32)
        yield "/battery", "sensor_msgs/msg/BatteryState", T["sensor_msgs/msg/BatteryState"](**kw)
    if record.desired_speed is not None:
        yield "/desired_speed", "std_msgs/msg/Float64", T["std_msgs/msg/Float64"](data=float(record.desired_speed[i]))


def _navdata_message(record: FlightRecord, ts, i: int):
    T = ts.types
    t_ns = record.start_ns + int(round(record.t[i] * 1e9))
    hdr = T["std_msgs/msg/Header"](seq=i, stamp=T["builtin_interfaces/msg/Time"](
        sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000), frame_id="ardrone_base_link")
    vb = record.velocity_body[i] * 1000.0
    e = np.zeros(0, np.uint32)
    return T["ardrone_autonomy/msg/Navdata"](
        header=hdr, batteryPercent=float(record.soc[i]) if record.soc is not None else 100.0, state=3,
        magX=0, magY=0, magZ=0, pressure=0, temp=0, wind_speed=0.0, wind_angle=0.0, wind_comp_angle=0.0,
        rotX=0.0, rotY=0.0, rotZ=math.degrees(float(record.yaw[i])), altd=int(round(record.position[i, 2] * 1000)),
        vx=float(vb[0]), vy=float(vb[1]), vz=float(vb[2]), ax=0.0, ay=0.0, az=1.0,
        motor1=0, motor2=0, motor3=0, motor4=0, tags_count=0, tags_type=e, tags_xc=e, tags_yc=e,
        tags_width=e, tags_height=e, tags_orientation=np.zeros(0, np.float32),
        tags_distance=np.zeros(0, np.float32), tm=float(record.t[i] * 1e6))


def _write_ros1(record: FlightRecord, path: Path, navdata_msgdef: str | None) -> None:
    try:
        from rosbags.rosbag1 import Writer
    except ImportError:
        raise ImportError("writing a ROS 1 bag needs the rosbags package: pip install rosbags",
                          name="rosbags") from None
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    if navdata_msgdef is not None:
        ts.register(get_types_from_msg(navdata_msgdef, "ardrone_autonomy/msg/Navdata"))
    with Writer(path) as w:
        conns = {}
        for i in range(len(record)):
            t_ns = record.start_ns + int(round(record.t[i] * 1e9))
            msgs = ([("/ardrone/navdata", "ardrone_autonomy/msg/Navdata", _navdata_message(record, ts, i))]
                    if navdata_msgdef is not None else _ros_messages(record, ts, i, ros1=True))
            for topic, mtype, msg in msgs:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, mtype, typestore=ts)
                w.write(conns[topic], t_ns, ts.serialize_ros1(msg, mtype))


def _write_ros2(record: FlightRecord, path: Path, storage: str) -> None:
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
    except ImportError:
        raise ImportError("writing a ROS 2 bag needs the rosbags package: pip install rosbags",
                          name="rosbags") from None
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for i in range(len(record)):
            t_ns = record.start_ns + int(round(record.t[i] * 1e9))
            for topic, mtype, msg in _ros_messages(record, ts, i, ros1=False):
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, mtype, typestore=ts)
                w.write(conns[topic], t_ns, ts.serialize_cdr(msg, mtype))


def _write_mcap_ros2(record: FlightRecord, path: Path) -> None:
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        raise ImportError("writing ROS 2 MCAP needs the mcap-ros2-support package: pip install 'quadpath[analysis]'",
                          name="mcap-ros2-support") from None
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    with create_exclusive(path) as f:  # never over a file or through a symlink, even one made since the check
        w = Writer(f, chunk_size=MCAP_CHUNK_SIZE)
        schemas = {}
        for i in range(len(record)):
            t_ns = record.start_ns + int(round(record.t[i] * 1e9))
            for topic, mtype, msg in _ros_messages(record, ts, i, ros1=False):
                if mtype not in schemas:
                    text, _ = ts.generate_msgdef(mtype, ros_version=2)
                    schemas[mtype] = w.register_msgdef(mtype, text)
                w.write_message(topic, schemas[mtype], _to_dict(msg), log_time=t_ns, publish_time=t_ns)
        w.finish()


def _to_dict(msg):
    """rosbags message object -> nested dict for mcap_ros2's encoder."""
    if hasattr(msg, "__dataclass_fields__"):
        return {k: _to_dict(getattr(msg, k)) for k in msg.__dataclass_fields__ if not k.startswith("__")}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    return msg


# ---- LCM ----
def _lcm_classes():
    """quadpath's generated LCM classes by name, and their .lcm sources by name."""
    from . import lcm_messages as msgs

    return ({cls.__name__: cls for cls in msgs.MESSAGE_TYPES},
            {cls.__name__: msgs.type_source(cls) for cls in msgs.MESSAGE_TYPES})


def _at(a, i: int) -> float:
    """a[i], or NaN for a signal the record does not have (the analyzer skips non-finite samples)."""
    return math.nan if a is None else float(a[i])


def _lcm_events(record: FlightRecord, classes):
    """Yields (utime [us], channel, type name, bytes) in time order, on quadpath's default channels (the
    ``@channel`` lines of lcm_types/*.lcm)."""
    from .lcm_messages import CHANNELS
    if record.path_points is not None:
        p = classes["path_t"]()
        pts = np.asarray(record.path_points)
        p.utime = record.start_ns // 1000
        p.num_points = len(pts)
        p.x, p.y, p.z = pts[:, 0].tolist(), pts[:, 1].tolist(), pts[:, 2].tolist()
        p.has_yaw = False
        p.yaw = [0.0] * len(pts)
        p.closed = record.path_closed
        p.name = "reference"
        yield record.start_ns // 1000, CHANNELS["path"], "path_t", p.encode()
    VS, BS, VC = classes["vehicle_state_t"], classes["battery_state_t"], classes["velocity_command_t"]
    for i in range(len(record)):
        ut = (record.start_ns + int(round(record.t[i] * 1e9))) // 1000
        s = VS()
        s.utime = ut
        s.position = [float(v) for v in record.position[i]]
        s.yaw = float(record.yaw[i])
        s.velocity_body = [float(v) for v in record.velocity_body[i]]
        s.yaw_rate = float(record.yaw_rate[i])
        s.attitude = [0.0, 0.0, float(record.yaw[i])]
        s.source = "sim"
        yield ut, CHANNELS["state"], "vehicle_state_t", s.encode()
        if record.current is not None or record.voltage is not None:
            b = BS()
            b.utime = ut
            b.voltage, b.current, b.soc = (_at(record.voltage, i), _at(record.current, i), _at(record.soc, i))
            b.power = b.voltage * b.current
            b.energy_wh = b.charge_mah = 0.0
            yield ut, CHANNELS["battery"], "battery_state_t", b.encode()
        if record.desired_speed is not None:
            c = VC()
            c.utime = c.state_utime = ut
            c.velocity_body = [float(v) for v in record.velocity_body[i]] + [float(record.yaw_rate[i])]
            c.desired_speed = float(record.desired_speed[i])
            c.error = [0.0] * 4
            c.reference = [0.0] * 4
            c.progress = 0.0
            c.index = 0
            c.status = 0
            yield ut, CHANNELS["command"], "velocity_command_t", c.encode()


def _write_lcm(record: FlightRecord, path: Path) -> None:
    classes, _ = _lcm_classes()
    with LcmLogWriter(path) as w:
        for ut, channel, _, data in _lcm_events(record, classes):
            w.write(channel, data, ut * 1000)


def _write_mcap_lcm(record: FlightRecord, path: Path) -> None:
    classes, _ = _lcm_classes()
    with McapLcmWriter(path, library="quadpath", chunk_size=MCAP_CHUNK_SIZE) as w:
        for ut, channel, _, data in _lcm_events(record, classes):
            w.write(channel, data, ut * 1000)


def _write_mcap_json(record: FlightRecord, path: Path) -> None:
    try:
        from mcap.writer import Writer
    except ImportError:
        raise ImportError("writing MCAP needs the mcap package: pip install mcap",
                          name="mcap") from None

    with create_exclusive(path) as f:  # never over a file or through a symlink, even one made since the check
        w = Writer(f, chunk_size=MCAP_CHUNK_SIZE)
        w.start(profile="", library="quadpath")
        sid = w.register_schema(name="state", encoding="jsonschema", data=b'{"type": "object"}')
        ch = w.register_channel(topic="/state", message_encoding="json", schema_id=sid)
        for i in range(len(record)):
            t_ns = record.start_ns + int(round(record.t[i] * 1e9))
            d = {"pos": [float(v) for v in record.position[i]], "heading_deg": math.degrees(float(record.yaw[i])),
                 "vel": {"fwd_mm_s": float(record.velocity_body[i, 0] * 1000),
                         "left_mm_s": float(record.velocity_body[i, 1] * 1000)}}
            w.add_message(ch, log_time=t_ns, data=json.dumps(d).encode(), publish_time=t_ns)
        w.finish()


