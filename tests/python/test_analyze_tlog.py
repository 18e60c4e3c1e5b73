"""The MAVLink telemetry log (.tlog) reader (issue 19 item 6): a tlog written with pymavlink, as QGroundControl writes
it (an 8-byte big-endian time in us since the epoch, then the frame), from a flight whose truth is known, read back
by quadpath.analysis.analyze_file and the CLI: distance, energy, modes, the battery's "unknown" values, detection by
content, damage, MAVLink 1 and 2, and what pymavlink's own reader reads from the same file."""
from __future__ import annotations

import math
import os
import random
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.analysis.signals import known_mapping
from quadpath.errors import UnknownFormatError
from quadpath.io import Limits, detect_format, open_log

#: The known flight: a circle of radius R at speed V, airborne from T_UP to T_DOWN, on the ground before and after.
R, V, T_UP, T_DOWN, T_END = 5.0, 2.0, 2.0, 62.0, 64.0
#: The pack: voltage [V], current in the air and on the ground [A].
VOLT, AMPS_AIR, AMPS_GROUND = 16.0, 10.0, 1.0
#: When the tlog's clock (the recorder's) reads the vehicle's boot [us since the epoch], and the link's delay [s].
EPOCH_AT_BOOT_US = 1_700_000_000_000_000
DELAY_S = 0.010
#: PX4 custom modes: AUTO.LOITER, OFFBOARD, POSCTL.
PX4_LOITER, PX4_OFFBOARD, PX4_POSCTL = (4 << 16) | (3 << 24), 6 << 16, 3 << 16
TRUTH_TD_M = V * (T_DOWN - T_UP)
TRUTH_MAH = AMPS_AIR * (T_DOWN - T_UP) / 3.6
TRUTH_WH = VOLT * AMPS_AIR * (T_DOWN - T_UP) / 3600.0
#: Tolerances: TD and energy against the truth.
TD_TOL, ENERGY_TOL = 0.02, 0.02
UINT16_MAX = 65535


def _state(t):
    """(north, east, down, vn, ve, vd, heading) of the known flight at t [s since boot]."""
    if t < T_UP:
        tau = 0.0
    elif t > T_DOWN:
        tau = T_DOWN - T_UP
    else:
        tau = t - T_UP
    moving = T_UP <= t <= T_DOWN
    a = V / R * tau
    n, e = R * math.cos(a), R * math.sin(a)
    vn, ve = (-V * math.sin(a), V * math.cos(a)) if moving else (0.0, 0.0)
    return n, e, -2.0 if moving else 0.0, vn, ve, 0.0, math.atan2(V * math.cos(a), -V * math.sin(a))


