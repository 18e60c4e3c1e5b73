"""Signals: recognised message types mapped to quadpath's canonical signals, in SI units.

Canonical signals (unit; frame):
  x, y, z [m] logged position (world) · yaw [rad] · vx, vy [m/s] body (yaw) frame velocity ·
  vz [m/s] vertical velocity · yaw_rate [rad/s] · altitude [m] · voltage [V] · current [A]
  (discharge, positive out of the pack) · soc [%] · power [W] · energy_wh [Wh] · charge_mah [mAh] ·
  desired_speed [m/s] (V_d) · flying [0/1] · cmd_vx, cmd_vy, cmd_vz, cmd_yaw_rate (commands, not used
  for reconstruction) · mode [1] (the autopilot's flight mode number) · ref_x, ref_y, ref_z [m] (position
  setpoints: a reference path when none is given).

Anything else is mapped by the user (:func:`parse_mapping`, :func:`load_mapping_file`):
``SIGNAL=TOPIC:FIELD[@UNIT][*SCALE]`` e.g. ``vx=/navdata:vx@mm/s`` or ``yaw=/pose:theta@deg``.
"""
from __future__ import annotations

import json
import math
import re
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import MappingError

SIGNAL_UNITS = {
    "x": "m", "y": "m", "z": "m", "yaw": "rad", "vx": "m/s", "vy": "m/s", "vz": "m/s",
    "yaw_rate": "rad/s", "altitude": "m", "voltage": "V", "current": "A", "soc": "%",
    "power": "W", "energy_wh": "Wh", "charge_mah": "mAh", "desired_speed": "m/s", "flying": "1",
    "cmd_vx": "m/s", "cmd_vy": "m/s", "cmd_vz": "m/s", "cmd_yaw_rate": "rad/s",
    "mode": "1", "ref_x": "m", "ref_y": "m", "ref_z": "m",
}

#: unit name -> (dimension, factor to SI)
UNITS = {
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3), "cm/s": ("m/s", 1e-2), "km/h": ("m/s", 1 / 3.6),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180), "rad/s": ("rad/s", 1.0),
    "deg/s": ("rad/s", math.pi / 180), "m": ("m", 1.0), "cm": ("m", 1e-2), "mm": ("m", 1e-3),
    "V": ("V", 1.0), "mV": ("V", 1e-3), "A": ("A", 1.0), "mA": ("A", 1e-3), "%": ("%", 1.0),
    "fraction": ("%", 100.0), "W": ("W", 1.0), "mW": ("W", 1e-3), "Wh": ("Wh", 1.0),
    "mAh": ("mAh", 1.0), "Ah": ("mAh", 1000.0), "1": ("1", 1.0),
}

FLYING_NAVDATA_STATES = (3, 4, 6, 7, 8, 9)  # flying, hovering, taking off, goto, landing, looping


