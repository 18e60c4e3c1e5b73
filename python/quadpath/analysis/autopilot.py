"""What PX4 (ULog), ArduPilot (DataFlash) and MAVLink (tlog) log, mapped to quadpath's signals in REP-103 and SI.

Each mapping is ``(signal, fn)`` where ``fn`` takes one record (a ULog :class:`~quadpath.io.ulog.UlogRecord`,
a DataFlash message as a dict) or a batch of them (a numpy structured array, a dict of columns) and returns
the signal's value(s): the same function serves the per-message and the vectorised decoders. The NED/FRD
data enter REP-103 through :mod:`quadpath.analysis.frames`, here and nowhere else.

PX4 (uORB topics as ULog logs them):
  ``vehicle_local_position``: x, y, z from the NED (x, y, z), NaN while ``xy_valid``/``z_valid`` are 0;
  vx, vy in the yaw frame from the NED (vx, vy) and the estimator's ``heading`` (``yaw`` before PX4 1.13),
  NaN while ``v_xy_valid`` is 0; vz = -vz (up); yaw from the heading.
  ``vehicle_attitude``: yaw from ``q`` (w, x, y, z, FRD -> NED).
  ``battery_status``: voltage ``voltage_v`` (as logged: a 0 V pack is caught by the analysis), current ``current_a`` (PX4 logs
  -1 for "not measured": NaN), soc ``remaining`` x 100 (-1: NaN), charge_mah ``discharged_mah``.
  ``vehicle_land_detected``: flying = not ``landed``.  ``vehicle_status``: mode = ``nav_state``.
  ``trajectory_setpoint`` / ``vehicle_local_position_setpoint``: ref_x, ref_y, ref_z (the reference path
  when no ``--path`` is given).
ArduPilot (DataFlash, pymavlink's DFReader applies the format's multipliers: degrees, not centidegrees):
  ``XKF1`` (EKF3) / ``NKF1`` (EKF2): x, y, z from PN, PE, PD; vx, vy in the yaw frame from VN, VE and Yaw;
  vz = -VD; yaw. ``POS``: x, y from Lat/Lng projected about the log's first fix (the reader adds it),
  z = RelHomeAlt. ``ATT``: yaw. ``BAT`` / ``CURR``: voltage Volt, current Curr, charge_mah CurrTot,
  energy_wh EnrgTot, soc RemPct. ``MODE``: mode = ModeNum.
MAVLink (tlog, the vehicle's own messages; the reader adds ``_yaw`` and the first fix ``_lat0``, ``_lon0``):
  ``LOCAL_POSITION_NED``: x, y, z from the NED (x, y, z); vx, vy in the yaw frame from the NED (vx, vy) and the last
  ATTITUDE yaw (``_yaw``), which is also its yaw; vz = -vz. ``GLOBAL_POSITION_INT``: x, y from lat/lon [degE7]
  projected about the log's first fix (NaN while both are 0: no fix), z = relative_alt [mm]. ``ATTITUDE``: yaw.
  ``SYS_STATUS``: voltage voltage_battery [mV] (UINT16_MAX or 0: not sent, NaN), current current_battery [cA]
  (-1: NaN), soc battery_remaining [%] (-1: NaN). ``BATTERY_STATUS``: voltage the sum of the measured
  voltages[0..9] (UINT16_MAX: no cell) and voltages_ext[0..3] (0: none) [mV] (a pack without cells sends its total
  in voltages[0]; none: NaN), current current_battery [cA] (-1: NaN), charge_mah current_consumed [mAh] (-1: NaN),
  energy_wh energy_consumed [hJ] (-1: NaN), soc battery_remaining (-1: NaN).
  ``HEARTBEAT``: mode = custom_mode for PX4 (main mode << 16 | sub mode << 24, named by :func:`px4_custom_mode_name`)
  and ArduPilot copters (the mode number, :data:`COPTER_MODES`); NaN for other autopilots or vehicles.
  ``EXTENDED_SYS_STATE``: flying = landed_state in air, taking off or landing (0 on the ground, undefined NaN).
"""
from __future__ import annotations

import numpy as np

