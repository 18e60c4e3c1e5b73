"""PX4 ULog: quadpath's own reader against pyulog on the real logs of shared/samples/px4 (MANIFEST.md), and
the analysis of those flights: distance, airborne time, consumed mAh/Wh and their source, modes, the
0 V brownout pack, the ground-only logs, multi-instance topics and dropouts."""
import math

import numpy as np
import pytest
from _analyze_helpers import SAMPLES, needs_samples
from quadpath.analysis import AnalyzeOptions, EnergyOptions, FlightOptions, analyze_file
from quadpath.io import open_log

pyulog = pytest.importorskip("pyulog")
PX4 = SAMPLES / "px4"
FILES = ["motor_failure", "battery_brownout", "sample_log_small", "sample_px4_events", "sample_appended_multiple"]
pytestmark = needs_samples


def _ref(name, topics=None):
    u = pyulog.ULog(str(PX4 / f"{name}.ulg"), topics)
    return {(d.name, d.multi_id): d.data for d in u.data_list}, u


@pytest.mark.parametrize("name", FILES)
def test_every_topic_reads_as_pyulog_reads_it(name):
    ref, u = _ref(name)
    log = open_log(PX4 / f"{name}.ulg")
    rows = {}
    for ch, t, data in log.iter_messages():
        rows.setdefault(ch.key, []).append((t, data))
    assert set(rows) == set(ref)
    for key, got in rows.items():
        r = ref[key]
        assert len(got) == len(r["timestamp"]), key
        assert np.array_equal(np.array([t for t, _ in got]) // 1000, r["timestamp"].astype(np.int64)), key
        arr = np.frombuffer(b"".join(d for _, d in got), log.dtype_for(log.channels[key]))
        for field, typ in log.fields_of(log.channels[key]):
            if "[" in field or "." in field or typ.startswith("char"):
                continue
            a, b = arr[field], r[field]
            if b.dtype.kind == "f":
                assert np.array_equal(a, b, equal_nan=True), (key, field)
            else:  # pyulog reads bool as int8: the same bytes
                assert a.dtype.itemsize == b.dtype.itemsize, (key, field)
                assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), (key, field)
    assert log.start_us == u.start_timestamp
    assert len(log.dropouts) == len(u.dropouts)


def test_routing_yields_only_the_topics_asked_for_and_counts_every_one():
    log = open_log(PX4 / "motor_failure.ulg")
    seen = {ch.topic for ch, _, _ in log.iter_messages(topics=["battery_status"])}
    assert seen == {"battery_status"}
    assert log.channels[("vehicle_attitude", 0)].count == 1099  # counted, never yielded


def _airborne_mask(ref, t_pos):
    ld = ref[("vehicle_land_detected", 0)]
    i = np.clip(np.searchsorted(ld["timestamp"], t_pos, side="right") - 1, 0, len(ld["timestamp"]) - 1)
    return ld["landed"][i] == 0


