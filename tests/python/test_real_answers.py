"""Right answers on real flights (issue 19 items 2-5, 7, 8): the log's own clock and pack, two labelled windows,
no impossible figure printed as a success, /tf frame selection, and the log's messages and parameters in --info.

Checked against what pyulog reads from the same real PX4 logs, and against flights constructed here."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _analyze_helpers import SAMPLES, kinematic_flight, needs_samples
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.analysis.cli import main as analyze_main
from quadpath.analysis.energy import EnergyOptions, cells_from_voltage

PX4 = SAMPLES / "px4"
ULOGS = sorted(PX4.glob("*.ulg")) if PX4.is_dir() else []
EXIT_IMPLAUSIBLE = 6


def _pyulog(path):
    pyulog = pytest.importorskip("pyulog")
    return pyulog.ULog(str(path))


# ---- the log's own clock (item 3) ----
@needs_samples
@pytest.mark.parametrize("path", ULOGS, ids=lambda p: p.name)
def test_ulog_zero_and_duration_are_pyulogs(path):
    u = _pyulog(path)
    r = analyze_file(str(path), AnalyzeOptions(info=True))
    s = r["summary"]
    assert s["duration_s"] == pytest.approx((u.last_timestamp - u.start_timestamp) * 1e-6, abs=0.1)
    assert "start_timestamp" in s["zero"] or "start" in s["zero"]


@needs_samples
def test_from_and_mode_segments_count_from_pyulogs_start():
    path = PX4 / "battery_brownout.ulg"
    u = _pyulog(path)
    r = analyze_file(str(path))
    assert r["exit_code"] == 0, r.get("error")
    status = u.get_dataset("vehicle_status")
    t = (status.data["timestamp"].astype(np.int64) - int(u.start_timestamp)) * 1e-6
    nav = status.data["nav_state"]
    first_change = t[np.flatnonzero(np.diff(nav) != 0)[0] + 1] if np.any(np.diff(nav) != 0) else None
    segs = r["mode_segments"]
    assert segs[0][0] == pytest.approx(t[0], abs=1e-3)
    if first_change is not None:
        assert segs[1][0] == pytest.approx(first_change, abs=1e-3)
    land = u.get_dataset("vehicle_land_detected")
    tl = (land.data["timestamp"].astype(np.int64) - int(u.start_timestamp)) * 1e-6
    airborne = tl[land.data["landed"] == 0]
    assert r["metrics"]["airborne_from_s"] == pytest.approx(airborne[0], abs=0.2)
    # --from counts from the same zero: a window from the first airborne second on keeps the take-off
    r2 = analyze_file(str(path), AnalyzeOptions(flight=__import__("quadpath").analysis.FlightOptions(
        t_from=float(airborne[0]) + 10.0)))
    assert r2["metrics"]["airborne_from_s"] >= airborne[0] + 10.0 - 0.2


# ---- the pack from the log (item 2) ----
@needs_samples
@pytest.mark.parametrize("path", ULOGS, ids=lambda p: p.name)
def test_no_percent_against_a_pack_the_log_does_not_know(path):
    u = _pyulog(path)
    cap = u.initial_parameters.get("BAT1_CAPACITY", u.initial_parameters.get("BAT_CAPACITY"))
    r = analyze_file(str(path))
    m = r["metrics"]
    if cap is not None and cap <= 0:
        assert math.isnan(m["energy_soc_pct"]), m
        assert "capacity is unknown" in m["soc_note"]
        assert "ardrone" not in m["pack"]
    cells = u.initial_parameters.get("BAT1_N_CELLS", u.initial_parameters.get("BAT_N_CELLS"))
    if cells and cells > 0:
        assert m["pack_cells"] == cells


@needs_samples
def test_a_given_pack_gives_the_percent_of_its_capacity():
    r = analyze_file(str(PX4 / "motor_failure.ulg"), AnalyzeOptions(energy=EnergyOptions(battery="6s5000")))
    m = r["metrics"]
    assert m["energy_soc_pct"] == pytest.approx(100.0 * m["energy_mah"] / 5000.0, rel=1e-3)


@needs_samples
def test_the_whole_log_is_beside_the_airborne_window():
    """pyulog's own figures for the whole log (discharged_mah over the log, duration) stand beside the airborne
    span's, labelled."""
    path = PX4 / "motor_failure.ulg"
    u = _pyulog(path)
    bat = u.get_dataset("battery_status").data
    r = analyze_file(str(path))
    m = r["metrics"]
    assert m["log_logged_mah"] == pytest.approx(float(bat["discharged_mah"][-1] - bat["discharged_mah"][0]),
                                                rel=1e-6)
    assert m["log_duration_s"] == pytest.approx((u.last_timestamp - u.start_timestamp) * 1e-6, abs=0.1)
    assert m["airborne_s"] < m["log_duration_s"]
    assert set(m["windows"]) == {"log", "airborne"}
    assert m["log_distance_m"] >= m["distance_m"]