from .frames import (
    geodetic_to_local,
    ned_to_enu,
    ned_velocity_to_body,
    ned_yaw_to_enu,
    quaternion_frd_ned_yaw,
)


def _names(rec) -> tuple:
    dt = getattr(rec, "dtype", None)
    if dt is not None and dt.names:
        return dt.names
    if isinstance(rec, dict):
        return tuple(rec)
    v = getattr(rec, "_v", None)  # UlogRecord
    return v.dtype.names if v is not None else ()


def _f(rec, *names):
    """The first of ``names`` the record has, as float (array)."""
    have = _names(rec)
    for n in names:
        if n in have:
            return np.asarray(rec[n], dtype=float)
    raise KeyError(f"none of the fields {', '.join(names)}")


def _valid(value, flag):
    return np.where(np.asarray(flag) != 0, value, np.nan)


def _px4_heading(r):
    return _f(r, "heading", "yaw")


def _px4_body_v(r, k):
    v = ned_velocity_to_body(_f(r, "vx"), _f(r, "vy"), _px4_heading(r))[k]
    return _valid(v, r["v_xy_valid"]) if "v_xy_valid" in _names(r) else v


def _px4_pos(r, k):
    e, n, u = ned_to_enu(_f(r, "x"), _f(r, "y"), _f(r, "z"))
    v = (e, n, u)[k]
    flag = "z_valid" if k == 2 else "xy_valid"
    return _valid(v, r[flag]) if flag in _names(r) else v


def _px4_quat_yaw(r):
    q = np.asarray(r["q"], dtype=float)
    return ned_yaw_to_enu(quaternion_frd_ned_yaw(q[..., 0], q[..., 1], q[..., 2], q[..., 3]))


def _px4_not_measured(v):
    """PX4 logs -1 for a battery value it does not measure."""
    return np.where(v == -1.0, np.nan, v)


def _px4_setpoint(r, k):
    """trajectory_setpoint: position[3] (PX4 >= 1.14) or x, y, z; NED -> ENU; NaN = not set."""
    have = _names(r)
    if "position" in have:
        p = np.asarray(r["position"], dtype=float)
        n, e, d = p[..., 0], p[..., 1], p[..., 2]
    else:
        n, e, d = _f(r, "x"), _f(r, "y"), _f(r, "z")
    return ned_to_enu(n, e, d)[k]


def _ap_body_v(r, k):
    return ned_velocity_to_body(_f(r, "VN"), _f(r, "VE"), np.radians(_f(r, "Yaw")))[k]


def _ap_gps(r, k):
    return geodetic_to_local(_f(r, "Lat"), _f(r, "Lng"), _f(r, "_lat0"), _f(r, "_lon0"))[k]


def _ap_pos(r, k):
    return ned_to_enu(_f(r, "PN"), _f(r, "PE"), _f(r, "PD"))[k]


def _mav_pos(r, k):
    return ned_to_enu(_f(r, "x"), _f(r, "y"), _f(r, "z"))[k]


def _mav_body_v(r, k):
    return ned_velocity_to_body(_f(r, "vx"), _f(r, "vy"), _f(r, "_yaw"))[k]


def _mav_gps(r, k):
    """GLOBAL_POSITION_INT -> (east, north) [m] about the log's first fix; NaN while lat and lon are both 0 (no fix
    yet: ArduPilot sends them so before its EKF has an origin)."""
    lat, lon = _f(r, "lat"), _f(r, "lon")
    v = geodetic_to_local(lat * 1e-7, lon * 1e-7, _f(r, "_lat0"), _f(r, "_lon0"))[k]
    return np.where((lat == 0) & (lon == 0), np.nan, v)


#: MAVLink's "not sent" values.
MAV_UINT16_UNKNOWN = 65535
MAV_NOT_SENT = -1


def _mav_unknown(v, *unknown):
    """NaN where a MAVLink field holds one of its "unknown" values."""
    v = np.asarray(v, dtype=float)
    return np.where(np.isin(v, unknown), np.nan, v)


def _mav_sys_voltage(r):
    return 1e-3 * _mav_unknown(_f(r, "voltage_battery"), MAV_UINT16_UNKNOWN, 0)