def yaw_from_quaternion(q) -> float:
    """Yaw (rotation about z, REP-103) of a quaternion with fields x, y, z, w [rad]."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


#: A recognised field: (signal, op, field path, factor). Ops: "val" = factor * field; "quat" = yaw of the
#: quaternion at the path (fields x, y, z, w); "imu_quat" = the same, NaN when orientation_covariance[0]
#: is -1 (REP-145: no orientation); "flying" = 1 when the AR.Drone state is a flying one.
FieldSpec = tuple

_DEG = math.pi / 180.0

#: normalised type name (pkg/Type or lcm package.type) -> [FieldSpec]
KNOWN_SPECS: dict[str, list[FieldSpec]] = {
    "quadpath_msgs.vehicle_state_t": [
        ("x", "val", "position[0]", 1.0), ("y", "val", "position[1]", 1.0), ("z", "val", "position[2]", 1.0),
        ("yaw", "val", "yaw", 1.0), ("vx", "val", "velocity_body[0]", 1.0),
        ("vy", "val", "velocity_body[1]", 1.0), ("vz", "val", "velocity_body[2]", 1.0)],
    # power, energy_wh and charge_mah are logged too, but the analysis recomputes them from the current
    # (map them with --signal to collect them anyway)
    "quadpath_msgs.battery_state_t": [
        ("voltage", "val", "voltage", 1.0), ("current", "val", "current", 1.0), ("soc", "val", "soc", 1.0)],
    "quadpath_msgs.velocity_command_t": [
        ("desired_speed", "val", "desired_speed", 1.0), ("cmd_vx", "val", "velocity_body[0]", 1.0),
        ("cmd_vy", "val", "velocity_body[1]", 1.0), ("cmd_vz", "val", "velocity_body[2]", 1.0),
        ("cmd_yaw_rate", "val", "velocity_body[3]", 1.0)],
    "ardrone_autonomy/Navdata": [  # units: log-formats.md (mm/s, degrees, altd in mm)
        ("vx", "val", "vx", 1e-3), ("vy", "val", "vy", 1e-3), ("vz", "val", "vz", 1e-3),
        ("yaw", "val", "rotZ", _DEG), ("altitude", "val", "altd", 1e-3),
        ("soc", "val", "batteryPercent", 1.0), ("flying", "flying", "state", 1.0)],
    "nav_msgs/Odometry": [
        ("x", "val", "pose.pose.position.x", 1.0), ("y", "val", "pose.pose.position.y", 1.0),
        ("z", "val", "pose.pose.position.z", 1.0), ("yaw", "quat", "pose.pose.orientation", 1.0),
        ("vx", "val", "twist.twist.linear.x", 1.0), ("vy", "val", "twist.twist.linear.y", 1.0),
        ("vz", "val", "twist.twist.linear.z", 1.0)],
    "geometry_msgs/PoseStamped": [
        ("x", "val", "pose.position.x", 1.0), ("y", "val", "pose.position.y", 1.0),
        ("z", "val", "pose.position.z", 1.0), ("yaw", "quat", "pose.orientation", 1.0)],
    "geometry_msgs/TwistStamped": [
        ("vx", "val", "twist.linear.x", 1.0), ("vy", "val", "twist.linear.y", 1.0),
        ("vz", "val", "twist.linear.z", 1.0), ("yaw_rate", "val", "twist.angular.z", 1.0)],
    "geometry_msgs/Twist": [
        ("vx", "val", "linear.x", 1.0), ("vy", "val", "linear.y", 1.0), ("vz", "val", "linear.z", 1.0),
        ("yaw_rate", "val", "angular.z", 1.0)],
    "sensor_msgs/Imu": [("yaw", "imu_quat", "orientation", 1.0), ("yaw_rate", "val", "angular_velocity.z", 1.0)],
    # sensor_msgs/BatteryState: current is negative while discharging; percentage is 0-1
    "sensor_msgs/BatteryState": [
        ("voltage", "val", "voltage", 1.0), ("current", "val", "current", -1.0),
        ("soc", "val", "percentage", 100.0)],
}


def _parse_field(path: str):
    steps = []
    for part in path.split("."):
        m = re.fullmatch(r"(\w+)((?:\[-?\d+\])*)", part)
        if not m:
            raise MappingError(f"bad field path {path!r}: expected e.g. twist.linear.x or position[0]")
        steps.append(("a", m.group(1)))
        steps += [("i", int(i)) for i in re.findall(r"\[(-?\d+)\]", m.group(2))]
    return steps


def _spec_getter(op: str, path: str, factor: float) -> Getter:
    get = _path_getter(path)
    if op == "val":
        if factor == 1.0:
            return lambda m: float(get(m))
        return lambda m: float(get(m)) * factor
    if op == "quat":
        return lambda m: yaw_from_quaternion(get(m))
    if op == "imu_quat":
        cov = _path_getter(path + "_covariance")
        return lambda m: math.nan if cov(m)[0] == -1.0 else yaw_from_quaternion(get(m))
    if op == "flying":
        return lambda m: 1.0 if int(get(m)) in FLYING_NAVDATA_STATES else 0.0
    raise ValueError(f"unknown field op {op!r}")


def _path_getter(path: str):
    steps = _parse_field(path)

    def get(v):
        for kind, key in steps:
            v = v[key] if kind == "i" or isinstance(v, dict) else getattr(v, key)
        return v
    return get


Getter = Callable[[object], float]

#: normalised type name -> [(signal, getter)] (per-message decoding)
KNOWN_TYPES: dict[str, list[tuple[str, Getter]]] = {
    t: [(sig, _spec_getter(op, path, f)) for sig, op, path, f in specs] for t, specs in KNOWN_SPECS.items()}


#: Where a recognised type carries its own stamp: normalised type -> (kind, field path). "utime": an int64
#: [us] (quadpath's LCM types); "ros": a header stamp (sec, nanosec; ROS 1 and 2 alike, as rosbags names
#: them). Samples are timed by it, the log (receive) time only where a type has none (see SignalGroup).
STAMP_SPECS: dict[str, tuple[str, str]] = {
    "quadpath_msgs.vehicle_state_t": ("utime", "utime"),
    "quadpath_msgs.battery_state_t": ("utime", "utime"),
    "quadpath_msgs.velocity_command_t": ("utime", "utime"),
    "ardrone_autonomy/Navdata": ("ros", "header.stamp"),
    "nav_msgs/Odometry": ("ros", "header.stamp"),
    "geometry_msgs/PoseStamped": ("ros", "header.stamp"),
    "geometry_msgs/TwistStamped": ("ros", "header.stamp"),
    "sensor_msgs/Imu": ("ros", "header.stamp"),
    "sensor_msgs/BatteryState": ("ros", "header.stamp"),
}


#: The ROS transform message (/tf, /tf_static): a list of transforms between frames.
TF_TYPE = "tf2_msgs/TFMessage"
_MALFORMED = object()  # a message select() failed on: the getters fail on it and count it


def parse_tf_frame(text: str) -> tuple[str, str | None]:
    """``CHILD[:PARENT]`` (``base_link:odom``) -> (child, parent or None)."""
    child, _, parent = text.partition(":")
    child, parent = child.strip().lstrip("/"), parent.strip().lstrip("/")
    if not child:
        raise ValueError(f"--tf {text!r}: give the child frame, e.g. --tf base_link:odom")
    return child, (parent or None)


def tf_mapping(child: str, parent: str | None = None):
    """(mapping, select) for tf2_msgs/TFMessage: select picks the transform whose child_frame_id is ``child`` (and
    header.frame_id ``parent`` where given; frame names compared without a leading '/'); the mapping reads the
    position and yaw of that TransformStamped (a ROS frame: REP-103 already)."""

    def select(msg):
        for tr in msg.transforms:
            if str(tr.child_frame_id).lstrip("/") != child:
                continue
            if parent is not None and str(tr.header.frame_id).lstrip("/") != parent:
                continue
            return tr
        return None

    mapping = [("x", lambda m: float(m.transform.translation.x)),
               ("y", lambda m: float(m.transform.translation.y)),
               ("z", lambda m: float(m.transform.translation.z)),
               ("yaw", lambda m: yaw_from_quaternion(m.transform.rotation))]
    return mapping, select


def stamp_getter(type_name: str) -> Callable[[object], int] | None:
    """fn(message) -> its own stamp [ns], for a type with one (None otherwise)."""
    spec = STAMP_SPECS.get(normalize_type(type_name))
    if spec is None:
        return None
    kind, path = spec
    get = _path_getter(path)
    if kind == "utime":
        return lambda m: int(get(m)) * 1000
    return lambda m: (lambda st: int(st.sec) * 1_000_000_000 + int(st.nanosec))(get(m))


def stamp_label(type_name: str) -> str:
    spec = STAMP_SPECS.get(normalize_type(type_name))
    if spec is None:
        return ""
    return "message stamps (utime)" if spec[0] == "utime" else "message stamps (header.stamp)"


#: CSV column names (lower case, after dropping a "_estimate"/"_est"/"_m" suffix and a "stateestimate."
#: or "position_"/"pos_" prefix) -> signal; the Crazyflie flights' x_estimate, y_estimate, z_estimate and
#: battery_voltage map to x, y, z, voltage.
CSV_ALIASES = {
    "x": "x", "y": "y", "z": "z", "vx": "vx", "vy": "vy", "vz": "vz", "yaw": "yaw", "yaw_rate": "yaw_rate",
    "altitude": "altitude", "voltage": "voltage", "battery_voltage": "voltage", "vbat": "voltage",
    "current": "current", "battery_current": "current", "soc": "soc", "battery_percent": "soc",
}


def csv_mapping(columns: list[str]) -> list[tuple[str, Getter]]:
    """The automatic mapping of a CSV's columns (SI units assumed; map others with --signal)."""
    out, seen = [], set()
    for c in columns:
        k = c.strip().lower()
        for pre in ("stateestimate.", "position_", "pos_", "pm."):
            if k.startswith(pre):
                k = k[len(pre):]
        for suf in ("_estimate", "_est", "_m"):
            if k.endswith(suf):
                k = k[: -len(suf)]
        sig = CSV_ALIASES.get(k)
        if sig and sig not in seen:
            seen.add(sig)
            out.append((sig, (lambda col: lambda m: float(m[col]))(c)))
    return out


