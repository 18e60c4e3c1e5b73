"""quadpath.plan and quadpath-plan (issue 13, item 4): a mission flown in closed loop against the battery, the
reserve and the verdict; agreement with quadpath-experiments table4; refusal of a mission that empties the pack."""
import json
import math

import pytest

import quadpath as qp
from quadpath.errors import PlanError
from quadpath.sim import experiments as ex
from quadpath.sim.planner import main, soc_from_voltage


def test_the_papers_table4_setup_agrees_with_quadpath_experiments():
    # The same flight: Table IV's profile row (eq. (22), V_max = 2, 500 m of the ellipse, the paper's set-up).
    t4 = ex.table4(ex.ExperimentSetup(), constant_speed=1.5)
    row = next(r for r in t4.rows if r["vd"].startswith("f(Vmax=2"))
    p = qp.plan("ellipse", profile="eq22", vmax=2.0, distance=500.0, setup="paper", min_soc=0.0)
    assert p.consumed_soc * 100.0 == pytest.approx(row["energy"], rel=1e-9)
    assert p.energy_wh == pytest.approx(row["wh"], rel=1e-9)
    assert p.flight.metrics["rmse"] == pytest.approx(row["rmse"], rel=1e-9)
    assert p.distance == pytest.approx(500.0, abs=0.1)
    assert p.fits and p.verdict.startswith("FITS")
    # The constant row too.
    c = next(r for r in t4.rows if r["vd"] == "1.5 (paper's)")
    pc = qp.plan("ellipse", profile="constant", speed=1.5, distance=500.0, setup="paper", min_soc=0.0)
    assert pc.consumed_soc * 100.0 == pytest.approx(c["energy"], rel=1e-9)