@needs_samples
def test_a_jumping_remaining_is_not_turned_into_mah():
    r = analyze_file(str(PX4 / "sample_px4_events.ulg"), AnalyzeOptions(energy=EnergyOptions(source="soc")))
    m = r["metrics"]
    assert math.isnan(m["energy_mah"]) and "jumps" in m["energy_source"]


def test_cells_from_voltage():
    assert cells_from_voltage(4.1) == 1
    assert cells_from_voltage(12.4) == 3
    assert cells_from_voltage(16.6) == 4
    assert cells_from_voltage(24.9) == 6
    assert cells_from_voltage(0.05) is None


def test_a_pack_the_log_contradicts_is_never_the_default(tmp_path):
    """A 1S log (a Crazyflie's voltage) with no --battery: no % against the 3S default pack."""
    t = np.arange(0, 30, 0.01)
    p = np.column_stack([np.cos(0.5 * t), np.sin(0.5 * t), np.full(len(t), 0.5)])
    f = tmp_path / "cf.csv"
    np.savetxt(f, np.column_stack([t, p, 4.1 - 0.01 * t]), delimiter=",", header="time,x,y,z,battery_voltage",
               comments="")
    r = analyze_file(str(f))
    m = r["metrics"]
    assert m["pack_cells"] == 1 and m["pack"].startswith("1S") and "capacity unknown" in m["pack"]
    assert math.isnan(m["energy_soc_pct"])


