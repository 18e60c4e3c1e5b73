"""A writer of MAVLink telemetry logs (``.tlog``) from a flight, for the tests' round trips, corpora and benchmarks:
what a ground station records from a PX4 vehicle. pymavlink packs every frame (MAVLink 2, its ``ardupilotmega``
dialect); each is written after the 8-byte big-endian time [us since the epoch] the way QGroundControl writes it,
and pymavlink's own reader (``mavutil.mavlink_connection``) reads the file back (tests/python/test_analyze_tlog.py).
"""
from __future__ import annotations

import os
import struct

import numpy as np

#: The tlog time of the vehicle's boot [us since the epoch] (2023-11-14), unless given.
EPOCH_AT_BOOT_US = 1_700_000_000_000_000
#: PX4's OFFBOARD custom mode (main mode 6), the mode the written vehicle flies in.
PX4_OFFBOARD = 6 << 16


def record_to_tlog(rec, path, battery_every: int = 5, boot_us: int = 1_000_000,
                   epoch_at_boot_us: int = EPOCH_AT_BOOT_US, delay_us: int = 2_000) -> str:
    """A FlightRecord (REP-103) as a PX4 vehicle streams it to a ground station: ATTITUDE and LOCAL_POSITION_NED
    (NED, heading clockwise from north) at every sample, SYS_STATUS, BATTERY_STATUS (consumed charge and energy
    counted from the current) and EXTENDED_SYS_STATE (in air) every ``battery_every`` samples, a HEARTBEAT
    (OFFBOARD) every second. ``rec.t`` [s] starts ``boot_us`` after the vehicle's boot; each frame is recorded
    ``delay_us`` after its time. The file is created exclusively; returns its path."""
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav
    except ImportError:
        raise ImportError("writing a tlog needs the pymavlink package: pip install pymavlink",
                          name="pymavlink") from None

    link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    t = np.asarray(rec.t, dtype=float)
    p = np.asarray(rec.position, dtype=float)
    yaw = np.asarray(rec.yaw, dtype=float)
    v = np.asarray(rec.velocity_body, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    ve, vn, vu = c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]
    heading = np.angle(np.exp(1j * (np.pi / 2 - yaw)))
    current = None if getattr(rec, "current", None) is None else np.asarray(rec.current, dtype=float)
    voltage = None if getattr(rec, "voltage", None) is None else np.asarray(rec.voltage, dtype=float)
    out = bytearray()
    mah = 0.0
    wh = 0.0
    next_heartbeat = -1.0

    def put(us: int, msg) -> None:
        out.extend(struct.pack(">Q", epoch_at_boot_us + us + delay_us))
        out.extend(msg.pack(link))
        link.seq = (link.seq + 1) % 256  # as MAVLink.send() counts

    for i in range(len(t)):
        us = boot_us + int(round(t[i] * 1e6))
        ms = us // 1000
        if t[i] >= next_heartbeat:
            put(us, mav.MAVLink_heartbeat_message(2, 12, 1 | 128, PX4_OFFBOARD, 4, 3))
            next_heartbeat = t[i] + 1.0
        put(us, mav.MAVLink_attitude_message(ms, 0.0, 0.0, float(heading[i]), 0.0, 0.0, 0.0))
        put(us, mav.MAVLink_local_position_ned_message(ms, float(p[i, 1]), float(p[i, 0]), float(-p[i, 2]),
                                                       float(vn[i]), float(ve[i]), float(-vu[i])))
        if i % battery_every:
            continue
        put(us, mav.MAVLink_extended_sys_state_message(0, 2))
        if current is None or voltage is None:
            continue
        if i:
            dt = t[i] - t[i - battery_every]
            mah += current[i] * dt / 3.6
            wh += current[i] * voltage[i] * dt / 3600.0
        mv = int(np.clip(round(voltage[i] * 1000), 1, 65534))
        ca = int(np.clip(round(current[i] * 100), 0, 32767))
        put(us, mav.MAVLink_sys_status_message(0, 0, 0, 0, mv, ca, -1, 0, 0, 0, 0, 0, 0))
        put(us, mav.MAVLink_battery_status_message(0, 0, 1, 32767, [mv] + [65535] * 9, ca, int(round(mah)),
                                                   int(round(wh * 36.0)), -1))
    from .files import create_exclusive

    with create_exclusive(path) as f:
        f.write(bytes(out))
    return os.fspath(path)
