"""Writers of PX4 ULog and ArduPilot DataFlash files (no installable library writes them from data):
for the tests' round trips, the hostile corpus and the benchmark. What they write is read back by the
formats' own libraries (pyulog, pymavlink's DFReader) in the tests, so they are checked against the
readers users have, not only against quadpath's.

ULog: the documented layout (header, flag bits, formats, info, subscriptions, data, optional dropouts),
little-endian, the ``timestamp`` field first as PX4 writes it. DataFlash: ``FMT`` records then messages
``0xA3 0x95 <type>`` + packed body, with ArduPilot's own layouts (``LogStructure.h``) for the messages
quadpath reads; or the text form (``NAME, v1, v2, ...`` lines after ``FMT`` lines).
"""
from __future__ import annotations

import os
import struct
from collections.abc import Iterable

import numpy as np

from .ulog import MAGIC as ULOG_MAGIC
from .ulog import SYNC_MAGIC, TYPES, trimmed_dtype

# ---------------------------------------------------------------------------------------------- ULog
#: PX4 uORB layouts (subset of the fields, in PX4's order) of the topics the analyzer maps.
PX4_FORMATS = {
    "vehicle_local_position": [
        ("uint64_t", "timestamp"), ("bool", "xy_valid"), ("bool", "z_valid"), ("bool", "v_xy_valid"),
        ("bool", "v_z_valid"), ("float", "x"), ("float", "y"), ("float", "z"), ("float", "vx"),
        ("float", "vy"), ("float", "vz"), ("float", "heading"), ("uint8_t[4]", "_padding0")],
    "vehicle_attitude": [("uint64_t", "timestamp"), ("float[4]", "q"), ("uint8_t", "quat_reset_counter"),
                         ("uint8_t[3]", "_padding0")],
    "battery_status": [("uint64_t", "timestamp"), ("float", "voltage_v"), ("float", "current_a"),
                       ("float", "discharged_mah"), ("float", "remaining"), ("bool", "connected"),
                       ("uint8_t[3]", "_padding0")],
    "vehicle_land_detected": [("uint64_t", "timestamp"), ("bool", "landed"), ("bool", "maybe_landed"),
                              ("uint8_t[6]", "_padding0")],
    "vehicle_status": [("uint64_t", "timestamp"), ("uint8_t", "nav_state"), ("uint8_t", "arming_state"),
                       ("uint8_t[6]", "_padding0")],
    "trajectory_setpoint": [("uint64_t", "timestamp"), ("float[3]", "position"), ("float[3]", "velocity"),
                            ("float", "yaw")],
}


def _ulog_dtype(fields) -> np.dtype:
    out = []
    for typ, name in fields:
        base, _, n = typ.partition("[")
        dt = np.dtype(TYPES[base])
        out.append((name, dt, (int(n.rstrip("]")),)) if n else (name, dt))
    return np.dtype(out)


def _rec(typ: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), typ[0]) + body


def write_ulog(path: str | os.PathLike, topics: dict, start_us: int = 0, info: dict | None = None,
               dropouts: Iterable[tuple[int, int]] = (), formats: dict | None = None,
               sync_every: int = 0, block: int = 65536) -> str:
    """Writes a ULog. ``topics``: {name or (name, instance): {field: array}} (the ``timestamp`` column [us]
    and the fields of ``formats[name]``, default :data:`PX4_FORMATS`; missing fields are 0). Messages of
    all topics are interleaved in time order. ``dropouts``: (after this timestamp [us], duration [ms]).
    ``sync_every``: a sync record every N data messages (0: none). Refuses an existing path."""
    formats = {**PX4_FORMATS, **(formats or {})}
    items = []
    for key, cols in topics.items():
        name, inst = key if isinstance(key, tuple) else (key, 0)
        dt = _ulog_dtype(formats[name])
        n = len(cols["timestamp"])
        arr = np.zeros(n, dtype=dt)
        for f, v in cols.items():
            arr[f] = v
        items.append((name, inst, arr))
    with open(path, "xb") as f:
        f.write(ULOG_MAGIC + bytes([1]) + struct.pack("<Q", start_us))
        f.write(_rec(b"B", bytes(16) + bytes(24)))
        for name in dict.fromkeys(name for name, _, _ in items):
            f.write(_rec(b"F", (name + ":" + "".join(f"{t} {n};" for t, n in formats[name])).encode()))
        for k, v in (info or {"sys_name": "PX4", "ver_hw": "SITL"}).items():
            key = f"char[{len(v)}] {k}".encode()
            f.write(_rec(b"I", bytes([len(key)]) + key + v.encode()))
        for msg_id, (name, inst, _arr) in enumerate(items):
            f.write(_rec(b"A", struct.pack("<BH", inst, msg_id) + name.encode()))
        # interleave every topic's messages by timestamp (stable), then write in blocks
        ts = np.concatenate([a["timestamp"] for _, _, a in items]) if items else np.zeros(0, np.uint64)
        which = np.concatenate([np.full(len(a), i) for i, (_, _, a) in enumerate(items)]) if items else ts
        row = np.concatenate([np.arange(len(a)) for _, _, a in items]) if items else ts
        order = np.argsort(ts, kind="stable")
        drops = sorted(dropouts)
        d = 0
        count = 0
        out = bytearray()
        # PX4 leaves the trailing padding out of the data (pyulog refuses it there): each row's used bytes
        used = [trimmed_dtype(a.dtype).itemsize for _, _, a in items]
        heads = [struct.pack("<HBH", used[i] + 2, ord("D"), i) for i in range(len(items))]
        raw = [a.tobytes() for _, _, a in items]
        size = [a.dtype.itemsize for _, _, a in items]
        for k in order:
            i, r = int(which[k]), int(row[k])
            while d < len(drops) and drops[d][0] < int(ts[k]):
                out += _rec(b"O", struct.pack("<H", drops[d][1]))
                d += 1
            out += heads[i] + raw[i][r * size[i]:r * size[i] + used[i]]
            count += 1
            if sync_every and count % sync_every == 0:
                out += _rec(b"S", SYNC_MAGIC)
            if len(out) >= block:
                f.write(out)
                out.clear()
        f.write(out)
    return os.fspath(path)


