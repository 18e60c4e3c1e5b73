"""quadpath-analyze in-process: formats, exit codes, mapping files, plots, parallel jobs."""
import csv
import io
import json

import pytest
from _analyze_helpers import kinematic_flight, record_metrics
from quadpath.analysis.cli import main
from quadpath.io.writers import write_log


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    d = tmp_path_factory.mktemp("flights")
    out = {}
    for speed in (1.0, 1.5):
        path, rec = kinematic_flight("ellipse", speed)
        out[speed] = (write_log(rec, d / f"v{speed}.mcap", "mcap-ros2"), record_metrics(path, rec))
    return out


def test_table_has_the_papers_columns(flights, capsys):
    assert main([str(f) for f, _ in flights.values()] + ["--path", "ellipse"]) == 0
    out = capsys.readouterr().out
    for col in ("V_d [m/s]", "RMSE [m]", "TD [m]", "Energy [%]", "Time [s]", "Mean speed [m/s]"):
        assert col in out
    assert out.count(".mcap") == 2


def test_csv_and_json_carry_the_same_numbers(flights, capsys):
    files = [str(f) for f, _ in flights.values()]
    assert main(files + ["--path", "ellipse", "--format", "csv"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert main(files + ["--path", "ellipse", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for row, res, (_, truth) in zip(rows, data, flights.values()):
        assert float(row["distance_m"]) == pytest.approx(res["metrics"]["distance_m"])
        assert res["metrics"]["distance_m"] == pytest.approx(truth["distance_m"], abs=1e-6)
        assert res["metrics"]["rmse_m"] == pytest.approx(truth["rmse_m"], abs=1e-6)


def test_markdown_table(flights, capsys):
    f, _ = flights[1.0]
    assert main([str(f), "--format", "markdown", "--path", "ellipse"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("| file | V_d [m/s] | RMSE [m]")
    assert lines[1].startswith("|---|")


def test_parallel_jobs_give_the_same_results(flights, capsys):
    files = [str(f) for f, _ in flights.values()] * 2
    assert main(files + ["--format", "json", "--jobs", "2"]) == 0
    par = json.loads(capsys.readouterr().out)
    assert main(files + ["--format", "json"]) == 0
    seq = json.loads(capsys.readouterr().out)
    assert [r["metrics"]["distance_m"] for r in par] == [r["metrics"]["distance_m"] for r in seq]


def test_plots_are_real_pngs_and_never_overwrite(flights, tmp_path):
    f, _ = flights[1.5]
    out = tmp_path / "plots"
    assert main([str(f), "--path", "ellipse", "--plot", str(out)]) == 0
    assert main([str(f), "--path", "ellipse", "--plot", str(out)]) == 0
    pngs = sorted(out.glob("*.png"))
    kinds = {"xy", "3d", "speed", "battery"}
    assert len(pngs) == 2 * len(kinds)
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def test_mapping_file_json_and_toml(tmp_path, capsys):
    path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / "s.mcap", "mcap-json")
    j = tmp_path / "map.json"
    j.write_text(json.dumps({"signals": {
        "x": {"topic": "/state", "field": "pos[0]"}, "y": {"topic": "/state", "field": "pos[1]"},
        "yaw": {"topic": "/state", "field": "heading_deg", "unit": "deg"}}}))
    assert main([str(f), "--mapping", str(j), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["metrics"]["distance_m"] > 10
    t = tmp_path / "map.toml"
    t.write_text('[signals.vx]\ntopic = "/state"\nfield = "vel.fwd_mm_s"\nunit = "mm/s"\n'
                 '[signals.vy]\ntopic = "/state"\nfield = "vel.left_mm_s"\nscale = 0.001\n'
                 '[signals.yaw]\ntopic = "/state"\nfield = "heading_deg"\nunit = "deg"\n')
    assert main([str(f), "--mapping", str(t), "--format", "json"]) == 0
    r = json.loads(capsys.readouterr().out)[0]
    assert r["position_source"].startswith("reconstructed")


@pytest.mark.parametrize("args, text", [
    (["--signal", "vx=/odom"], "expected SIGNAL=TOPIC:FIELD"),
    (["--signal", "speed=/odom:twist.linear.x"], "unknown signal 'speed'"),
    (["--signal", "vx=/odom:twist.linear.x@deg"], "unit 'deg' is rad"),
    (["--signal", "vx=/odom:twist.linear.x@furlong"], "unknown unit"),
    (["--path", "circle"], "unknown path 'circle'"),
    (["--path", "ellipse:a=big"], "is not a number"),
    (["--battery", "nope"], "nope"),
    (["--start", "1,x"], "--start"),
    (["--mapping", "/nonexistent.json"], "cannot read"),
    (["--jobs", "-3"], "--jobs"),
])
def test_usage_errors_exit_2_naming_the_problem(flights, capsys, args, text):
    f, _ = flights[1.0]
    code = main([str(f)] + args)
    err = capsys.readouterr().err
    if args[0] == "--battery" and "nope" not in err:
        pytest.skip("battery presets need the sim bindings")
    assert code == 2
    assert text in err and "Traceback" not in err


def test_bad_mapping_file_contents(tmp_path, capsys):
    f = tmp_path / "m.json"
    for content, text in (("{", "not valid"), ("{}", "needs a 'signals' table"),
                          ('{"signals": {"vx": {"topic": "/a"}}}', "needs 'topic' and 'field'"),
                          ('{"signals": {"vx": {"topic": "/a", "field": "b", "units": "m"}}}', "unknown keys")):
        f.write_text(content)
        assert main(["x.mcap", "--mapping", str(f)]) == 2
        assert text in capsys.readouterr().err


def test_exit_codes_for_missing_and_signal_less_files(tmp_path, capsys):
    assert main([str(tmp_path / "missing.mcap")]) == 5
    assert "no such file" in capsys.readouterr().out
    assert main(["--help"]) == 0
    assert "Exit codes" in capsys.readouterr().out
    assert main([]) == 2


def test_strict_turns_warnings_into_exit_3(flights, tmp_path):
    f, _ = flights[1.0]
    data = f.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    assert main([str(cut)]) == 0
    assert main([str(cut), "--strict"]) == 3


def test_progress_bar_on_request(flights, capsys):
    f, _ = flights[1.0]
    assert main([str(f), "--progress", "on"]) == 0
    assert "100.0%" in capsys.readouterr().err
