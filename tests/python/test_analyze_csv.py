"""CSV flight logs: the Crazyflie flights of shared/samples/crazyflie/flown (no time column, 100 Hz),
a time column, constant signals and mapping files of --signal strings."""
import math

import numpy as np
import pytest
from _analyze_helpers import SAMPLES, needs_samples
from quadpath.analysis import AnalyzeOptions, EnergyOptions, analyze_file, load_mapping_file, parse_mapping
from quadpath.analysis.cli import main
from quadpath.errors import MappingError

FLOWN = SAMPLES / "crazyflie" / "flown"


@needs_samples
def test_a_crazyflie_flight_needs_its_rate_and_says_so():
    r = analyze_file(str(FLOWN / "Real_path_1.csv"))
    assert r["exit_code"] == 5 and "--rate" in r["error"]


@needs_samples
@pytest.mark.parametrize("n", [1, 7, 19])
def test_crazyflie_flights_at_100_hz(n):
    f = FLOWN / f"Real_path_{n}.csv"
    d = np.genfromtxt(f, delimiter=",", names=True)
    r = analyze_file(str(f), AnalyzeOptions(rate_hz=100.0))
    assert r["exit_code"] == 0, r.get("error")
    m = r["metrics"]
    assert r["summary"]["format"] == "csv"
    assert r["time_sources"]["csv"] == "row number at --rate 100 Hz (no time column)"
    assert m["duration_s"] == pytest.approx((len(d) - 1) / 100.0, abs=1e-6)
    assert r["sources"]["position"] == "csv" and r["sources"]["voltage"] == "csv"
    assert m["min_voltage_v"] >= float(np.min(d["battery_voltage"])) - 1e-9
    # distance: motion, not the 1 cm steps of the estimate summed (issue 19): below the raw sum of the 3-D steps
    # over z > 0.2 m (2.0-2.5x the waypoint polygon) and at least the polygon the vehicle flew through
    p = np.column_stack([d["x_estimate"], d["y_estimate"], d["z_estimate"]])
    air = p[:, 2] > 0.2
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    raw = float(steps[air[:-1] & air[1:]].sum())
    wp = np.loadtxt(SAMPLES / "crazyflie" / "planned" / f"Trajectories_{n}.csv", delimiter=",", skiprows=1)
    polygon = float(np.linalg.norm(np.diff(wp, axis=0), axis=1).sum())
    assert polygon <= m["distance_m"] <= 0.7 * raw
    assert m["distance_method"]["method"] == "smoothed" and m["distance_method"]["quantum_m"] == pytest.approx(0.01)
    assert m["max_speed_mps"] < 5.0  # a Crazyflie, not the 100 m/s of one-sample glitches differenced


@needs_samples
def test_the_crazyflie_pack_by_spec():
    r = analyze_file(str(FLOWN / "Real_path_1.csv"), AnalyzeOptions(rate_hz=100.0, energy=EnergyOptions(battery="1s240")))
    m = r["metrics"]
    assert m["energy_source"].startswith("logged voltage fitted by the battery model")
    assert 0.0 < m["energy_mah"] < 240.0


def test_a_time_column_and_a_constant_signal(tmp_path):
    f = tmp_path / "robot.csv"
    t = np.arange(0.0, 20.0, 0.05)
    with open(f, "w") as fh:
        fh.write("time,forward,heading_deg\n")
        for ti in t:
            fh.write(f"{ti:.3f},1.0,{(10 * ti) % 360:.4f}\n")
    mapping = [parse_mapping("vx=csv:forward"), parse_mapping("vy=0"), parse_mapping("yaw=csv:heading_deg@deg")]
    r = analyze_file(str(f), AnalyzeOptions(mapping=mapping))
    assert r["exit_code"] == 0, r.get("error")
    assert r["time_sources"]["csv"] == "time column 'time'"
    assert r["position_source"].startswith("reconstructed")
    assert r["metrics"]["distance_m"] == pytest.approx(t[-1] - t[0], rel=1e-3)