# ----------------------------------------------------------------------------------------- DataFlash
#: ArduPilot message layouts (LogStructure.h): name -> (type id, format characters, columns).
ARDUPILOT_FORMATS = {
    "ATT": (35, "QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF"),
    "POS": (36, "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt"),
    "XKF1": (100, "QBccCfffffffccce", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH"),
    "BAT": (147, "QBfffffcfBBB", "TimeUS,Inst,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct,H,SH"),
    "MODE": (45, "QMBB", "TimeUS,Mode,ModeNum,Rsn"),
    "FMTU": (177, "QBNN", "TimeUS,FmtType,UnitIds,MultIds"),
}
_STRUCT = {"a": "64s", "b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f", "n": "4s",
           "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I", "L": "i", "d": "d", "M": "B",
           "q": "q", "Q": "Q"}
_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}
FMT_STRUCT = struct.Struct("<BB4s16s64s")


def _df_body(fmt: str, values) -> bytes:
    out = []
    for k, v in zip(fmt, values):
        if k in _SCALE:
            v = int(round(float(v) * _SCALE[k]))
        elif _STRUCT[k].endswith("s"):
            v = v.encode() if isinstance(v, str) else bytes(v)
        elif _STRUCT[k] not in ("f", "d"):
            v = int(v)
        out.append(v)
    return struct.pack("<" + "".join(_STRUCT[k] for k in fmt), *out)


def _df_value_text(k: str, v) -> str:
    if _STRUCT[k].endswith("s"):
        return v if isinstance(v, str) else bytes(v).decode()
    if k in _SCALE or _STRUCT[k] in ("f", "d"):
        return f"{float(v):.7g}" if k != "L" else f"{float(v):.7f}"
    return str(int(v))


def write_dataflash(path: str | os.PathLike, messages: Iterable[tuple[str, dict]], text: bool = False,
                    formats: dict | None = None, instance_units: dict | None = None) -> str:
    """Writes an ArduPilot DataFlash log (binary, or the text form with ``text=True``). ``messages``:
    (name, {column: value}) in log order, values in the units DFReader returns (degrees, m, V, A; the
    format's multipliers are applied here). ``instance_units``: {name: column} written as an FMTU with the
    instance unit ``#`` on that column. Refuses an existing path."""
    fm = {**ARDUPILOT_FORMATS, **(formats or {})}
    msgs = list(messages)
    used = list(dict.fromkeys(n for n, _ in msgs))
    if instance_units:
        used = ["FMTU"] + [n for n in used if n != "FMTU"]
    with open(path, "x" + ("" if text else "b")) as f:
        def emit_fmt(tid, name, fmt, cols):
            length = 3 + struct.calcsize("<" + "".join(_STRUCT[k] for k in fmt))
            if text:
                f.write(f"FMT, {tid}, {length}, {name}, {fmt}, {cols}\n")
            else:
                f.write(b"\xa3\x95\x80" + FMT_STRUCT.pack(tid, length, name.encode(), fmt.encode(), cols.encode()))

        emit_fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")
        for name in used:
            tid, fmt, cols = fm[name]
            emit_fmt(tid, name, fmt, cols)

        def emit(name, d):
            tid, fmt, cols = fm[name]
            names = cols.split(",")
            vals = [d.get(c, "" if _STRUCT[k].endswith("s") else 0) for c, k in zip(names, fmt)]
            if text:
                f.write(name + ", " + ", ".join(_df_value_text(k, v) for k, v in zip(fmt, vals)) + "\n")
            else:
                f.write(bytes([0xA3, 0x95, tid]) + _df_body(fmt, vals))

        first_us = next((int(d["TimeUS"]) for _n, d in msgs if "TimeUS" in d), 0)
        for name, col in (instance_units or {}).items():
            tid, fmt, cols = fm[name]
            units = "".join("#" if c == col else "-" for c in cols.split(","))
            # stamped as the first message: pymavlink's clock (the log's zero) starts at the first TimeUS
            emit("FMTU", {"TimeUS": first_us, "FmtType": tid, "UnitIds": units, "MultIds": "-" * len(units)})
        for name, d in msgs:
            emit(name, d)
    return os.fspath(path)