#: Types that carry a reference path rather than a time series.
PATH_TYPES = ("quadpath_msgs.path_t", "nav_msgs/Path")

_COMMAND_TOPIC = re.compile(r"cmd|command|setpoint", re.IGNORECASE)


def normalize_type(name: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type``; LCM names stay ``package.type``."""
    parts = name.split("/")
    if len(parts) == 3 and parts[1] in ("msg", "srv", "action"):
        return f"{parts[0]}/{parts[2]}"
    return name


def column_specs(type_name: str) -> list | None:
    """The (signal, fn) mappings of a record format's type (ULog, DataFlash, CSV; :mod:`.autopilot`), or None."""
    from .autopilot import COLUMN_SPECS

    return COLUMN_SPECS.get(normalize_type(type_name))


def _column_getter(sig: str, fn) -> Getter:
    from .autopilot import OPTIONAL

    if sig in OPTIONAL:  # a field some versions of the format lack: NaN, not a failed message
        def get(m):
            try:
                return float(fn(m))
            except KeyError:
                return math.nan
        return get
    return lambda m: float(fn(m))


def known_specs(type_name: str, topic: str) -> list[FieldSpec] | None:
    """The FieldSpecs of a recognised type on a topic (None when not recognised)."""
    t = normalize_type(type_name)
    specs = KNOWN_SPECS.get(t)
    if specs is None:
        return None
    if t in ("geometry_msgs/Twist", "geometry_msgs/TwistStamped") and _COMMAND_TOPIC.search(topic):
        return [("cmd_" + sig, op, path, f) for sig, op, path, f in specs]
    return specs


def known_mapping(type_name: str, topic: str) -> list[tuple[str, Getter]] | None:
    """The automatic mapping for a message type on a topic (None when the type is not recognised)."""
    t = normalize_type(type_name)
    m = KNOWN_TYPES.get(t)
    if m is None:
        cols = column_specs(t)
        return [(sig, _column_getter(sig, fn)) for sig, fn in cols] if cols else None
    if t in ("geometry_msgs/Twist", "geometry_msgs/TwistStamped") and _COMMAND_TOPIC.search(topic):
        return [("cmd_" + s, g) for s, g in m]  # a velocity command, not a measurement
    return m


# ---------------------------------------------------------------------------------------------
@dataclass
class MappingSpec:
    """One user mapping: signal <- scale * unit_factor * TOPIC.FIELD + offset."""

    signal: str
    topic: str
    field: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    constant: float | None = None  #: ``SIGNAL=NUMBER``: the signal is this value throughout (topic unused)

    @property
    def factor(self) -> float:
        return self.scale * (UNITS[self.unit][1] if self.unit else 1.0)

    def getter(self) -> Getter:
        steps = _parse_field(self.field)
        f, off = self.factor, self.offset

        def get(msg):
            v = msg
            for kind, key in steps:
                v = v[key] if kind == "i" or isinstance(v, dict) else getattr(v, key)
            return float(v) * f + off
        return get


_SPEC = re.compile(r"^(?P<sig>\w+)=(?P<topic>[^:]+):(?P<field>[\w.\[\]-]+)"
                   r"(?:@(?P<unit>[\w/%]+))?(?:\*(?P<scale>[-+0-9.eE]+))?$")


_CONSTANT = re.compile(r"^(?P<sig>\w+)=(?P<value>[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)(?:@(?P<unit>[\w/%]+))?$")

#: The mapping syntax, as --help and docs/analysis.md state it.
MAPPING_SYNTAX = ("SIGNAL=TOPIC:FIELD[@UNIT][*SCALE] (e.g. vx=/navdata:vx@mm/s, x=csv:x_estimate, "
                  "current=battery_status[1]:current_a) or SIGNAL=NUMBER[@UNIT] for a constant (vy=0)")


def parse_mapping(text: str, where: str | None = None) -> MappingSpec:
    """Parses ``SIGNAL=TOPIC:FIELD[@UNIT][*SCALE]`` or ``SIGNAL=NUMBER[@UNIT]`` (a constant signal);
    raises MappingError naming the problem."""
    where = where or f"--signal {text!r}"
    c = _CONSTANT.match(text.strip())
    if c:
        spec = MappingSpec(c["sig"], "", "", c["unit"], constant=float(c["value"]))
        return validate_spec(spec, where)
    m = _SPEC.match(text.strip())
    if not m:
        raise MappingError(f"{where}: expected {MAPPING_SYNTAX}")
    spec = MappingSpec(m["sig"], m["topic"], m["field"], m["unit"], float(m["scale"]) if m["scale"] else 1.0)
    return validate_spec(spec, where)


def validate_spec(spec: MappingSpec, where: str) -> MappingSpec:
    if spec.signal not in SIGNAL_UNITS:
        raise MappingError(f"{where}: unknown signal {spec.signal!r}; known: {', '.join(SIGNAL_UNITS)}")
    if spec.unit is not None:
        if spec.unit not in UNITS:
            raise MappingError(f"{where}: unknown unit {spec.unit!r}; known: {', '.join(UNITS)}")
        dim = UNITS[spec.unit][0]
        if dim != SIGNAL_UNITS[spec.signal]:
            raise MappingError(f"{where}: unit {spec.unit!r} is {dim}, signal {spec.signal!r} needs "
                               f"{SIGNAL_UNITS[spec.signal]}")
    if not math.isfinite(spec.scale) or not math.isfinite(spec.offset):
        raise MappingError(f"{where}: scale and offset must be finite numbers")
    if spec.constant is not None:
        if not math.isfinite(spec.constant):
            raise MappingError(f"{where}: a constant must be a finite number")
        spec.constant *= spec.factor
        spec.unit, spec.scale = None, 1.0
        return spec
    _parse_field(spec.field)
    return spec


def load_mapping_file(path: str | Path) -> list[MappingSpec]:
    """A JSON or TOML file: ``{"signals": {"vx": {"topic": ..., "field": ..., "unit": ..., "scale": ...}}}``."""
    from ..errors import LimitExceeded, UnreadableLogError
    from ..io.files import read_limited
    from ..io.limits import DEFAULT_LIMITS

    p = Path(path)
    try:  # a regular file only (a FIFO would hang the tool), of bounded size
        text = read_limited(p, DEFAULT_LIMITS.schema_bytes, "mapping file").decode("utf-8", "replace")
    except (UnreadableLogError, LimitExceeded) as e:
        msg = str(e).replace(f"{p}: ", "", 1)
        raise MappingError(f"--mapping {p}: cannot read: {msg}") from None
    if p.suffix.lower() not in (".json", ".toml"):  # the --signal strings, one per line, '#' comments
        out = []
        for k, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if line:
                out.append(parse_mapping(line, f"--mapping {p}, line {k} ({line!r})"))
        if not out:
            raise MappingError(f"--mapping {p}: no mapping in it (one {MAPPING_SYNTAX} per line)")
        return out
    try:
        if p.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except Exception as e:
        raise MappingError(f"--mapping {p}: not valid {p.suffix.lstrip('.') or 'JSON'}: {e}") from e
    sigs = data.get("signals") if isinstance(data, dict) else None
    if not isinstance(sigs, dict) or not sigs:
        raise MappingError(f"--mapping {p}: needs a 'signals' table, e.g. "
                           '{"signals": {"vx": {"topic": "/odom", "field": "twist.linear.x"}}}')
    out = []
    for sig, d in sigs.items():
        where = f"--mapping {p}: signals.{sig}"
        if isinstance(d, (str, int, float)) and not isinstance(d, bool):  # the --signal string after "SIG="
            out.append(parse_mapping(f"{sig}={d}", where))
            continue
        if not isinstance(d, dict) or "topic" not in d or "field" not in d:
            raise MappingError(f"{where}: needs 'topic' and 'field'")
        unknown = set(d) - {"topic", "field", "unit", "scale", "offset"}
        if unknown:
            raise MappingError(f"{where}: unknown keys {sorted(unknown)}")
        try:
            spec = MappingSpec(sig, str(d["topic"]), str(d["field"]), d.get("unit"),
                               float(d.get("scale", 1.0)), float(d.get("offset", 0.0)))
        except (TypeError, ValueError) as e:
            raise MappingError(f"{where}: scale/offset must be numbers ({e})") from e
        out.append(validate_spec(spec, where))
    return out


# ---------------------------------------------------------------------------------------------
@dataclass
class SignalGroup:
    """Samples of several signals from one channel, on that channel's log times."""

    topic: str
    type_name: str
    names: list[str]
    getters: list[Getter]
    user: bool = False
    t_ns: array = field(default_factory=lambda: array("q"))
    cols: list[array] = field(default_factory=list)
    errors: int = 0
    first_error: str = ""
    outliers: int = 0  #: samples dropped for an implausible timestamp
    rejected: dict = field(default_factory=dict)  #: signal -> samples outside PHYSICAL_RANGES (set to NaN)
    stamp: Callable | None = None  #: fn(message) -> its own stamp [ns] (None: the type has none)
    stamp_kind: str = ""  #: what the stamps are ("message stamps (utime)"); the reader's time when ""
    reader_time: str = "log time"  #: what the reader's time is (the format's own stamp for ULog, DataFlash)
    stamps: array = field(default_factory=lambda: array("q"))
    time_source: str = ""  #: what timed the samples, said in the output (set by arrays())
    _time_label: str = ""  #: what timed the samples, once the stamps were chosen
    _stamp_offset: int = 0  #: the stamps' clock offset from the log's, once chosen [ns]
    reordered: int = 0  #: samples whose time went backwards in file order (sorted)
    duplicates: int = 0  #: samples with the time of the sample before them (dropped)
    select: Callable | None = None  #: fn(message) -> the part the getters read, None to skip it (/tf frames)
    unselected: int = 0  #: messages with no selected part (a /tf message without the chosen frame)

    def __post_init__(self):
        self.cols = [array("d") for _ in self.names]

    def add(self, t_ns: int, msg) -> None:
        if self.select is not None:  # a part of the message (the chosen /tf transform), or none of this one
            try:
                msg = self.select(msg)
            except Exception:  # noqa: BLE001 - a malformed message: counted below like any other
                msg = _MALFORMED
            if msg is None:
                self.unselected += 1
                return
        if not -(1 << 63) <= t_ns < (1 << 63):
            self.errors += 1
            self.first_error = self.first_error or f"timestamp {t_ns} out of range"
            return
        try:
            vals = [g(msg) for g in self.getters]
            st = self.stamp(msg) if self.stamp is not None else None
            if st is not None and not -(1 << 63) <= st < (1 << 63):
                st = 0  # a corrupt stamp: unset, the log time stands in
        except Exception as e:  # a field missing in this message: count it, keep going
            self.errors += 1
            if not self.first_error:
                self.first_error = f"{type(e).__name__}: {e}"
            return
        self.t_ns.append(t_ns)
        if st is not None:
            self.stamps.append(st)
        for c, v in zip(self.cols, vals):
            c.append(v)

    def add_columns(self, t_ns: np.ndarray, columns: dict[str, np.ndarray], stamps: np.ndarray | None = None) -> None:
        """Batch form of :meth:`add` (the vectorised decoders)."""
        self.t_ns.frombytes(memoryview(np.ascontiguousarray(t_ns, dtype=np.int64)).cast("B"))
        if stamps is not None:
            self.stamps.frombytes(memoryview(np.ascontiguousarray(stamps, dtype=np.int64)).cast("B"))
        for name, c in zip(self.names, self.cols):
            c.frombytes(memoryview(np.ascontiguousarray(columns[name], dtype=np.float64)).cast("B"))

    def _times(self, t: np.ndarray) -> np.ndarray:
        """The samples' times: their own stamps where the type has them (and they are set), else ``t``
        (the reader's time). Stamps on another clock than the log (an offset over CLOCK_OFFSET_NS) are
        moved onto it by their median offset, their intervals unchanged, so channels stay comparable.
        Once the stamps are chosen they replace the log times in the group (one array kept, not two)."""
        if self.stamp is None:  # no stamps, or chosen before (t_ns holds them then)
            self.time_source = self._time_label or self.reader_time
            return t - self._stamp_offset if self._stamp_offset else t
        self.time_source = self.reader_time
        if len(self.stamps) != len(t) or not len(t):
            return t
        st = np.frombuffer(self.stamps, dtype=np.int64)
        k = max(1, len(st) // CLOCK_SAMPLES)  # judged on an even subsample: no full-length temporaries
        sub, tsub = st[::k], t[::k]
        unset = sub <= 0
        if np.count_nonzero(unset) > UNSET_STAMP_FRACTION * len(sub):
            self.time_source = f"{self.reader_time} ({self.stamp_kind.replace('message ', '')} unset: 0)"
            return t
        offset = int(np.median(sub[~unset] - tsub[~unset]))
        if abs(offset) > CLOCK_OFFSET_NS:
            self.time_source = (f"{self.stamp_kind}, on another clock than the log: moved by their median "
                                f"offset {offset * 1e-9:+.3f} s")
            self._stamp_offset = offset
            st = st - offset
        else:
            self.time_source = self.stamp_kind
        self._time_label = self.time_source
        self.t_ns, self.stamps, self.stamp = self.stamps, array("q"), None  # the log times are freed
        return st

    def __len__(self) -> int:
        return len(self.t_ns)

    def release(self, *names: str) -> None:
        """Drops the columns of ``names`` once the flight holds copies of them (long logs: memory)."""
        cached = getattr(self, "_arrays", None)
        for n in names:
            if n in self.names:
                i = self.names.index(n)
                del self.names[i]
                for lst in (self.cols, self.getters):  # aligned with names (a constant has neither)
                    if i < len(lst):
                        del lst[i]
            if cached is not None:
                cached[1][1].pop(n, None)

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(time [ns], {signal: values}): timed by the messages' own stamps where the type has them (else the
        reader's time), sorted (samples out of order counted in ``reordered``), one sample per time (repeats
        counted in ``duplicates`` and dropped), implausible timestamps dropped. Computed once, after the
        log has been read."""
        cached = getattr(self, "_arrays", None)
        if cached is not None and cached[0] == len(self.t_ns):
            return cached[1]
        res = self._compute_arrays()
        self._arrays = (len(self.t_ns), res)
        return res

    def _compute_arrays(self):
        t = np.frombuffer(self.t_ns, dtype=np.int64) if len(self.t_ns) else np.zeros(0, np.int64)
        t = self._times(t)
        cols = {n: (np.frombuffer(c, dtype=np.float64) if len(c) else np.zeros(0)) for n, c in zip(self.names, self.cols)}
        if len(t) > 1 and np.any(np.diff(t) < 0):
            self.reordered = int(np.count_nonzero(np.diff(t) < 0))
            order = np.argsort(t, kind="stable")
            t = t[order]
            cols = {n: v[order] for n, v in cols.items()}
        if len(t) > 1:
            dup = np.concatenate([[False], np.diff(t) == 0])
            self.duplicates = int(np.count_nonzero(dup))
            if self.duplicates:  # one time, one sample: a repeated stamp is a re-sent message
                t = t[~dup]
                cols = {n: v[~dup] for n, v in cols.items()}
        keep = plausible_times(t)
        if keep is not None:
            self.outliers = int(len(t) - np.count_nonzero(keep))
            t = t[keep]
            cols = {n: v[keep] for n, v in cols.items()}
        self.rejected = {}
        for n, v in cols.items():
            rng = PHYSICAL_RANGES.get(n)
            if rng is None or not len(v):
                continue
            with np.errstate(invalid="ignore"):
                bad = (v < rng[0]) | (v > rng[1])
            k = int(np.count_nonzero(bad))
            if k:
                v = cols[n] = v.copy()
                v[bad] = np.nan  # a missing sample: the energy and the metrics skip it
                self.rejected[n] = k
        return t, cols


#: Stamps farther than this from the log time (median) are on another clock [ns].
CLOCK_OFFSET_NS = 1_000_000_000
#: Samples a channel's stamps are judged on (evenly spread).
CLOCK_SAMPLES = 10_000
#: More unset stamps (0) than this fraction of a channel's: the channel is timed by the log.
UNSET_STAMP_FRACTION = 0.5

#: A gap between consecutive (sorted) timestamps of one channel longer than this splits it into segments [ns].
TIME_OUTLIER_MARGIN_NS = 600 * 10**9
#: A segment with fewer than this fraction of the channel's samples (and not the largest) is corrupt time.
MIN_SEGMENT_FRACTION = 0.1

#: Values no multirotor log holds (SI units): samples outside are rejected (NaN) with a counted warning.
#: Wide on purpose: they catch corrupt numbers (a voltage of 1e30), not unusual flights.
PHYSICAL_RANGES = {
    "voltage": (0.0, 1000.0), "current": (-1000.0, 1000.0), "soc": (-5.0, 105.0), "power": (-1e6, 1e6),
    "energy_wh": (-1e6, 1e6), "charge_mah": (-1e8, 1e8),
    "x": (-1e7, 1e7), "y": (-1e7, 1e7), "z": (-1e5, 1e5), "altitude": (-1e4, 1e5),
    "vx": (-500.0, 500.0), "vy": (-500.0, 500.0), "vz": (-500.0, 500.0), "yaw": (-1e4, 1e4),
    "yaw_rate": (-1e3, 1e3), "desired_speed": (-500.0, 500.0),
    "cmd_vx": (-500.0, 500.0), "cmd_vy": (-500.0, 500.0), "cmd_vz": (-500.0, 500.0), "cmd_yaw_rate": (-1e3, 1e3),
}


#: The longest span one log's consistent clock may cover [ns] (a day: no multirotor flight is longer; a clock
#: that jumps further, e.g. GPS time set mid-log, leaves the rest of the log in another epoch).
MAX_CLOCK_SPAN_NS = 86400 * 10**9


def plausible_times(t: np.ndarray) -> np.ndarray | None:
    """Mask of the plausible timestamps of a channel (``t`` sorted); None when all are plausible.

    The sorted times are split into segments at gaps longer than :data:`TIME_OUTLIER_MARGIN_NS`. The largest
    segment (the earliest of equal ones) is kept, and so is any other holding at least
    :data:`MIN_SEGMENT_FRACTION` of the samples (a recording paused and resumed), as long as everything kept
    spans at most :data:`MAX_CLOCK_SPAN_NS`: a clock jump of years (GPS time set mid-log, a reset) splits the log,
    and only its largest consistent part is analysed. Corrupt stamps (flipped bytes put them years away) make
    small segments, however many of them there are, as long as together they are fewer than the largest."""
    if len(t) < 3:
        return None
    cut = np.flatnonzero(np.diff(t) > TIME_OUTLIER_MARGIN_NS) + 1
    if not len(cut):
        return None
    bounds = np.concatenate([[0], cut, [len(t)]])
    sizes = np.diff(bounds)
    big = int(np.argmax(sizes))  # the first of the largest
    keep_seg = np.zeros(len(sizes), dtype=bool)
    keep_seg[big] = True
    lo, hi = int(t[bounds[big]]), int(t[bounds[big + 1] - 1])
    # grow outwards from the largest segment, nearest first, while the span stays one clock's
    for k in sorted((k for k in range(len(sizes)) if k != big), key=lambda k: abs(k - big)):
        if sizes[k] < MIN_SEGMENT_FRACTION * len(t):
            continue
        a, b = int(t[bounds[k]]), int(t[bounds[k + 1] - 1])
        if max(hi, b) - min(lo, a) <= MAX_CLOCK_SPAN_NS:
            keep_seg[k] = True
            lo, hi = min(lo, a), max(hi, b)
    keep = np.repeat(keep_seg, sizes)
    return None if keep.all() else keep


@dataclass
class ReferencePathMsg:
    """The last reference path seen in the log."""

    topic: str
    points: np.ndarray  # (N, 3) [m]
    closed: bool = False
    name: str = ""


def path_from_message(type_name: str, msg) -> ReferencePathMsg | None:
    t = normalize_type(type_name)
    if t == "quadpath_msgs.path_t":
        n = int(msg.num_points)
        pts = np.column_stack([msg.x[:n], msg.y[:n], msg.z[:n]]).astype(float)
        return ReferencePathMsg("", pts, bool(msg.closed), str(msg.name))
    if t == "nav_msgs/Path":
        pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses], float)
        return ReferencePathMsg("", pts.reshape(-1, 3))
    return None