def test_motor_failure_flight_figures_match_pyulog():
    """MANIFEST: 44 s, 39 s airborne; 90.2 m of 3-D steps; current integrated 609 mAh / 13.4 Wh over the log,
    discharged_mah 616. The analyzer's figures are over the airborne span, computed here from pyulog's
    arrays independently."""
    ref, _ = _ref("motor_failure")
    lp = ref[("vehicle_local_position", 0)]
    t = lp["timestamp"].astype(np.int64)
    air = _airborne_mask(ref, t)
    p = np.column_stack([lp["x"], lp["y"], lp["z"]]).astype(float)
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    both = air[:-1] & air[1:]
    ts = (t - t[0]) * 1e-6
    span = ts[air][0], ts[air][-1]
    bs = ref[("battery_status", 0)]
    tb = (bs["timestamp"].astype(np.int64) - t[0]) * 1e-6
    # the whole airborne span: the current and voltage interpolated at its ends (a 2 Hz battery_status would
    # otherwise lose up to 0.5 s at each end), as the analyzer counts it
    m = (tb > span[0]) & (tb < span[1])
    tw = np.concatenate([[span[0]], tb[m], [span[1]]])
    cur = np.interp(tw, tb, bs["current_a"].astype(float))
    volt = np.interp(tw, tb, bs["voltage_v"].astype(float))
    mah = np.trapezoid(cur, tw) / 3.6
    wh = np.trapezoid(volt * cur, tw) / 3600.0

    r = analyze_file(str(PX4 / "motor_failure.ulg"))
    assert r["exit_code"] == 0, r.get("error")
    mt = r["metrics"]
    assert mt["distance_m"] == pytest.approx(float(steps[both].sum()), rel=1e-5)
    assert mt["distance_m"] == pytest.approx(90.2, abs=0.5)  # MANIFEST (all samples: the ground steps are tiny)
    assert mt["airborne_s"] == pytest.approx(float(np.diff(ts)[both].sum()), rel=1e-9)
    assert mt["airborne_s"] == pytest.approx(39.0, abs=1.0)
    # the log's own 6S pack of unknown capacity (BAT_N_CELLS = 6, BAT_CAPACITY = -1), never the default 3S
    # preset: the log's own coulomb count, no % against a pack, and the analyzer says so
    assert "coulomb count" in mt["energy_source"] and mt["pack_cells"] == 6
    assert math.isnan(mt["energy_soc_pct"]) and "capacity is unknown" in mt["soc_note"]
    assert mt["energy_mah"] == pytest.approx(mah, rel=1e-3)
    assert mt["energy_wh"] == pytest.approx(wh, rel=1e-3)
    assert 0.9 * 609 < mt["energy_mah"] < 609 and 0.9 * 13.4 < mt["energy_wh"] < 13.4
    dm = np.interp(tw, tb, bs["discharged_mah"].astype(float))  # PX4's own counter at the same window's ends
    assert mt["logged_mah"] == pytest.approx(float(dm[-1] - dm[0]), rel=1e-6)
    assert abs(mt["mah_difference_pct"]) < 5.0  # coulomb count vs PX4's own: the cross-check
    assert mt["min_voltage_v"] == pytest.approx(float(bs["voltage_v"][m].min()), rel=1e-6)
    assert mt["max_current_a"] == pytest.approx(float(bs["current_a"][m].max()), rel=1e-6)
    assert set(mt["time_by_mode_s"]) <= {"Mission", "Return"} and mt["time_by_mode_s"]
    assert sum(mt["time_by_mode_s"].values()) == pytest.approx(mt["airborne_s"], rel=1e-9)
    assert {n for _, _, n in r["mode_segments"]} == {"Mission", "Return"}
    assert "position setpoints" in r["path"] and math.isfinite(mt["rmse_m"])
    assert r["time_sources"]["vehicle_local_position"] == "message timestamps (ULog timestamp)"
    # speeds from the logged velocity, within what this hexacopter flew (no differencing spikes)
    assert r["sources"]["speed"].startswith("logged velocity")
    v = np.hypot(np.hypot(lp["vx"], lp["vy"]), lp["vz"])[air]
    assert mt["max_speed_mps"] == pytest.approx(float(v.max()), rel=1e-5)


def test_a_battery_with_the_right_pack_runs_the_model():
    r = analyze_file(str(PX4 / "motor_failure.ulg"), AnalyzeOptions(energy=EnergyOptions(battery="6s5000")))
    mt = r["metrics"]
    assert mt["energy_source"].startswith("logged current through the battery model")
    assert 5.0 < mt["energy_soc_pct"] < 20.0  # ~600 mAh of 5000


def test_the_brownout_pack_reading_0_volts_gives_no_energy_and_says_why():
    r = analyze_file(str(PX4 / "battery_brownout.ulg"))
    assert r["exit_code"] == 0, r.get("error")
    mt = r["metrics"]
    assert mt["energy_source"].startswith("none:") and "0.00-0.13 V" in mt["energy_source"]
    assert "not a physical pack" in mt["energy_source"]
    for k in ("energy_wh", "energy_mah", "energy_soc_pct", "min_voltage_v", "mean_current_a"):
        assert math.isnan(mt[k]), k
    assert mt["distance_m"] > 5.0  # the flight itself is still analysed


@pytest.mark.parametrize("name", ["sample_log_small", "sample_appended_multiple"])
def test_ground_only_logs_give_no_distance_and_say_why(name):
    r = analyze_file(str(PX4 / f"{name}.ulg"))
    assert r["exit_code"] == 0, r.get("error")
    mt = r["metrics"]
    assert math.isnan(mt["distance_m"]) and math.isnan(mt["max_speed_mps"])
    assert "never valid" in mt["distance_note"] and "vehicle_local_position" in mt["distance_note"]
    if name == "sample_appended_multiple":  # no battery_status in it: no energy, and why
        assert mt["energy_source"].startswith("none: no electrical signal")


def test_multi_instance_topics_and_dropouts_are_reported():
    r = analyze_file(str(PX4 / "sample_log_small.ulg"))
    topics = {c["topic"] for c in r["summary"]["channels"]}
    assert {"battery_status", "battery_status[1]"} <= topics
    assert r["sources"]["voltage"] == "battery_status"  # instance 0 first
    assert any(n.startswith("battery_status: 2 instances") and "uses battery_status" in n for n in r["notes"])
    assert any("1 logging dropouts" in n for n in r["notes"])