def _mav_battery_voltage(r):
    """The pack [V]: the sum of the cells measured (voltages[] UINT16_MAX and voltages_ext[] 0 are none); NaN when
    none is (or the sum is 0 V)."""
    cells = np.asarray(_f(r, "voltages"), dtype=float)
    total = np.where(cells == MAV_UINT16_UNKNOWN, 0.0, cells).sum(axis=-1)
    if "voltages_ext" in _names(r):
        ext = np.asarray(_f(r, "voltages_ext"), dtype=float)
        total = total + np.where(ext == MAV_UINT16_UNKNOWN, 0.0, ext).sum(axis=-1)
    return 1e-3 * np.where(total > 0, total, np.nan)


#: MAV_AUTOPILOT and MAV_TYPE values the HEARTBEAT mode mapping tells apart.
MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA = 12, 3
MAV_TYPE_COPTERS = frozenset({2, 3, 4, 13, 14, 15, 29, 35})  # quad, coaxial, heli, hexa, octo, tri, dodeca, deca


def _mav_mode(r):
    """The HEARTBEAT's mode number: PX4's custom_mode (main mode >= 1, so >= 65536) or an ArduPilot copter's mode
    number (< 256); NaN for anything else (another autopilot or vehicle, PX4 before its main mode is set)."""
    cm = _f(r, "custom_mode")
    ap = _f(r, "autopilot")
    typ = _f(r, "type")
    px4 = (ap == MAV_AUTOPILOT_PX4) & (((cm.astype(np.int64) >> 16) & 0xFF) > 0)
    copter = (ap == MAV_AUTOPILOT_ARDUPILOTMEGA) & np.isin(typ, list(MAV_TYPE_COPTERS)) & (cm < 256)
    return np.where(px4 | copter, cm, np.nan)


def _mav_flying(r):
    """MAV_LANDED_STATE: 1 on ground -> 0; 2 in air, 3 taking off, 4 landing -> 1; 0 undefined -> NaN."""
    s = _f(r, "landed_state")
    return np.where(s == 1, 0.0, np.where((s >= 2) & (s <= 4), 1.0, np.nan))


_EKF = [
    ("x", lambda r: _ap_pos(r, 0)), ("y", lambda r: _ap_pos(r, 1)), ("z", lambda r: _ap_pos(r, 2)),
    ("yaw", lambda r: ned_yaw_to_enu(np.radians(_f(r, "Yaw")))),
    ("vx", lambda r: _ap_body_v(r, 0)), ("vy", lambda r: _ap_body_v(r, 1)), ("vz", lambda r: -_f(r, "VD")),
]
_AP_BATTERY = [
    ("voltage", lambda r: _f(r, "Volt")), ("current", lambda r: _f(r, "Curr")),
    ("charge_mah", lambda r: _f(r, "CurrTot")),
]