def write_tlog(path, *, v1_every=0, modes="px4", unknown_battery=False, second_vehicle=False, gps_only=False,
               statustext=None, params=None, jitter_s=0.0):
    """Writes the known flight as a tlog: ATTITUDE 50 Hz, LOCAL_POSITION_NED and GLOBAL_POSITION_INT 10 Hz,
    BATTERY_STATUS, SYS_STATUS and EXTENDED_SYS_STATE 10 Hz, HEARTBEAT 1 Hz (and a ground station's). ``v1_every``:
    every k-th frame is MAVLink 1. Returns the list of (prefix, frame bytes) written."""
    rng = random.Random(7)
    ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    other = mav2.MAVLink(None, srcSystem=2, srcComponent=1)
    records = []
    k = 0

    def put(t, msg, link=None):
        nonlocal k
        k += 1
        v1 = link is None and v1_every and k % v1_every == 0
        prefix = EPOCH_AT_BOOT_US + int(round((t + DELAY_S + rng.uniform(0.0, jitter_s)) * 1e6))
        link = link or ap
        records.append((prefix, bytes(msg.pack(link, force_mavlink1=bool(v1)))))
        link.seq = (link.seq + 1) % 256  # as MAVLink.send() counts

    mod = mav2
    for i in range(int(T_END * 50) + 1):
        t = i / 50
        ms = int(round(t * 1000))
        n, e, d, vn, ve, vd, hdg = _state(t)
        put(t, mod.MAVLink_attitude_message(ms, 0.0, 0.0, hdg, 0.0, 0.0, 0.0))
        if i % 5:
            continue
        if not gps_only:
            put(t, mod.MAVLink_local_position_ned_message(ms, n, e, d, vn, ve, vd))
        lat = 47.3977 + math.degrees(n / 6_378_137.0)
        lon = 8.5456 + math.degrees(e / (6_378_137.0 * math.cos(math.radians(47.3977))))
        put(t, mod.MAVLink_global_position_int_message(ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                        int(500_000 - d * 1e3), int(-d * 1e3), int(vn * 100),
                                                        int(ve * 100), 0, 0))
        if second_vehicle:  # another vehicle, twice as fast and sending twice as often: never the vehicle's own
            for _ in range(2):
                put(t, mod.MAVLink_local_position_ned_message(ms, 3 * n, 3 * e, d, 3 * vn, 3 * ve, 0.0), other)
        air = T_UP <= t <= T_DOWN
        amps = AMPS_AIR if air else AMPS_GROUND
        mah = AMPS_GROUND * min(t, T_UP) / 3.6 + AMPS_AIR * max(0.0, min(t, T_DOWN) - T_UP) / 3.6 \
            + AMPS_GROUND * max(0.0, t - T_DOWN) / 3.6
        if unknown_battery:
            put(t, mod.MAVLink_battery_status_message(0, 0, 1, 32767, [UINT16_MAX] * 10, -1, -1, -1, -1))
            put(t, mod.MAVLink_sys_status_message(0, 0, 0, 500, UINT16_MAX if i % 10 else 0, -1, -1, 0, 0, 0, 0,
                                                  0, 0))
        else:
            put(t, mod.MAVLink_battery_status_message(0, 0, 1, 2500, [int(VOLT * 1000)] + [UINT16_MAX] * 9,
                                                      int(amps * 100), int(round(mah)), int(round(mah * VOLT * 0.036)),
                                                      80))
            put(t, mod.MAVLink_sys_status_message(0, 0, 0, 500, int(VOLT * 1000), int(amps * 100), 80, 0, 0, 0, 0,
                                                  0, 0))
        put(t, mod.MAVLink_extended_sys_state_message(0, 2 if air else 1))
        if i % 50 == 0:
            if modes == "px4":
                cm = PX4_LOITER if t < 20 else PX4_OFFBOARD if t < 50 else PX4_POSCTL
                put(t, mod.MAVLink_heartbeat_message(2, 12, 1 | (128 if air else 0), cm, 4, 3))
            else:  # ArduCopter: GUIDED, LOITER, RTL
                cm = 4 if t < 20 else 5 if t < 50 else 6
                put(t, mod.MAVLink_heartbeat_message(2, 3, 1 | (128 if air else 0), cm, 4, 3))
            put(t, mod.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), gcs)
        if i == 100 and statustext:
            for sev, text in statustext:
                put(t, mod.MAVLink_statustext_message(sev, text.encode()))
        if params and i in params:
            for name, value, ptype in params[i]:
                put(t, mod.MAVLink_param_value_message(name.encode(), value, ptype, 2, 0))
    records.sort(key=lambda r: r[0])  # the recorder writes in arrival order
    with open(path, "wb") as f:
        for prefix, frame in records:
            f.write(struct.pack(">Q", prefix) + frame)
    return records


def _metrics(path, **opts):
    res = analyze_file(str(path), AnalyzeOptions(**opts))
    assert not res.get("error"), res.get("error")
    return res


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    path = tmp_path_factory.mktemp("tlog") / "flight.tlog"
    write_tlog(path, jitter_s=0.02)
    return path, _metrics(path)