def test_constants_and_bad_mappings():
    assert parse_mapping("vy=0").constant == 0.0
    assert parse_mapping("vz=-5@cm/s").constant == pytest.approx(-0.05)
    with pytest.raises(MappingError, match="SIGNAL=NUMBER"):
        parse_mapping("vy=")
    with pytest.raises(MappingError, match="unknown signal"):
        parse_mapping("speed=1")


def test_mapping_files_take_the_signal_strings(tmp_path):
    txt = tmp_path / "map.txt"
    txt.write_text("# Crazyflie\nx=csv:x_estimate\ny=csv:y_estimate   # east\nvy=0\n")
    specs = load_mapping_file(txt)
    assert [(s.signal, s.topic, s.field) for s in specs[:2]] == [("x", "csv", "x_estimate"), ("y", "csv", "y_estimate")]
    assert specs[2].constant == 0.0
    js = tmp_path / "map.json"
    js.write_text('{"signals": {"vx": "/navdata:vx@mm/s", "vy": 0, "yaw": {"topic": "/navdata", "field": "rotZ", '
                  '"unit": "deg"}}}')
    s = {x.signal: x for x in load_mapping_file(js)}
    assert s["vx"].factor == pytest.approx(1e-3) and s["vy"].constant == 0.0 and s["yaw"].unit == "deg"
    bad = tmp_path / "bad.txt"
    bad.write_text("x=csv:x\nnonsense\n")
    with pytest.raises(MappingError, match="line 2"):
        load_mapping_file(bad)


def test_help_documents_the_mapping_syntax(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "SIGNAL=TOPIC:FIELD[@UNIT][*SCALE]" in out and "vy=0" in out and "--rate" in out and "--settle" in out


def test_a_csv_of_damaged_rows_still_gives_an_answer(tmp_path):
    f = tmp_path / "d.csv"
    f.write_text("time,x,y,z\n" + "".join(f"{i * 0.1:.1f},{i * 0.1:.1f},0,1\n" for i in range(100))
                 + "1,2\nabc,def,1,1\n")
    r = analyze_file(str(f))
    assert r["exit_code"] == 0 and any("fields where the header has 4" in w for w in r["warnings"])
    assert math.isfinite(r["metrics"]["distance_m"])


def test_battery_and_vehicle_specs_from_a_file(tmp_path):
    from quadpath.analysis.energy import battery_params, vehicle_params

    f = tmp_path / "pack.txt"
    f.write_text("# the Crazyflie's pack\n1s240\nr0 = 0.1\n")
    p = battery_params(f"@{f}")
    assert p.series_cells == 1 and p.capacity == pytest.approx(0.24) and p.r0 == pytest.approx(0.1)
    v, pw = vehicle_params("mass=0.027,max_thrust=0.6,rotor_radius=0.023")
    assert v.mass == pytest.approx(0.027) and pw.rotor_radius == pytest.approx(0.023)
    with pytest.raises(ValueError, match="mass"):
        vehicle_params("mass=-1")


# ---- the log's own zero (issue 19 item 3) ----
@pytest.mark.parametrize("column, factor", [("time", 1e9), ("time_ms", 1e6), ("timestamp_us", 1e3), ("time_ns", 1.0)])
def test_the_zero_is_the_first_rows_time(tmp_path, column, factor):
    from quadpath.io import open_log

    f = tmp_path / "t.csv"
    t0 = 12.5  # a log that starts 12.5 s after its clock's zero
    f.write_text(f"{column},x,y\n" + "".join(f"{(t0 + 0.01 * i) * 1e9 / factor:.3f},{0.1 * i},0\n" for i in range(100)))
    log = open_log(f)
    stamps = [t for _, t, _ in log.iter_messages()]
    assert log.start_ns == stamps[0] == pytest.approx(t0 * 1e9, abs=1e3)
    assert log.start_label == f"first row's time column {column!r}"


def test_a_csv_without_a_time_column_has_no_zero_of_its_own(tmp_path):
    from quadpath.io import open_log

    f = tmp_path / "n.csv"
    f.write_text("x,y\n" + "".join(f"{0.1 * i},0\n" for i in range(10)))
    log = open_log(f, options={"rate_hz": 100.0})
    assert [t for _, t, _ in log.iter_messages()][:2] == [0, 10_000_000]
    assert log.start_ns is None and log.start_label == ""