#: normalised type name -> [(signal, fn)]
COLUMN_SPECS: dict[str, list] = {
    "ulog/vehicle_local_position": [
        ("x", lambda r: _px4_pos(r, 0)), ("y", lambda r: _px4_pos(r, 1)), ("z", lambda r: _px4_pos(r, 2)),
        ("yaw", lambda r: ned_yaw_to_enu(_px4_heading(r))),
        ("vx", lambda r: _px4_body_v(r, 0)), ("vy", lambda r: _px4_body_v(r, 1)),
        ("vz", lambda r: -_f(r, "vz"))],
    "ulog/vehicle_attitude": [("yaw", _px4_quat_yaw)],
    "ulog/battery_status": [
        ("voltage", lambda r: _f(r, "voltage_v")),
        ("current", lambda r: _px4_not_measured(_f(r, "current_a"))),
        ("soc", lambda r: 100.0 * _px4_not_measured(_f(r, "remaining"))),
        ("charge_mah", lambda r: _f(r, "discharged_mah"))],
    "ulog/vehicle_land_detected": [("flying", lambda r: 1.0 - (np.asarray(r["landed"]) != 0))],
    "ulog/vehicle_status": [("mode", lambda r: _f(r, "nav_state"))],
    "ulog/trajectory_setpoint": [("ref_x", lambda r: _px4_setpoint(r, 0)),
                                 ("ref_y", lambda r: _px4_setpoint(r, 1)),
                                 ("ref_z", lambda r: _px4_setpoint(r, 2))],
    "ulog/vehicle_local_position_setpoint": [("ref_x", lambda r: _px4_setpoint(r, 0)),
                                             ("ref_y", lambda r: _px4_setpoint(r, 1)),
                                             ("ref_z", lambda r: _px4_setpoint(r, 2))],
    "dataflash/XKF1": _EKF,
    "dataflash/NKF1": _EKF,
    "dataflash/POS": [("x", lambda r: _ap_gps(r, 0)), ("y", lambda r: _ap_gps(r, 1)),
                      ("z", lambda r: _f(r, "RelHomeAlt", "Alt"))],
    "dataflash/ATT": [("yaw", lambda r: ned_yaw_to_enu(np.radians(_f(r, "Yaw"))))],
    "dataflash/BAT": _AP_BATTERY + [("energy_wh", lambda r: _f(r, "EnrgTot")),
                                    ("soc", lambda r: _f(r, "RemPct"))],
    "dataflash/CURR": _AP_BATTERY,
    "dataflash/MODE": [("mode", lambda r: _f(r, "ModeNum", "Mode"))],
    "mavlink/LOCAL_POSITION_NED": [
        ("x", lambda r: _mav_pos(r, 0)), ("y", lambda r: _mav_pos(r, 1)), ("z", lambda r: _mav_pos(r, 2)),
        ("yaw", lambda r: ned_yaw_to_enu(_f(r, "_yaw"))),
        ("vx", lambda r: _mav_body_v(r, 0)), ("vy", lambda r: _mav_body_v(r, 1)), ("vz", lambda r: -_f(r, "vz"))],
    "mavlink/GLOBAL_POSITION_INT": [("x", lambda r: _mav_gps(r, 0)), ("y", lambda r: _mav_gps(r, 1)),
                                    ("z", lambda r: 1e-3 * _f(r, "relative_alt"))],
    "mavlink/ATTITUDE": [("yaw", lambda r: ned_yaw_to_enu(_f(r, "yaw")))],
    "mavlink/BATTERY_STATUS": [
        ("voltage", _mav_battery_voltage),
        ("current", lambda r: 1e-2 * _mav_unknown(_f(r, "current_battery"), MAV_NOT_SENT)),
        ("charge_mah", lambda r: _mav_unknown(_f(r, "current_consumed"), MAV_NOT_SENT)),
        ("energy_wh", lambda r: _mav_unknown(_f(r, "energy_consumed"), MAV_NOT_SENT) / 36.0),  # hJ -> Wh
        ("soc", lambda r: _mav_unknown(_f(r, "battery_remaining"), MAV_NOT_SENT))],
    "mavlink/SYS_STATUS": [
        ("voltage", _mav_sys_voltage),
        ("current", lambda r: 1e-2 * _mav_unknown(_f(r, "current_battery"), MAV_NOT_SENT)),
        ("soc", lambda r: _mav_unknown(_f(r, "battery_remaining"), MAV_NOT_SENT))],
    "mavlink/HEARTBEAT": [("mode", _mav_mode)],
    "mavlink/EXTENDED_SYS_STATE": [("flying", _mav_flying)],
}

#: Which of several types giving the same signal is preferred (first wins).
COLUMN_PRIORITY = [
    "ulog/vehicle_local_position", "ulog/vehicle_attitude", "ulog/battery_status",
    "ulog/trajectory_setpoint", "ulog/vehicle_local_position_setpoint",
    "dataflash/XKF1", "dataflash/NKF1", "dataflash/POS", "dataflash/ATT", "dataflash/BAT", "dataflash/CURR",
    # SYS_STATUS before BATTERY_STATUS: the same pack (the first) in the same units, and autopilots stream it more
    # often (PX4 5 Hz against 0.5 Hz); BATTERY_STATUS alone has the consumed charge and energy
    "mavlink/LOCAL_POSITION_NED", "mavlink/GLOBAL_POSITION_INT", "mavlink/ATTITUDE", "mavlink/SYS_STATUS",
    "mavlink/BATTERY_STATUS",
]