def test_a_circle_of_known_length_and_pack_reads_back(flight):
    _, res = flight
    m = res["metrics"]
    assert res["summary"]["format"] == "tlog"
    assert res["position_source"] == "logged (LOCAL_POSITION_NED)"
    assert res["airborne_source"] == "flying state (EXTENDED_SYS_STATE)"
    assert abs(m["airborne_s"] - (T_DOWN - T_UP)) < 0.2
    assert abs(m["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL, (m["distance_m"], TRUTH_TD_M)
    assert abs(m["mean_speed_mps"] - V) / V < TD_TOL
    assert abs(m["energy_mah"] - TRUTH_MAH) / TRUTH_MAH < ENERGY_TOL, (m["energy_mah"], TRUTH_MAH)
    assert abs(m["energy_wh"] - TRUTH_WH) / TRUTH_WH < ENERGY_TOL, (m["energy_wh"], TRUTH_WH)
    assert abs(m["mean_current_a"] - AMPS_AIR) < 1e-6 and abs(m["min_voltage_v"] - VOLT) < 1e-6
    # the autopilot's own count (BATTERY_STATUS current_consumed) over the same window
    assert abs(m["logged_mah"] - TRUTH_MAH) / TRUTH_MAH < ENERGY_TOL
    assert res["sources"]["current"] == "SYS_STATUS" and res["sources"]["charge_mah"] == "BATTERY_STATUS"
    assert res["sources"]["mode"] == "HEARTBEAT"
    assert not any("sequence numbers" in n for n in res["notes"])  # reordered by the link's jitter, none lost


def test_px4_modes_are_named_from_the_heartbeats_custom_mode(flight):
    _, res = flight
    names = [name for _, _, name in res["mode_segments"]]
    assert names == ["Hold", "Offboard", "Position"]
    starts = [a for a, _, _ in res["mode_segments"]]
    assert abs(starts[1] - 20.0) < 0.05 and abs(starts[2] - 50.0) < 0.05


def test_arducopter_modes_are_the_copter_mode_numbers(tmp_path):
    path = tmp_path / "copter.tlog"
    write_tlog(path, modes="ardupilot")
    res = _metrics(path)
    assert [name for _, _, name in res["mode_segments"]] == ["GUIDED", "LOITER", "RTL"]


def test_the_cli_analyses_a_tlog(flight, capsys):
    from quadpath.analysis.cli import main

    path, res = flight
    assert main([str(path), "--format", "csv"]) == 0
    out = capsys.readouterr().out
    assert "tlog" in out or str(path) in out
    assert f"{res['metrics']['distance_m']:.1f}" in out or f"{res['metrics']['distance_m']:.2f}" in out
    assert main([str(path), "--info"]) == 0
    info = capsys.readouterr().out
    assert "LOCAL_POSITION_NED" in info and "HEARTBEAT[sys255:190]" in info and "mavlink/BATTERY_STATUS" in info


def test_times_are_the_autopilots_stamps_and_its_clock_for_the_rest(flight):
    """LOCAL_POSITION_NED at its time_boot_ms although the tlog's prefixes jitter by up to 20 ms; a HEARTBEAT (no
    stamp) at its prefix minus the least delay; zero at the first record."""
    path, _ = flight
    log = open_log(path)
    times = {}
    for ch, t, d in log.messages():
        times.setdefault(ch.topic, []).append(t)
    lpn = np.array(times["LOCAL_POSITION_NED"])
    assert np.array_equal(lpn, np.arange(len(lpn)) * 100_000_000)  # 10 Hz from boot, exactly
    hb = np.array(times["HEARTBEAT"]) * 1e-9
    assert np.all(np.abs(hb - np.round(hb)) < 0.021)  # within the jitter of the truth (each whole second)
    assert log.start_ns is not None and abs(log.start_ns) < 25_000_000 and "first record" in log.start_label
    assert "time_boot_ms" in log.time_label


def test_the_battery_unknown_values_are_nan_not_zero_or_minus_one(tmp_path):
    path = tmp_path / "unknown.tlog"
    write_tlog(path, unknown_battery=True)
    log = open_log(path)
    seen = set()
    for ch, _, msg in log.messages():
        if ch.type_name not in ("mavlink/BATTERY_STATUS", "mavlink/SYS_STATUS"):
            continue
        for sig, get in known_mapping(ch.type_name, ch.topic):
            v = get(msg)
            assert math.isnan(v), (ch.topic, sig, v)
            seen.add((ch.type_name, sig))
    assert seen == {("mavlink/BATTERY_STATUS", s) for s in ("voltage", "current", "charge_mah", "energy_wh", "soc")} \
        | {("mavlink/SYS_STATUS", s) for s in ("voltage", "current", "soc")}
    res = _metrics(path)
    m = res["metrics"]
    assert abs(m["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL  # the flight itself is still read
    for key in ("mean_current_a", "min_voltage_v", "logged_mah"):
        v = m.get(key)
        assert v is None or (isinstance(v, float) and math.isnan(v)), (key, v)


def test_battery_status_signals_in_si_units():
    get = dict(known_mapping("mavlink/BATTERY_STATUS", "BATTERY_STATUS"))
    msg = {"voltages": [4200, 4100, 4000, 3900] + [UINT16_MAX] * 6, "voltages_ext": [0, 0, 0, 0],
           "current_battery": 1234, "current_consumed": 560, "energy_consumed": 3600, "battery_remaining": 42}
    assert get["voltage"](msg) == pytest.approx(16.2)  # the cells summed
    assert get["current"](msg) == pytest.approx(12.34)  # cA -> A
    assert get["charge_mah"](msg) == 560
    assert get["energy_wh"](msg) == pytest.approx(100.0)  # 3600 hJ = 360 kJ = 100 Wh
    assert get["soc"](msg) == 42
    sys_get = dict(known_mapping("mavlink/SYS_STATUS", "SYS_STATUS"))
    for mv in (0, UINT16_MAX):
        assert math.isnan(sys_get["voltage"]({"voltage_battery": mv}))
    assert sys_get["voltage"]({"voltage_battery": 25200}) == pytest.approx(25.2)


def test_local_position_ned_enters_rep103_per_axis_and_yaw():
    get = dict(known_mapping("mavlink/LOCAL_POSITION_NED", "LOCAL_POSITION_NED"))
    # north 1, east 2, down -3 -> ENU (2, 1, 3); flying north (heading 0) at 1 m/s -> forward 1, left 0; yaw pi/2
    msg = {"x": 1.0, "y": 2.0, "z": -3.0, "vx": 1.0, "vy": 0.0, "vz": -0.5, "_yaw": 0.0}
    assert (get["x"](msg), get["y"](msg), get["z"](msg)) == (2.0, 1.0, 3.0)
    assert get["yaw"](msg) == pytest.approx(math.pi / 2)
    assert get["vx"](msg) == pytest.approx(1.0) and get["vy"](msg) == pytest.approx(0.0, abs=1e-12)
    assert get["vz"](msg) == 0.5
    # heading east (pi/2 NED, 0 ENU), flying north: the velocity is to the vehicle's left
    msg.update(_yaw=math.pi / 2)
    assert get["yaw"](msg) == pytest.approx(0.0, abs=1e-12)
    assert get["vx"](msg) == pytest.approx(0.0, abs=1e-12) and get["vy"](msg) == pytest.approx(1.0)


def test_global_position_int_alone_gives_the_track_about_the_first_fix(tmp_path):
    path = tmp_path / "gps.tlog"
    write_tlog(path, gps_only=True)
    res = _metrics(path)
    assert res["position_source"] == "logged (GLOBAL_POSITION_INT)"
    assert abs(res["metrics"]["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL
    assert any("first fix" in n for n in res["notes"])


def test_another_vehicle_never_stands_in_for_the_vehicle(tmp_path):
    path = tmp_path / "two.tlog"
    write_tlog(path, second_vehicle=True)
    log = open_log(path)
    for _ in log.messages():
        pass
    topics = [c.topic for c in log.channels.values()]
    assert "LOCAL_POSITION_NED[sys2]" in topics and "HEARTBEAT[sys255:190]" in topics
    own = [c.type_name.startswith("mavlink/") for c in log.channels.values()]
    assert own == sorted(own, reverse=True)  # the vehicle's channels first
    res = _metrics(path)
    assert res["sources"]["position"] == "LOCAL_POSITION_NED"
    assert abs(res["metrics"]["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL


def test_mavlink1_and_mavlink2_frames_in_one_log(tmp_path):
    path = tmp_path / "mixed.tlog"
    recs = write_tlog(path, v1_every=3)
    assert {f[0] for _, f in recs} == {0xFE, 0xFD}
    log = open_log(path)
    n = sum(1 for _ in log.messages())
    assert n == len(recs) and not log.warnings
    assert any("MAVLink 1 frames" in x and " 0 MAVLink 1" not in x for x in log.notes)
    res = _metrics(path)
    assert abs(res["metrics"]["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL


def test_detection_is_by_content_not_by_name(flight, tmp_path):
    path, res = flight
    misnamed = tmp_path / "flight.bin"  # DataFlash's extension
    misnamed.write_bytes(path.read_bytes())
    assert detect_format(misnamed) == "tlog"
    log = open_log(misnamed)
    assert any("read as tlog" in n for n in log.notes)
    assert _metrics(misnamed)["metrics"]["distance_m"] == pytest.approx(res["metrics"]["distance_m"])
    noise = tmp_path / "noise.tlog"
    noise.write_bytes(random.Random(1).randbytes(50_000))
    with pytest.raises(UnknownFormatError):
        detect_format(noise)
    # a plausible prefix and magic, but the frame's length leads nowhere: not a tlog either
    fake = tmp_path / "fake.tlog"
    fake.write_bytes(struct.pack(">Q", EPOCH_AT_BOOT_US) + b"\xfd\x09" + random.Random(2).randbytes(300))
    with pytest.raises(UnknownFormatError):
        detect_format(fake)


def _frames_of(path):
    data = path.read_bytes()
    out, pos = [], 0
    while pos < len(data):
        n = data[pos + 9]
        size = 8 + (8 + n if data[pos + 8] == 0xFE else 12 + n)
        out.append((pos, size))
        pos += size
    return data, out


def test_a_flipped_crc_is_skipped_with_one_counted_warning(flight, tmp_path):
    path, _ = flight
    data, frames = _frames_of(path)
    bad = bytearray(data)
    for k in (100, 2000, 5000):
        pos, size = frames[k]
        bad[pos + size - 1] ^= 0xFF  # the CRC's high byte
    p = tmp_path / "crc.tlog"
    p.write_bytes(bytes(bad))
    log = open_log(p)
    n = sum(1 for _ in log.messages())
    assert n == len(frames) - 3
    assert [w for w in log.warnings if "CRC" in w] == ["3 frames failed their CRC check: skipped"]
    assert any("sequence numbers skip 2 frames" in n for n in log.notes), log.notes  # the third: the GCS's
    assert abs(_metrics(p)["metrics"]["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL


def test_damage_and_a_truncated_end_are_skipped_with_a_warning(flight, tmp_path):
    path, _ = flight
    data, frames = _frames_of(path)
    pos_a, size_a = frames[1000]
    pos_b, size_b = frames[3000]
    garbage = random.Random(3).randbytes(777)
    # a frame cut short in the middle (its last 5 bytes lost), 777 bytes of garbage, and a cut at the end
    damaged = (data[:pos_a + size_a - 5] + data[pos_a + size_a:pos_b] + garbage + data[pos_b:-7])
    p = tmp_path / "damaged.tlog"
    p.write_bytes(damaged)
    log = open_log(p)
    n = sum(1 for _ in log.messages())
    assert len(frames) - 3 <= n <= len(frames) - 2  # the cut frame, the last one (and at most one neighbour)
    assert any(w.startswith("damaged data:") for w in log.warnings), log.warnings
    assert any("cut short" in w for w in log.warnings), log.warnings
    assert abs(_metrics(p)["metrics"]["distance_m"] - TRUTH_TD_M) / TRUTH_TD_M < TD_TOL


def test_garbage_before_the_first_good_record_after_a_good_start(flight, tmp_path):
    """A long stretch of zeros (a file system's hole) inside the log: read on after it."""
    path, _ = flight
    data, frames = _frames_of(path)
    pos, _ = frames[500]
    p = tmp_path / "hole.tlog"
    p.write_bytes(data[:pos] + bytes(3 << 20) + data[pos:])
    log = open_log(p)
    n = sum(1 for _ in log.messages())
    assert n == len(frames)
    assert any(f"damaged data: {3 << 20} bytes" in w for w in log.warnings), log.warnings


def test_pymavlink_reads_the_same_messages(flight):
    from pymavlink import mavutil

    path, _ = flight
    ref = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    counts, lpn_ref, stamps = {}, [], []
    while True:
        m = ref.recv_match()
        if m is None:
            break
        stamps.append(m._timestamp)
        key = (m.get_type(), m.get_srcSystem(), m.get_srcComponent())
        counts[key] = counts.get(key, 0) + 1
        if m.get_type() == "LOCAL_POSITION_NED":
            lpn_ref.append((m.x, m.y, m.z, m.vx, m.vy, m.vz))
    log = open_log(path)
    lpn = [(d["x"], d["y"], d["z"], d["vx"], d["vy"], d["vz"]) for ch, _, d in log.messages()
           if ch.topic == "LOCAL_POSITION_NED"]
    ours = {(c.type_name.partition("/")[2], c.key[1], c.key[2]): c.count for c in log.channels.values()}
    assert ours == counts
    assert lpn == lpn_ref
    # the log's span: from its zero (the first record) to its last message, as pymavlink's tlog times span it
    span = (max(c.last_ns for c in log.channels.values()) - log.start_ns) * 1e-9
    assert span == pytest.approx(max(stamps) - min(stamps), abs=0.05)


def test_statustext_and_parameters(tmp_path):
    path = tmp_path / "text.tlog"
    int_as_float = struct.unpack("<f", struct.pack("<i", 6))[0]  # PX4 sends integers bytewise
    write_tlog(path, statustext=[(0, "EMERGENCY: Accelerometer sensor #0 failure"), (6, "Takeoff detected")],
               params={0: [("BAT1_CAPACITY", 5000.0, 9), ("BAT1_N_CELLS", int_as_float, 6)],
                       1500: [("BAT1_CAPACITY", 5000.0, 9), ("BAT1_CAPACITY", 4500.0, 9)]})
    log = open_log(path)
    for _ in log.messages():
        pass
    assert [(lvl, txt) for _, lvl, txt in log.log_messages] == [
        ("EMERGENCY", "EMERGENCY: Accelerometer sensor #0 failure"), ("INFO", "Takeoff detected")]
    assert abs(log.log_messages[0][0] - 2_000_000_000) < 25_000_000  # at t = 2 s, the autopilot's clock
    assert log.params == {"BAT1_CAPACITY": 5000.0, "BAT1_N_CELLS": 6}
    assert list(log.param_changes) == ["BAT1_CAPACITY"]
    assert [v for _, v in log.param_changes["BAT1_CAPACITY"]] == [4500.0]


def test_the_limits_bound_it(flight):
    path, _ = flight
    log = open_log(path, Limits(records=500))
    assert sum(1 for _ in log.messages()) == 500
    assert any("records=500" in w for w in log.warnings)
    log = open_log(path, Limits(channels=3))
    for _ in log.messages():
        pass
    assert len(log.channels) == 3 and log.channels_skipped > 0
    assert any("channels=3" in w for w in log.warnings)


def test_an_empty_or_one_record_log(tmp_path, flight):
    path, _ = flight
    data, frames = _frames_of(path)
    one = tmp_path / "one.tlog"
    one.write_bytes(data[:frames[0][1]])
    assert detect_format(one) == "tlog"
    log = open_log(one)
    assert sum(1 for _ in log.messages()) == 1
    res = analyze_file(str(one), AnalyzeOptions())
    assert res.get("error")  # one ATTITUDE: no position, said
    os.truncate(one, frames[0][1] - 3)
    with pytest.raises(UnknownFormatError):
        detect_format(one)


def _write_records(path, records):
    with open(path, "wb") as f:
        for t_s, link, msg in records:
            f.write(struct.pack(">Q", EPOCH_AT_BOOT_US + int(round(t_s * 1e6))) + bytes(msg.pack(link)))
            link.seq = (link.seq + 1) % 256


def test_other_clocks_a_reboot_and_no_heartbeat(tmp_path):
    """A stamp on another clock (a GPS time_usec in Unix time, a sensor's time_usec far off) is not taken for the
    autopilot's: that message gets its tlog time on the autopilot's clock; a reboot (time_boot_ms restarting) is
    warned about; without an autopilot HEARTBEAT the first source of the vehicle's state is the vehicle."""
    ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = []
    for i in range(200):
        t = 100.0 + i * 0.1  # the autopilot booted 100 s before the recording began
        boot_ms = int(round((t if i < 150 else t - 114.0) * 1000))  # rebooted at the 150th frame
        recs.append((t, ap, mav2.MAVLink_attitude_message(boot_ms, 0, 0, 0.5, 0, 0, 0)))
        recs.append((t, ap, mav2.MAVLink_gps_raw_int_message(1_700_000_000_000_000 + i, 3, 0, 0, 0, 0, 0, 0, 0, 10)))
        recs.append((t, ap, mav2.MAVLink_scaled_pressure_message(123_456_789, 1000.0, 0.0, 2000)))
    path = tmp_path / "clocks.tlog"
    _write_records(path, recs)
    log = open_log(path)
    times = {}
    for ch, t, _ in log.messages():
        times.setdefault(ch.topic, []).append(t * 1e-9)
    assert log.vehicle == (1, 1) and any("taken as the vehicle" in n for n in log.notes)
    att, gps, baro = (np.array(times[k]) for k in ("ATTITUDE", "GPS_RAW_INT", "SCALED_PRESSURE"))
    assert np.allclose(gps[:150], att[:150], atol=1e-3)  # on the autopilot's clock, not 1.7e9 s
    assert np.allclose(baro[:150], att[:150], atol=1e-3)  # 123456 s is no time of this flight
    assert any("not on the autopilot's boot clock" in n and "SCALED_PRESSURE" in n for n in log.notes)
    assert any("went back 1 time" in w for w in log.warnings)
    assert att[150] == pytest.approx(1.0, abs=1e-3) and np.allclose(gps[150:], att[150:], atol=1e-3)


def test_a_log_without_stamps_is_timed_by_the_tlog(tmp_path):
    ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = [(i * 0.2, ap, mav2.MAVLink_sys_status_message(0, 0, 0, 0, 16000, 500, 90, 0, 0, 0, 0, 0, 0))
            for i in range(50)]
    recs[0:0] = [(0.0, ap, mav2.MAVLink_heartbeat_message(2, 3, 0, 5, 4, 3))]
    path = tmp_path / "nostamp.tlog"
    _write_records(path, recs)
    log = open_log(path)
    t = [t for ch, t, _ in log.messages() if ch.topic == "SYS_STATUS"]
    assert t[0] == EPOCH_AT_BOOT_US * 1000 and log.start_ns == EPOCH_AT_BOOT_US * 1000
    assert "receive" in log.time_label and log.autopilot == 3


def test_a_simulated_flight_through_the_tlog_writer_reads_as_its_ulog(tmp_path):
    """quadpath.io.tlog_writer.record_to_tlog and record_to_ulog of one simulated flight: the same distance, airborne
    time and charge (the writers' own frames, both read back by quadpath's readers); pymavlink reads the tlog."""
    from _analyze_helpers import kinematic_flight
    from pymavlink import mavutil
    from quadpath.io.autopilot_writers import record_to_ulog
    from quadpath.io.tlog_writer import record_to_tlog

    _, rec = kinematic_flight("ellipse", 1.5, 0.02, 1500)
    tlog = record_to_tlog(rec, tmp_path / "sim.tlog")
    ulog = record_to_ulog(rec, tmp_path / "sim.ulg")
    with pytest.raises(FileExistsError):
        record_to_tlog(rec, tmp_path / "sim.tlog")
    a, b = _metrics(tlog)["metrics"], _metrics(ulog)["metrics"]
    assert a["distance_m"] == pytest.approx(b["distance_m"], rel=0.005)
    assert a["airborne_s"] == pytest.approx(b["airborne_s"], abs=0.05)
    assert a["energy_mah"] == pytest.approx(b["energy_mah"], rel=0.01)
    ref = mavutil.mavlink_connection(tlog, dialect="ardupilotmega")
    n = 0
    while ref.recv_match() is not None:
        n += 1
    log = open_log(tlog)
    assert sum(1 for _ in log.messages()) == n and not log.warnings


#: Corrupt-input cases (as test_analyze_faults.py; raise with QUADPATH_FAULT_CASES=N).
FAULT_CASES = int(os.environ.get("QUADPATH_FAULT_CASES", "40"))


def test_corrupt_tlogs_are_read_as_far_as_possible_without_crashing(tmp_path):
    """Truncated, flipped, zeroed and deleted bytes at random: every case is read to its end (bounded), never
    crashes the analyzer, and damage is never silent (but for a cut between two records: a shorter log)."""
    from _analyze_helpers import kinematic_flight
    from quadpath.io.tlog_writer import record_to_tlog
    from test_analyze_faults import ALLOWED, _mutate

    _, rec = kinematic_flight("ellipse", 1.5, 0.05, 400)
    path = tmp_path / "base.tlog"
    record_to_tlog(rec, path)
    data = path.read_bytes()
    frames = _frames_of(path)[1]
    boundaries = {pos for pos, _ in frames} | {len(data)}
    codes = {}
    for seed in range(FAULT_CASES):
        bad, what = _mutate(data, np.random.default_rng(seed))
        f = tmp_path / f"case{seed}.tlog"
        f.write_bytes(bad)
        r = analyze_file(str(f), AnalyzeOptions())
        assert r["exit_code"] in ALLOWED, f"seed {seed} ({what}): {r.get('error')}"
        if r["exit_code"] == 0:
            assert r["summary"]["messages"] <= len(frames), what
            clean_cut = what.startswith("truncated") and len(bad) in boundaries
            if r["summary"]["messages"] < len(frames) and not clean_cut:  # said: damage, or the sequence gaps
                assert r["warnings"] or any("sequence numbers skip" in n for n in r["notes"]), \
                    f"seed {seed} ({what}): frames lost without a word"
        codes[r["exit_code"]] = codes.get(r["exit_code"], 0) + 1
        f.unlink()
    assert codes.get(0, 0) >= FAULT_CASES // 2, codes  # most damage leaves a readable flight


def test_global_position_int_before_a_fix_is_no_position():
    """lat = lon = 0 (ArduPilot before its EKF has an origin) is no position, not a point 5000 km away."""
    get = dict(known_mapping("mavlink/GLOBAL_POSITION_INT", "GLOBAL_POSITION_INT"))
    before = {"lat": 0, "lon": 0, "relative_alt": 0, "_lat0": 47.3977, "_lon0": 8.5456}
    assert math.isnan(get["x"](before)) and math.isnan(get["y"](before))
    north = dict(before, lat=int(round((47.3977 + math.degrees(10.0 / 6_378_137.0)) * 1e7)), lon=85_456_000,
                 relative_alt=2500)
    assert get["x"](north) == pytest.approx(0.0, abs=0.02) and get["y"](north) == pytest.approx(10.0, abs=0.05)
    assert get["z"](north) == 2.5


@pytest.mark.parametrize("main,sub,px4,nav", [(4, 3, "AUTO.LOITER", "Hold"), (4, 2, "AUTO.TAKEOFF", "Takeoff"),
                                              (4, 5, "AUTO.RTL", "Return"), (6, 0, "OFFBOARD", "Offboard"),
                                              (3, 0, "POSCTL", "Position"), (3, 1, "POSCTL.ORBIT", "Orbit"),
                                              (2, 0, "ALTCTL", "Altitude"), (7, 0, "STABILIZED", "Stabilized")])
def test_px4_custom_modes_have_one_table_with_both_names(main, sub, px4, nav):
    from quadpath.analysis.autopilot import mode_name, px4_custom_mode_name
    from quadpath.onboard.fly import px4_mode_name

    cm = main << 16 | sub << 24
    assert px4_mode_name(cm) == px4_custom_mode_name(cm, px4_names=True) == px4
    assert mode_name("mavlink/HEARTBEAT", cm) == nav
    assert mode_name("mavlink/HEARTBEAT", 5) == "LOITER"  # below 65536: an ArduCopter mode number


def test_arducopter_parameters_are_cast_not_bytewise(tmp_path):
    ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    recs = [(0.0, ap, mav2.MAVLink_heartbeat_message(2, 3, 0, 5, 4, 3)),
            (0.1, ap, mav2.MAVLink_attitude_message(100, 0, 0, 0, 0, 0, 0)),
            (0.2, ap, mav2.MAVLink_param_value_message(b"BATT_CAPACITY", 5200.0, 9, 2, 0)),
            (0.3, ap, mav2.MAVLink_param_value_message(b"BATT_MONITOR", 4.0, 2, 2, 1)),
            (0.4, ap, mav2.MAVLink_statustext_message(4, b"PreArm: Battery below minimum arming voltage"))]
    path = tmp_path / "ap.tlog"
    _write_records(path, recs)
    log = open_log(path)
    for _ in log.messages():
        pass
    assert log.params == {"BATT_CAPACITY": 5200.0, "BATT_MONITOR": 4}
    assert log.log_messages == [(400_000_000, "WARNING", "PreArm: Battery below minimum arming voltage")]
