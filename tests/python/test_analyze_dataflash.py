"""ArduPilot DataFlash round trips: .bin (FMT records and ArduPilot's own layouts of XKF1/POS/ATT/BAT/MODE) and
the text .log form are written here, read back by pymavlink's DFReader itself, and analysed: frames, distance,
modes, energy and its cross-check, instances."""
import math

import numpy as np
import pytest
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.io import open_log
from quadpath.io.autopilot_writers import write_dataflash

DFReader = pytest.importorskip("pymavlink.DFReader")

R, W, T, DT = 5.0, 0.3, 60.0, 0.02  # a 5 m circle flown counter-clockwise (ENU) at 1.5 m/s
LAT0, LON0 = 47.3977, 8.5456


def circle_messages(with_pos=False):
    t = np.arange(0.0, T, DT)
    e, n = R * np.cos(W * t), R * np.sin(W * t)
    ve, vn = -R * W * np.sin(W * t), R * W * np.cos(W * t)
    yaw_enu = np.arctan2(vn, ve)
    heading = np.degrees(np.pi / 2 - yaw_enu) % 360.0  # clockwise from north
    up = np.clip(t - 2.0, 0.0, 2.0)  # climbs to 2 m from t = 2 s
    msgs = []
    for i in range(len(t)):
        us = int(1_000_000 + t[i] * 1e6)
        for core in (0, 1):
            msgs.append(("XKF1", dict(TimeUS=us, C=core, Roll=0.0, Pitch=0.0, Yaw=heading[i], VN=vn[i], VE=ve[i],
                                      VD=0.0, PN=n[i] + 0.1 * core, PE=e[i], PD=-up[i])))
        if i % 10 == 0:
            msgs.append(("ATT", dict(TimeUS=us, Yaw=heading[i])))
            msgs.append(("BAT", dict(TimeUS=us, Inst=0, Volt=16.0 - t[i] * 0.01, Curr=20.0,
                                     CurrTot=20.0 * t[i] / 3.6, EnrgTot=16.0 * 20.0 * t[i] / 3600.0, RemPct=100)))
            if with_pos:
                lat = LAT0 + np.degrees(n[i] / 6_371_008.8)
                lon = LON0 + np.degrees(e[i] / (6_371_008.8 * math.cos(math.radians(LAT0))))
                msgs.append(("POS", dict(TimeUS=us, Lat=lat, Lng=lon, Alt=400.0 + up[i], RelHomeAlt=up[i],
                                         RelOriginAlt=up[i])))
        if i in (0, 1000):
            mode = 5 if i == 0 else 3
            msgs.append(("MODE", dict(TimeUS=us, Mode=mode, ModeNum=mode, Rsn=1)))
    return t, up, msgs


@pytest.fixture(scope="module", params=["bin", "log"])
def flight(request, tmp_path_factory):
    f = tmp_path_factory.mktemp("df") / f"circle.{request.param}"
    t, up, msgs = circle_messages()
    write_dataflash(f, msgs, text=request.param == "log", instance_units={"XKF1": "C"})
    return f, t, up, msgs


def test_pymavlink_reads_back_what_was_written(flight):
    f, _t, _up, msgs = flight
    r = DFReader.DFReader_text(str(f)) if f.suffix == ".log" else DFReader.DFReader_binary(str(f))
    want = [d for name, d in msgs if name == "XKF1"][:50]
    got = []
    while len(got) < 50:
        m = r.recv_match(type="XKF1")
        assert m is not None
        got.append(m)
    for m, d in zip(got, want):
        assert m.TimeUS == d["TimeUS"] and m.C == d["C"]
        assert m.Yaw == pytest.approx(d["Yaw"], abs=0.006)  # centidegrees on disk
        for k in ("VN", "VE", "PN", "PE", "PD"):
            assert getattr(m, k) == pytest.approx(d[k], rel=1e-5, abs=1e-5)