# ------------------------------------------------------------------------- flights in the autopilots' frames
def _world_velocity(rec):
    v = np.asarray(rec.velocity_body, dtype=float)
    c, s = np.cos(rec.yaw), np.sin(rec.yaw)
    return c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]


def record_to_ulog(rec, path, battery_every: int = 5, start_us: int = 10_000_000) -> str:
    """A FlightRecord (REP-103) as PX4 logs it: NED vehicle_local_position (heading clockwise from north),
    vehicle_attitude, battery_status (every ``battery_every`` samples), vehicle_land_detected, all airborne."""
    t_us = (start_us + np.round(np.asarray(rec.t) * 1e6)).astype(np.uint64)
    ve, vn, vu = _world_velocity(rec)
    heading = np.angle(np.exp(1j * (np.pi / 2 - np.asarray(rec.yaw))))
    p = np.asarray(rec.position)
    n = len(t_us)
    topics = {
        "vehicle_local_position": {"timestamp": t_us, "xy_valid": 1, "z_valid": 1, "v_xy_valid": 1,
                                   "v_z_valid": 1, "x": p[:, 1], "y": p[:, 0], "z": -p[:, 2], "vx": vn,
                                   "vy": ve, "vz": -vu, "heading": heading},
        "vehicle_attitude": {"timestamp": t_us, "q": np.column_stack([np.cos(heading / 2), np.zeros(n),
                                                                      np.zeros(n), np.sin(heading / 2)])},
        "vehicle_land_detected": {"timestamp": t_us[:1], "landed": 0},
    }
    if rec.current is not None:
        k = slice(None, None, battery_every)
        dt = np.diff(np.asarray(rec.t), prepend=rec.t[0])
        mah = np.cumsum(np.asarray(rec.current) * dt) / 3.6
        topics["battery_status"] = {"timestamp": t_us[k], "voltage_v": np.asarray(rec.voltage)[k],
                                    "current_a": np.asarray(rec.current)[k], "discharged_mah": mah[k],
                                    "remaining": -1.0, "connected": 1}
    return write_ulog(path, topics)


def record_to_dataflash(rec, path, text: bool = False, battery_every: int = 5) -> str:
    """A FlightRecord (REP-103) as ArduPilot logs it: XKF1 (NED, Yaw in degrees clockwise from north), ATT,
    BAT (every ``battery_every`` samples) and one MODE."""
    ve, vn, vu = _world_velocity(rec)
    heading = np.degrees(np.pi / 2 - np.asarray(rec.yaw)) % 360.0
    p = np.asarray(rec.position)
    t_us = (1_000_000 + np.round(np.asarray(rec.t) * 1e6)).astype(np.int64)
    msgs = [("MODE", {"TimeUS": int(t_us[0]), "Mode": 3, "ModeNum": 3, "Rsn": 1})]
    mah = 0.0
    for i in range(len(t_us)):
        us = int(t_us[i])
        msgs.append(("XKF1", {"TimeUS": us, "C": 0, "Yaw": heading[i], "VN": vn[i], "VE": ve[i], "VD": -vu[i],
                              "PN": p[i, 1], "PE": p[i, 0], "PD": -p[i, 2]}))
        if i % battery_every == 0:
            msgs.append(("ATT", {"TimeUS": us, "Yaw": heading[i]}))
            if rec.current is not None:
                if i:
                    mah += rec.current[i] * (rec.t[i] - rec.t[i - battery_every]) / 3.6
                msgs.append(("BAT", {"TimeUS": us, "Inst": 0, "Volt": rec.voltage[i], "Curr": rec.current[i],
                                     "CurrTot": mah}))
    return write_dataflash(path, msgs, text=text)
