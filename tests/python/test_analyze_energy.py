"""Consumed energy from each source: logged current through the battery model, logged SOC, logged
voltage, and the power model when the log has no electrical signal."""
import dataclasses

import pytest
from _analyze_helpers import sim_flight
from quadpath.analysis import AnalyzeOptions, EnergyOptions, analyze_file
from quadpath.io.writers import write_log


def _analyze(tmp_path, rec, name, fmt="lcm", **energy):
    f = write_log(rec, tmp_path / name, fmt)
    return analyze_file(str(f), AnalyzeOptions(path_spec="ellipse", energy=EnergyOptions(**energy)))


def test_current_source_names_the_battery_model(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    m = _analyze(tmp_path, rec, "a.lcm")["metrics"]
    assert m["energy_source"].startswith("logged current through the battery model")
    assert m["energy_soc_pct"] == pytest.approx(sim.consumed_soc * 100, rel=1e-2)


def test_current_without_voltage_takes_the_voltage_from_the_model(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    no_voltage = dataclasses.replace(rec, voltage=None)
    r = analyze_file(str(write_log(no_voltage, tmp_path / "c.lcm", "lcm")), AnalyzeOptions(path_spec="ellipse"))
    m = r["metrics"]
    assert m["energy_source"] == "logged current through the battery model (voltage from the model)"
    assert m["energy_wh"] == pytest.approx(sim.consumed_energy, rel=1e-2)


def test_logged_soc_source(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    m = _analyze(tmp_path, rec, "d.lcm", source="soc")["metrics"]
    assert m["energy_source"] == "logged state of charge"
    assert m["energy_soc_pct"] == pytest.approx(sim.consumed_soc * 100, abs=0.3)  # medians of 2 s windows
    assert m["energy_mah"] == pytest.approx(sim.consumed_charge, rel=0.06)


def test_logged_voltage_source_is_an_estimate(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    m = _analyze(tmp_path, rec, "e.lcm", source="voltage")["metrics"]
    assert "fitted by the battery model" in m["energy_source"] and "estimate" in m["energy_source"]
    # a steady-load fit of the sim's own voltage (same model family, varying load): within 5 %
    assert m["energy_soc_pct"] == pytest.approx(sim.consumed_soc * 100, rel=0.05)
    assert m["energy_wh"] == pytest.approx(sim.consumed_energy, rel=0.05)


def test_power_model_when_the_log_has_no_electrical_signal(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    bare = dataclasses.replace(rec, voltage=None, current=None, soc=None)
    m = _analyze(tmp_path, bare, "f.lcm")["metrics"]
    assert m["energy_source"].startswith("power model (ardrone2")
    # level-flight power at the flown speed vs the sim's full dynamics (tilt transients): within 5 %
    assert m["energy_soc_pct"] == pytest.approx(sim.consumed_soc * 100, rel=0.05)
    assert m["energy_wh"] == pytest.approx(sim.consumed_energy, rel=0.05)


def test_capacity_override_scales_the_soc(tmp_path):
    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    a = _analyze(tmp_path, rec, "g.lcm")["metrics"]
    b = _analyze(tmp_path, rec, "h.lcm", capacity_mah=2100.0)["metrics"]
    assert b["energy_mah"] == pytest.approx(a["energy_mah"], rel=1e-3)
    assert b["energy_soc_pct"] == pytest.approx(a["energy_soc_pct"] / 2, rel=2e-2)


def test_bad_energy_options_raise_value_error_naming_the_field():
    with pytest.raises(ValueError, match="capacity_mah"):
        EnergyOptions(capacity_mah=-1.0)
    with pytest.raises(ValueError, match="energy source"):
        EnergyOptions(source="magic")