def test_a_circle_analysed_in_rep103(flight):
    f, t, up, _ = flight
    r = analyze_file(str(f))
    assert r["exit_code"] == 0, r.get("error")
    m = r["metrics"]
    air = up > 0.2
    arc = R * W * (t[air][-1] - t[air][0])
    assert m["distance_m"] == pytest.approx(arc, rel=0.01)
    assert m["max_speed_mps"] == pytest.approx(R * W, rel=1e-3) and r["sources"]["speed"].startswith("logged velocity")
    assert r["drift"]["max_m"] < 0.02  # body velocities rotated back with the yaw: the NED -> ENU signs agree
    assert r["sources"]["position"] == "XKF1"  # core 0 first
    assert {c["topic"] for c in r["summary"]["channels"]} >= {"XKF1", "XKF1[1]", "ATT", "BAT", "MODE"}
    assert set(m["time_by_mode_s"]) == {"LOITER", "AUTO"}
    assert m["time_by_mode_s"]["AUTO"] == pytest.approx(t[-1] - t[1000], abs=0.1)
    assert m["energy_mah"] == pytest.approx(20.0 * (t[air][-1] - t[air][0]) / 3.6, rel=0.01)
    assert m["logged_mah"] == pytest.approx(m["energy_mah"], rel=0.01)
    assert "logged_wh" in m and m["energy_wh"] == pytest.approx(m["logged_wh"], rel=0.02)
    assert r["time_sources"]["XKF1"] == "message stamps (TimeUS)"


def test_yaw_counter_clockwise_from_east(flight):
    f, t, _up, msgs = flight
    log = open_log(f)
    from quadpath.analysis.extract import extract

    ex = extract(log)
    g = next(g for g in ex.groups if g.topic == "ATT")
    tt, cols = g.arrays()
    # flying counter-clockwise around the origin, heading = direction of motion: yaw = angle + 90 deg
    ang = W * (tt * 1e-9 - 1.0)
    want = np.angle(np.exp(1j * (ang + np.pi / 2)))
    assert np.allclose(np.angle(np.exp(1j * (cols["yaw"] - want))), 0.0, atol=2e-3)


def test_gps_positions_from_pos(tmp_path):
    f = tmp_path / "pos.bin"
    t, up, msgs = circle_messages(with_pos=True)
    write_dataflash(f, [(n, d) for n, d in msgs if n != "XKF1"])
    r = analyze_file(str(f))
    assert r["exit_code"] == 0, r.get("error")
    assert r["sources"]["position"] == "POS"
    air = up > 0.2
    assert r["metrics"]["distance_m"] == pytest.approx(R * W * (t[air][-1] - t[air][0]), rel=0.02)


def test_field_names_for_mapping_and_a_wrong_one(flight):
    f = flight[0]
    r = analyze_file(str(f), AnalyzeOptions(info=True))
    fields = {c["topic"]: [n for n, _ in c["fields"]] for c in r["summary"]["channels"]}
    assert {"TimeUS", "VN", "PE", "Yaw"} <= set(fields["XKF1"])
    from quadpath.analysis import parse_mapping

    bad = analyze_file(str(f), AnalyzeOptions(mapping=[parse_mapping("x=XKF1:PX")]))
    assert bad["exit_code"] == 2 and "no field 'PX'" in bad["error"] and "PN" in bad["error"]


# ---- the log's own clock, parameters and text messages (issue 19 items 3 and 8), bad text rows (issue 21) ----
EXTRA_FORMATS = {"PARM": (64, "QNff", "TimeUS,Name,Value,Default"), "MSG": (91, "QZ", "TimeUS,Message")}


def _params_flight(f, text, instance_units=None):
    t, _up, msgs = circle_messages()
    head = [("PARM", dict(TimeUS=400_000, Name="BATT_CAPACITY", Value=5000.0, Default=3300.0)),
            ("PARM", dict(TimeUS=400_010, Name="BATT_MONITOR", Value=4.0, Default=0.0)),
            ("MSG", dict(TimeUS=500_000, Message="ArduCopter V4.5.0 (a1b2c3d4)")),
            ("MSG", dict(TimeUS=600_000, Message="Error: Compass variance"))]
    later = [("PARM", dict(TimeUS=30_000_000, Name="BATT_CAPACITY", Value=5200.0, Default=3300.0)),
             ("MSG", dict(TimeUS=30_000_001, Message="Mission: 1 WP"))]
    at = next(i for i, (_, d) in enumerate(msgs) if d["TimeUS"] >= 30_000_000)
    write_dataflash(f, head + msgs[:at] + later + msgs[at:], text=text, formats=EXTRA_FORMATS,
                    instance_units=instance_units)


