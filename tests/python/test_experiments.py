"""The paper's experiments on shortened runs: the trends of Tables I-IV must show."""
import json
import os

import pytest

from quadpath import experiments as ex

QUICK = ex.ExperimentSetup(time_scale=0.25)


def test_table1_energy_falls_as_speed_rises():
    r = ex.table1(QUICK)
    e = [row["energy"] for row in r.rows]
    assert e[0] > e[1] > e[2] > 0.0
    assert r.reproduced


def test_table2_profile_covers_more_distance_at_equal_rmse():
    r = ex.table2(QUICK)
    const, prof = r.flights["constant"], r.flights["profile"]
    assert const.metrics["rmse"] == pytest.approx(prof.metrics["rmse"], rel=0.05)
    assert prof.metrics["distance"] > 1.1 * const.metrics["distance"]
    assert r.reproduced


def test_table3_constant_three_fails_and_profile_wins():
    r = ex.table3(QUICK, speeds=(2.0, 3.0))
    assert r.flights["3"].metrics["stop_reason"] == "TrackingError"
    assert not r.flights["profile"].failed
    assert r.flights["profile"].metrics["distance"] > r.flights["equal_rmse"].metrics["distance"]
    assert r.reproduced


def test_table4_profile_uses_less_energy_for_the_distance():
    r = ex.table4(QUICK)
    const, prof = r.flights["constant"], r.flights["profile"]
    assert prof.metrics["distance"] == pytest.approx(const.metrics["distance"], abs=0.1)
    assert prof.metrics["consumed_soc_percent"] < 0.9 * const.metrics["consumed_soc_percent"]
    assert prof.metrics["consumed_energy_wh"] < const.metrics["consumed_energy_wh"]


def test_equal_rmse_speed_bisection_hits_the_target():
    from quadpath import paths
    path = paths.ellipse()
    target = QUICK.fly(path, 1.3, duration=20.0).metrics["rmse"]
    v, r = ex.equal_rmse_speed(lambda s: QUICK.fly(path, s, duration=20.0), target, 0.3, 2.0)
    assert v == pytest.approx(1.3, abs=0.03)


def test_cli_prints_tables_and_writes_pngs(tmp_path, capsys):
    code = ex.main(["table1", "table2", "--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "TABLE I" in out and "TABLE II" in out and "paper (Table II)" in out
    pngs = sorted(os.listdir(tmp_path))
    assert pngs == ["fig5_ellipse_paths.png", "fig6_ellipse_speeds.png", "table1_energy.png"]
    for p in pngs:
        with open(tmp_path / p, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_cli_json_and_errors(capsys):
    assert ex.main(["table1", "--quick", "--no-plots", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data[0]["name"] == "table1" and data[0]["reproduced"] is True
    assert ex.main(["table9"]) == 2
    assert "unknown table" in capsys.readouterr().err
    assert ex.main(["table1", "--command-delay", "-1", "--no-plots"]) == 2
    assert "command_delay" in capsys.readouterr().err