def test_appended_data_is_read_at_its_offsets():
    ref, _ = _ref("sample_appended_multiple")
    log = open_log(PX4 / "sample_appended_multiple.ulg")
    n = sum(1 for _ in log.iter_messages())
    assert n == sum(len(d["timestamp"]) for d in ref.values())
    assert any("appended" in x for x in log.notes)


def test_a_window_cuts_the_analysed_span_and_is_stated():
    full = analyze_file(str(PX4 / "motor_failure.ulg"))["metrics"]
    r = analyze_file(str(PX4 / "motor_failure.ulg"), AnalyzeOptions(flight=FlightOptions(settle=10.0)))
    assert "10 s after take-off left out" in r["window"]
    assert r["metrics"]["airborne_s"] == pytest.approx(full["airborne_s"] - 10.0, abs=0.3)
    assert r["metrics"]["energy_mah"] < full["energy_mah"]


def test_a_written_ulog_reads_back_through_pyulog_and_analyses_as_flown(tmp_path):
    """quadpath's ULog writer (tests, corpus, benchmark) checked by pyulog; the analysis of a REP-103 flight
    written in PX4's NED frames gives back the flight's own figures."""
    from _analyze_helpers import kinematic_flight, record_metrics
    from quadpath.io.autopilot_writers import record_to_ulog

    path, rec = kinematic_flight("ellipse", 1.5, 0.02, 2000)
    f = tmp_path / "flight.ulg"
    record_to_ulog(rec, f)
    u = pyulog.ULog(str(f))
    assert not u.file_corruption
    lp = next(d.data for d in u.data_list if d.name == "vehicle_local_position")
    assert np.allclose(lp["x"], rec.position[:, 1], atol=1e-5) and np.allclose(lp["y"], rec.position[:, 0], atol=1e-5)
    assert np.allclose(lp["z"], -rec.position[:, 2], atol=1e-5)
    r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse"))
    assert r["exit_code"] == 0, r.get("error")
    want = record_metrics(path, rec)
    assert r["metrics"]["distance_m"] == pytest.approx(want["distance_m"], rel=1e-4)
    assert r["metrics"]["rmse_m"] == pytest.approx(want["rmse_m"], rel=1e-3)
    assert r["drift"]["max_m"] < 0.05  # NED velocities + heading back to REP-103 agree (a sign error: metres)


# ---- the log's own clock, parameters and text messages (issue 19 items 3 and 8) ----
def _log_read(path):
    log = open_log(path)
    for _ in log.iter_messages():
        pass
    return log


@pytest.mark.parametrize("name", FILES)
def test_the_zero_and_duration_are_pyulogs(name):
    """MANIFEST's table: start = the header's start_timestamp, duration = last_timestamp - start_timestamp."""
    u = pyulog.ULog(str(PX4 / f"{name}.ulg"))
    log = _log_read(PX4 / f"{name}.ulg")
    assert log.start_ns == u.start_timestamp * 1000
    assert "start_timestamp" in log.start_label
    last = max(c.last_ns for c in log.channels.values() if c.last_ns is not None)
    assert (last - log.start_ns) * 1e-9 == pytest.approx((u.last_timestamp - u.start_timestamp) * 1e-6, abs=0.1)


MANIFEST_DURATIONS = {"battery_brownout": 76.08, "motor_failure": 43.97, "sample_appended_multiple": 9.78,
                      "sample_log_small": 1174.06, "sample_px4_events": 31.14}


@pytest.mark.parametrize("name", FILES)
def test_the_duration_is_manifests(name):
    log = _log_read(PX4 / f"{name}.ulg")
    last = max(c.last_ns for c in log.channels.values() if c.last_ns is not None)
    assert (last - log.start_ns) * 1e-9 == pytest.approx(MANIFEST_DURATIONS[name], abs=0.01)


def _pyulog_messages(u):
    """pyulog's logged strings, untagged and tagged, as (t [ns], level, text) in file order per kind (the text
    as the reader keeps it: printable, bounded; a tab is a space)."""
    from quadpath.io.base import clip_text

    plain = [(m.timestamp * 1000, m.log_level_str(), clip_text(m.message)) for m in u.logged_messages]
    tagged = [(m.timestamp * 1000, m.log_level_str(), clip_text(m.message))
              for ms in u.logged_messages_tagged.values() for m in ms]
    return plain, tagged