def _read(f):
    log = open_log(f)
    n = sum(1 for _ in log.iter_messages())
    return log, n


@pytest.mark.parametrize("fmtu", [False, True], ids=["no-fmtu", "fmtu"])
@pytest.mark.parametrize("text", [False, True], ids=["bin", "log"])
def test_zero_parameters_and_messages_as_pymavlink_reads_them(tmp_path, text, fmtu):
    f = tmp_path / ("p.log" if text else "p.bin")
    _params_flight(f, text, {"XKF1": "C"} if fmtu else None)
    log, _ = _read(f)
    r = DFReader.DFReader_text(str(f)) if text else DFReader.DFReader_binary(str(f))
    first_us, parms, texts = None, [], []
    while (m := r.recv_msg()) is not None:
        if first_us is None and "TimeUS" in m.fmt.colhash:
            first_us = m.TimeUS  # where pymavlink's clock counts from (init_clock's first_us_stamp)
        if m.get_type() == "PARM":
            parms.append((m.TimeUS, m.Name, m.Value, m.Default))
        elif m.get_type() == "MSG":
            texts.append((m.TimeUS, m.Message))
    # pymavlink counts from the first TimeUS (the writer stamps its FMTU as the first message), and so does the reader
    assert log.start_ns == first_us * 1000 == 400_000_000
    assert log.start_label == "first TimeUS of the log"
    assert log.params == {"BATT_CAPACITY": 5000.0, "BATT_MONITOR": 4.0}  # the first value of each name
    assert log.param_changes == {"BATT_CAPACITY": [(30_000_000_000, 5200.0)]}
    assert r.params == {"BATT_CAPACITY": 5200.0, "BATT_MONITOR": 4.0}  # pymavlink keeps the last value
    assert log.param_defaults == {n: d for _, n, _, d in parms} == r.param_defaults
    assert [(t, x) for t, _, x in log.log_messages] == [(us * 1000, x) for us, x in texts]
    assert [lv for _, lv, _ in log.log_messages] == ["INFO", "ERROR", "INFO"]


def test_a_text_row_with_nan_or_inf_in_an_integer_column_loses_that_row_not_the_file(tmp_path):
    good = tmp_path / "good.log"
    _params_flight(good, True, {"XKF1": "C"})
    lines = good.read_text().splitlines(True)
    xkf = [i for i, ln in enumerate(lines) if ln.startswith("XKF1, ")]
    bat = [i for i, ln in enumerate(lines) if ln.startswith("BAT, ")]
    bad_lines = list(lines)
    parts = bad_lines[xkf[100]].split(", ")
    parts[1] = "nan"  # TimeUS: uint64
    bad_lines[xkf[100]] = ", ".join(parts)
    parts = bad_lines[xkf[200]].split(", ")
    parts[2] = "inf"  # C, the EKF core: an integer column (and the instance)
    bad_lines[xkf[200]] = ", ".join(parts)
    parts = bad_lines[bat[5]].split(", ")
    parts[-3] = "nan"  # RemPct: uint8
    bad_lines[bat[5]] = ", ".join(parts)
    bad = tmp_path / "bad.log"
    bad.write_text("".join(bad_lines))
    want = {k: c.count for k, c in _read(good)[0].channels.items()}
    log, _ = _read(bad)
    got = {k: c.count for k, c in log.channels.items()}
    assert got[("XKF1", 0)] + got[("XKF1", 1)] == want[("XKF1", 0)] + want[("XKF1", 1)] - 2
    assert got[("BAT", 0)] == want[("BAT", 0)] - 1
    assert {k: v for k, v in got.items() if k[0] not in ("XKF1", "BAT")} == \
        {k: v for k, v in want.items() if k[0] not in ("XKF1", "BAT")}
    assert any("nan" in w for w in log.warnings) and any("inf" in w for w in log.warnings)
    r = analyze_file(str(bad))
    assert r["exit_code"] == 0, r.get("error")
    assert r["metrics"]["distance_m"] == pytest.approx(analyze_file(str(good))["metrics"]["distance_m"], rel=1e-3)