# ---- plausibility (item 5) ----
def _jumped(rec, years: float = 10.0):
    """The record with its second half stamped ``years`` later (a clock jump: GPS time set mid-log)."""
    import copy

    r = copy.copy(rec)
    t = np.asarray(rec.t, dtype=float).copy()
    t[len(t) // 2:] += years * 365.25 * 86400.0
    r.t = t
    return r


def _blocked(rec):
    """The record with a block of positions 1000 km away."""
    import copy

    r = copy.copy(rec)
    p = np.asarray(rec.position, dtype=float).copy()
    n = len(p)
    p[n // 3: n // 3 + n // 10, 0] += 1e6
    r.position = p
    return r


def _write(rec, path, fmt):
    from quadpath.io.autopilot_writers import record_to_dataflash, record_to_ulog
    from quadpath.io.writers import write_log

    if fmt == "ulog":
        return record_to_ulog(rec, path.with_suffix(".ulg"))
    if fmt == "dataflash":
        return record_to_dataflash(rec, path.with_suffix(".bin"))
    if fmt == "csv":
        f = path.with_suffix(".csv")
        np.savetxt(f, np.column_stack([rec.t, rec.position, rec.voltage, rec.current]), delimiter=",",
                   header="time,x,y,z,voltage,current", comments="", fmt="%.6f")
        return f
    return write_log(rec, path.with_suffix(".mcap" if fmt.startswith("mcap") else ".lcm"), fmt)


@pytest.mark.parametrize("fmt", ["csv", "ulog", "dataflash", "mcap-ros2", "lcm"])
@pytest.mark.parametrize("damage", ["clock jump", "position block"])
def test_no_impossible_figure_exits_0(tmp_path, fmt, damage):
    _path, rec = kinematic_flight("ellipse", 1.5)
    bad = _jumped(rec) if damage == "clock jump" else _blocked(rec)
    f = _write(bad, tmp_path / "bad", fmt)
    r = analyze_file(str(f))
    m = r.get("metrics", {})
    from quadpath.analysis.plausibility import implausible

    if r["exit_code"] == 0:  # analysed: then every figure is one a vehicle can have
        assert not implausible(m), (m, r.get("warnings"))
        assert m["airborne_s"] < 86400 and (m.get("log_duration_s") or 0) < 86400
        assert not (m["mean_speed_mps"] > 100)
        assert not (m.get("energy_wh", 0) > 1e4)
    else:
        assert r["exit_code"] in (EXIT_IMPLAUSIBLE, 4), r.get("error")
        if r["exit_code"] == EXIT_IMPLAUSIBLE:
            assert r["implausible"]
            # --allow-implausible shows it, with the reasons as warnings
            r2 = analyze_file(str(f), AnalyzeOptions(allow_implausible=True))
            assert r2["exit_code"] == 0 and any("implausible" in w for w in r2["warnings"])


def test_a_clock_jump_analyses_the_largest_consistent_part(tmp_path):
    _path, rec = kinematic_flight("ellipse", 1.5)
    k = len(rec.t) * 3 // 5  # 60 % before the jump
    import copy

    bad = copy.copy(rec)
    t = np.asarray(rec.t, dtype=float).copy()
    t[k:] += 15 * 365.25 * 86400.0
    bad.t = t
    f = _write(bad, tmp_path / "jump", "ulog")
    r = analyze_file(str(f))
    assert r["exit_code"] == 0, (r.get("error"), r.get("implausible"))
    assert r["metrics"]["airborne_s"] == pytest.approx(rec.t[k - 1] - rec.t[0], abs=0.1)
    assert any("implausible timestamps" in w or "another clock" in w for w in r["warnings"])


def test_the_cli_exits_6_with_the_reason(tmp_path, capsys):
    _path, rec = kinematic_flight("ellipse", 1.5)
    f = _write(_blocked(rec), tmp_path / "blk", "csv")
    code = analyze_main([str(f)])
    out = capsys.readouterr().out
    assert code == EXIT_IMPLAUSIBLE and "implausible" in out and "mean speed" in out
    assert analyze_main([str(f), "--allow-implausible"]) == 0


# ---- /tf frame selection and the constant-signal note (item 7) ----
def _tf_bag(path):
    """An MCAP (ROS 2) with /tf carrying two frames: base_link in odom (a circle) and camera in base_link (fixed)."""
    from mcap_ros2.writer import Writer as Ros2Writer

    msgdef = ("geometry_msgs/TransformStamped[] transforms\n================================================================================\n"
              "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
              "geometry_msgs/Transform transform\n================================================================================\n"
              "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
              "================================================================================\n"
              "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
              "================================================================================\n"
              "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
              "================================================================================\n"
              "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
              "================================================================================\n"
              "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
    t0 = 1_700_000_000 * 10**9
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef("tf2_msgs/msg/TFMessage", msgdef)
        for i in range(1000):
            t = i * 0.02
            ns = t0 + int(t * 1e9)
            stamp = {"sec": ns // 10**9, "nanosec": ns % 10**9}
            yaw = 0.5 * t + np.pi / 2
            base = {"header": {"stamp": stamp, "frame_id": "odom"}, "child_frame_id": "base_link",
                    "transform": {"translation": {"x": 2 * math.cos(0.5 * t), "y": 2 * math.sin(0.5 * t), "z": 1.0},
                                  "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}}
            cam = {"header": {"stamp": stamp, "frame_id": "base_link"}, "child_frame_id": "camera",
                   "transform": {"translation": {"x": 0.1, "y": 0.0, "z": -0.05},
                                 "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}
            w.write_message("/tf", schema, {"transforms": [cam, base] if i % 2 else [base, cam]}, ns, ns)
        w.finish()
    return path


def test_tf_frame_selection(tmp_path):
    pytest.importorskip("mcap_ros2")
    from quadpath.analysis import FlightOptions

    f = _tf_bag(tmp_path / "tf.mcap")
    r = analyze_file(str(f))
    assert any("--tf" in n for n in r["notes"]), r["notes"]
    r = analyze_file(str(f), AnalyzeOptions(tf_frame=("base_link", "odom"), flight=FlightOptions(airborne_altitude=0.2)))
    assert r["exit_code"] == 0, r.get("error")
    truth = 0.5 * 2 * (999 * 0.02)  # omega R T
    assert r["metrics"]["distance_m"] == pytest.approx(truth, rel=0.01)
    assert r["metrics"]["mean_speed_mps"] == pytest.approx(1.0, rel=0.02)
    assert analyze_main([str(f), "--tf", "base_link:odom", "--format", "json"]) == 0
    r = analyze_file(str(f), AnalyzeOptions(tf_frame=("nosuch", None)))
    assert any("no transform" in n for n in r["notes"])


def test_a_constant_signal_names_no_missing_topic(tmp_path):
    from quadpath.analysis.signals import parse_mapping
    from quadpath.io.writers import write_log

    _path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / "f.mcap", "mcap-ros2")
    r = analyze_file(str(f), AnalyzeOptions(mapping=[parse_mapping("vz=0")]))
    assert not any("is not in this log" in n for n in r["notes"]), r["notes"]


# ---- --info: the log's messages and parameters (item 8) ----
@needs_samples
@pytest.mark.parametrize("path", ULOGS, ids=lambda p: p.name)
def test_info_lists_the_logs_messages_and_parameters(path, capsys):
    u = _pyulog(path)
    r = analyze_file(str(path), AnalyzeOptions(info=True))
    s = r["summary"]
    assert len(s["log_messages"]) == len(u.logged_messages)
    for mine, theirs in zip(s["log_messages"], u.logged_messages):
        clean = "".join(c if c.isprintable() else " " for c in theirs.message)
        assert mine["text"] == clean[:200] or mine["text"].endswith("...")
        assert mine["t_s"] == pytest.approx((theirs.timestamp - u.start_timestamp) * 1e-6, abs=1e-3)
    assert {p["name"] for p in s["params"]} == set(u.initial_parameters)
    changed = {p["name"] for p in s["params"] if p.get("changed")}
    assert changed == {name for _t, name, _v in u.changed_parameters if name in u.initial_parameters
                       and any(n == name for _tt, n, _vv in u.changed_parameters)} or changed <= \
        {name for _t, name, _v in u.changed_parameters}
    assert analyze_main([str(path), "--info"]) in (0, 4, 6)
    out = capsys.readouterr().out
    assert f"parameters ({len(u.initial_parameters)}" in out
    if u.logged_messages:
        assert u.logged_messages[0].message[:30].strip() in out


@needs_samples
def test_json_carries_the_windows_and_the_pack(capsys):
    assert analyze_main([str(PX4 / "motor_failure.ulg"), "--format", "json"]) == 0
    row = json.loads(capsys.readouterr().out)[0]["metrics"]
    for k in ("log_duration_s", "log_logged_mah", "airborne_s", "pack", "windows", "distance_method"):
        assert k in row