#: Signals a type may lack in some versions (e.g. BAT's RemPct, CURR's CurrTot): a missing field there
#: leaves the signal out instead of failing the channel.
OPTIONAL = {"soc", "energy_wh", "charge_mah"}

#: PX4 vehicle_status.nav_state (uORB vehicle_status.msg), named as Flight Review names them.
PX4_NAV_STATES = {
    0: "Manual", 1: "Altitude", 2: "Position", 3: "Mission", 4: "Hold", 5: "Return", 6: "Position slow",
    10: "Acro", 12: "Descend", 13: "Termination", 14: "Offboard", 15: "Stabilized", 17: "Takeoff",
    18: "Land", 19: "Follow target", 20: "Precision land", 21: "Orbit", 22: "VTOL takeoff",
}

#: ArduCopter flight modes (mode numbers of ArduCopter's mode.h, as pymavlink's mode_mapping_acm).
COPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW",
    19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
    25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}

#: PX4's custom modes (px4_custom_mode.h): (main mode, sub mode) -> (PX4's own name, as QGroundControl and
#: quadpath-mavlink print it; the navigation state's name as PX4_NAV_STATES gives it, Flight Review's, so that a tlog
#: and a ULog of one flight name its modes alike).
PX4_CUSTOM_MODES = {
    (1, 0): ("MANUAL", "Manual"), (2, 0): ("ALTCTL", "Altitude"), (3, 0): ("POSCTL", "Position"),
    (3, 1): ("POSCTL.ORBIT", "Orbit"), (3, 2): ("POSCTL.SLOW", "Position slow"),
    (4, 1): ("AUTO.READY", "Ready"), (4, 2): ("AUTO.TAKEOFF", "Takeoff"), (4, 3): ("AUTO.LOITER", "Hold"),
    (4, 4): ("AUTO.MISSION", "Mission"), (4, 5): ("AUTO.RTL", "Return"), (4, 6): ("AUTO.LAND", "Land"),
    (4, 7): ("AUTO.RTGS", "Return to GS"), (4, 8): ("AUTO.FOLLOW_TARGET", "Follow target"),
    (4, 9): ("AUTO.PRECLAND", "Precision land"), (4, 10): ("AUTO.VTOL_TAKEOFF", "VTOL takeoff"),
    (5, 0): ("ACRO", "Acro"), (6, 0): ("OFFBOARD", "Offboard"), (7, 0): ("STABILIZED", "Stabilized"),
    (8, 0): ("RATTITUDE", "Rattitude"), (9, 0): ("SIMPLE", "Simple"), (10, 0): ("TERMINATION", "Termination"),
}


def px4_custom_mode_name(custom_mode: int, px4_names: bool = False) -> str:
    """PX4's mode of a HEARTBEAT custom_mode (main mode in bits 16-23, sub mode in bits 24-31): the navigation
    state's name ("Hold"), or with ``px4_names`` PX4's own ("AUTO.LOITER")."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    names = PX4_CUSTOM_MODES.get((main, sub if main in (3, 4) else 0))
    if names is None and main == 3:
        names = PX4_CUSTOM_MODES[(3, 0)]
    if names is None:
        return ("AUTO" if px4_names else f"Auto (sub mode {sub})") if main == 4 else f"mode {custom_mode:#x}"
    return names[0] if px4_names else names[1]


def _heartbeat_mode_name(k: int) -> str:
    """A tlog HEARTBEAT's mode number (see _mav_mode): PX4's custom_mode from 65536 on, an ArduCopter mode below."""
    return px4_custom_mode_name(k) if k >= 1 << 16 else COPTER_MODES.get(k, f"mode {k}")


#: normalised type -> mode number -> name (a dict, or a function of the number)
MODE_NAMES = {"ulog/vehicle_status": PX4_NAV_STATES, "dataflash/MODE": COPTER_MODES,
              "mavlink/HEARTBEAT": _heartbeat_mode_name}


def mode_name(type_name: str, number: float) -> str:
    names = MODE_NAMES.get(type_name, {})
    k = int(number)
    return names(k) if callable(names) else names.get(k, f"mode {k}")