def test_a_mission_that_empties_the_battery_is_refused_saying_where_the_reserve_is_crossed():
    p = qp.plan("ellipse", profile="eq22", vmax=2.0, distance=3000.0, setup="paper")
    assert not p.fits and not p.completed
    assert p.flight.stop_reason == "BatteryEmpty"
    c = p.crossing
    assert c is not None and c["limit"] in ("soc", "voltage")
    assert 0.0 < c["travelled"] < p.distance <= 3000.0
    assert 0.0 <= c["s"] < p.path.length and c["lap"] == int(c["travelled"] // p.path.length) + 1
    assert c["soc"] < 0.2 or c["voltage"] < p.min_voltage
    assert p.verdict.startswith("DOES NOT FIT") and "crossed at" in p.verdict and "short by" in p.verdict
    # It fits when the distance is short enough; the reserve in force is the one given.
    ok = qp.plan("ellipse", profile="eq22", vmax=2.0, distance=100.0, setup="paper")
    assert ok.fits and ok.crossing is None and ok.reserve_soc > 0.0 and "above the reserve" in ok.verdict
    tight = qp.plan("ellipse", profile="eq22", vmax=2.0, distance=100.0, setup="paper", min_soc=0.95)
    assert not tight.fits and tight.completed and tight.crossing is not None
    assert "short by" in tight.verdict


def test_start_voltage_start_soc_and_wind():
    b = qp.battery_preset("3s1050")
    v = 3 * qp.cell_open_circuit_voltage(b, 0.6)
    assert soc_from_voltage(b, v) == pytest.approx(0.6, abs=1e-6)
    p = qp.plan("ellipse", profile="constant", speed=1.0, laps=1, setup="default", start_voltage=v)
    assert p.start_soc == pytest.approx(0.6, abs=1e-6)
    assert p.final_soc < 0.6
    q = qp.plan("ellipse", profile="constant", speed=1.0, laps=1, setup="default", start_soc=0.6)
    assert q.final_soc == pytest.approx(p.final_soc, abs=1e-6)
    windy = qp.plan("ellipse", profile="constant", speed=1.0, laps=1, setup="default", start_soc=0.6,
                    wind=(3.0, 0.0))
    assert windy.wind == (3.0, 0.0, 0.0) and any("wind" in n for n in windy.notes)
    assert windy.energy_wh != pytest.approx(q.energy_wh, rel=1e-6)  # the wind changes the power drawn
    with pytest.raises(PlanError, match="outside the pack's resting range"):
        qp.plan("ellipse", start_voltage=20.0)
    with pytest.raises(PlanError, match="not both"):
        qp.plan("ellipse", start_soc=0.5, start_voltage=11.5)
    with pytest.raises(PlanError, match="mission 'nosuchshape'"):
        qp.plan("nosuchshape")
    with pytest.raises(PlanError, match="open path"):
        qp.plan("line:start=0,0,1,end=10,0,1", laps=2)


def test_an_open_waypoint_mission_is_flown_to_its_end_with_the_optimal_profile(tmp_path):
    f = tmp_path / "mission.csv"
    f.write_text("x,y,z\n0,0,1\n10,0,1\n10,8,1.5\n20,12,1.5\n")
    p = qp.plan(str(f), profile="optimal", setup="paper")
    assert p.completed and p.flight.stop_reason == "EndOfPath"
    assert p.profile.mode == qp.SpeedMode.Table and p.optimum is not None
    assert p.distance == pytest.approx(p.path.length, rel=0.15)
    d = p.to_dict()
    assert d["optimiser"]["time"] > 0 and json.dumps(d)


def test_cli_prints_the_verdict_writes_a_table_the_node_flies_and_never_overwrites(tmp_path, capsys):
    out = tmp_path / "profile.csv"
    code = main(["ellipse", "--setup", "paper", "--profile", "optimal", "--distance", "200", "--write-profile",
                 str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "FITS" in text and f"wrote {out}" in text
    for needle in ("time", "distance", "energy", "Wh", "mAh", "final", "% SOC", "reserve"):
        assert needle in text, needle
    table = qp.read_speed_table(out)
    ctl = qp.PathFollowingController(qp.paths.ellipse(), qp.ControllerConfig(profile=table))
    assert ctl.profile.params.mode == qp.SpeedMode.Table
    before = out.read_text()
    assert main(["ellipse", "--distance", "50", "--write-profile", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == before
    assert main(["ellipse", "--profile", "eq22", "--distance", "50", "--write-profile", str(out), "--force"]) == 0
    assert out.read_text() != before
    assert qp.read_speed_table(out).table_speed  # eq. (22) written as its per-point table


def test_cli_json_markdown_and_exit_codes(tmp_path, capsys):
    assert main(["ellipse", "--profile", "eq22", "--distance", "3000", "--format", "json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["fits"] is False and d["crossing"]["travelled"] > 0 and d["verdict"].startswith("DOES NOT FIT")
    assert main(["ellipse", "--profile", "constant", "--speed", "1.2", "--laps", "2", "--format", "markdown"]) == 0
    md = capsys.readouterr().out
    assert "| quantity | value |" in md and "**FITS" in md
    assert main(["ellipse", "--start-soc", "50", "--start-voltage", "11"]) == 2  # mutually exclusive
    capsys.readouterr()
    assert main(["ellipse", "--battery", "nosuchpack"]) == 2
    assert "nosuchpack" in capsys.readouterr().err
    assert main(["ellipse", "--profile", str(tmp_path / "missing.csv")]) == 2
    assert "not one of optimal, eq22, constant" in capsys.readouterr().err
    assert main(["ellipse", "--wind", "1,x"]) == 2
    assert main(["--help"]) == 0
    assert "Exit codes" in capsys.readouterr().out


def test_a_speed_table_file_is_a_profile(tmp_path, capsys):
    f = tmp_path / "t.csv"
    qp.write_speed_table(f, qp.speed_table([0.0, 38.0], [1.0, 1.0]))
    p = qp.plan("ellipse", profile=str(f), laps=1, setup="default")
    assert p.profile_kind == "table" and p.fits
    assert p.flight.metrics["mean_speed"] == pytest.approx(1.0, rel=0.1)
    assert math.isfinite(p.reserve_minutes)


def test_the_optimal_profile_says_which_profile_it_returned_and_never_loses_to_eq22(capsys):
    # quadpath-plan --profile optimal: the closed-loop check's line, and the plan's flight against eq. (22)'s plan of
    # the same mission (same V_max, the paper's k_sc, k_c) on the paper's set-up.
    assert main(["lemniscate", "--profile", "optimal", "--distance", "60", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    check = d["closed_loop_check"]
    assert check["returned"] in ("optimal", "eq22") and check["distance"] == pytest.approx(60.0)
    assert check["summary"] in " ".join(d["notes"])
    opt = qp.plan("lemniscate", profile="optimal", distance=60.0, min_soc=0.0)
    e22 = qp.plan("lemniscate", profile="eq22", distance=60.0, min_soc=0.0)
    assert opt.energy_wh <= e22.energy_wh and opt.flight.metrics["rmse"] <= e22.flight.metrics["rmse"]
    assert opt.optimum.saving_percent == pytest.approx(100.0 * (1.0 - opt.energy_wh / e22.energy_wh), abs=1e-9)
    assert main(["lemniscate", "--profile", "optimal", "--distance", "60"]) == 0
    text = capsys.readouterr().out
    assert "closed-loop check:" in text and "in closed loop" in text