@pytest.mark.parametrize("name", FILES)
def test_parameters_and_text_messages_are_pyulogs(name):
    u = pyulog.ULog(str(PX4 / f"{name}.ulg"))
    log = _log_read(PX4 / f"{name}.ulg")
    assert log.params == u.initial_parameters
    assert all(type(log.params[k]) is type(v) for k, v in u.initial_parameters.items())  # int stays int
    changes = sorted((t, k, v) for k, ch in log.param_changes.items() for t, v in ch)
    assert changes == sorted((t * 1000, k, v) for t, k, v in u.changed_parameters)
    want = dict(u.get_default_parameters(1))
    want.update(u.get_default_parameters(0))
    assert log.param_defaults == want
    plain, tagged = _pyulog_messages(u)
    assert sorted(log.log_messages) == sorted(plain + tagged)
    assert len(log.log_messages) == {"battery_brownout": 10, "motor_failure": 0, "sample_appended_multiple": 1,
                                     "sample_log_small": 3, "sample_px4_events": 18}[name]  # MANIFEST


def test_parameter_changes_defaults_and_tagged_messages_of_a_written_ulog_are_pyulogs(tmp_path):
    """A ULog made record by record (PX4's "ULog File Format"): parameters before and after the first
    subscription, a change after data (timed by the data before it), defaults of both kinds, a logged and a
    tagged string; pyulog reads the same file as the reference."""
    import struct

    from hostile_corpus import ULOG_HEADER, ulog_add, ulog_data, ulog_format, ulog_rec

    def param(name, value, default_bits=None):
        typ = "int32_t" if isinstance(value, int) else "float"
        key = f"{typ} {name}".encode()
        body = bytes([len(key)]) + key + struct.pack("<i" if typ == "int32_t" else "<f", value)
        return ulog_rec(b"Q", bytes([default_bits]) + body) if default_bits is not None else ulog_rec(b"P", body)

    head = ULOG_HEADER[:8] + struct.pack("<Q", 5_000_000)  # the header's start: 5 s after boot
    data = (head + ulog_format("t:uint64_t timestamp;float x;")
            + param("BAT1_N_CELLS", 6) + param("BAT1_CAPACITY", -1.0) + param("MPC_XY_VEL_MAX", 12.0)
            + param("BAT1_CAPACITY", 5000.0, 1) + param("MPC_XY_VEL_MAX", 10.0, 3)
            + ulog_add(0, "t")
            + ulog_rec(b"L", b"3" + struct.pack("<Q", 6_000_000) + b"EMERGENCY: Accelerometer sensor #0 failure")
            + b"".join(ulog_data(0, struct.pack("<Qf", 6_000_000 + 10_000 * i, float(i))) for i in range(50))
            + param("MPC_XY_VEL_MAX", 8.0) + param("BAT1_N_CELLS", 4)
            + ulog_rec(b"C", b"6" + struct.pack("<HQ", 7, 6_600_000) + b"mission started")
            + b"".join(ulog_data(0, struct.pack("<Qf", 6_500_000 + 10_000 * i, float(i))) for i in range(50)))
    f = tmp_path / "params.ulg"
    f.write_bytes(data)
    u = pyulog.ULog(str(f))
    log = _log_read(f)
    assert log.start_ns == 5_000_000_000
    assert log.params == u.initial_parameters == {"BAT1_N_CELLS": 6, "BAT1_CAPACITY": -1.0, "MPC_XY_VEL_MAX": 12.0}
    assert type(log.params["BAT1_N_CELLS"]) is int and type(log.params["BAT1_CAPACITY"]) is float
    # the changes come after the first 50 samples: timed by the latest data timestamp before them (6.49 s)
    assert [(t * 1000, k, v) for t, k, v in u.changed_parameters] == [
        (6_490_000_000, "MPC_XY_VEL_MAX", 8.0), (6_490_000_000, "BAT1_N_CELLS", 4)]
    assert log.param_changes == {"MPC_XY_VEL_MAX": [(6_490_000_000, 8.0)], "BAT1_N_CELLS": [(6_490_000_000, 4)]}
    assert log.param_defaults == {"BAT1_CAPACITY": 5000.0, "MPC_XY_VEL_MAX": 10.0}
    assert u.get_default_parameters(0) == {"BAT1_CAPACITY": 5000.0, "MPC_XY_VEL_MAX": 10.0}
    plain, tagged = _pyulog_messages(u)
    assert log.log_messages == plain + tagged == [
        (6_000_000_000, "ERROR", "EMERGENCY: Accelerometer sensor #0 failure"), (6_600_000_000, "INFO", "mission started")]
