"""quadpath-fit (issue 20, item 4): the power model fitted from logs recovers known parameters from synthetic flights
written by the real writers (ULog, DataFlash), the spec it writes plugs into --vehicle @FILE, and logs without a
usable current are refused naming the problem."""
import json
import os

import numpy as np
import pytest

import quadpath as qp
from quadpath.analysis import fit
from quadpath.io.autopilot_writers import record_to_dataflash, record_to_ulog
from quadpath.io.writers import record_from_simulation
from quadpath.sim import planner

#: Stated tolerance of the recovery [relative].
kTol = 0.05
#: The base the fit starts from and keeps where it does not fit. Body drag is off in the truth and the base: the
#: trajectory's power model neglects vertical drag (analysis.voltage.trajectory_power), and the 0.3 % thrust error
#: of the AR.Drone's body drag in a climb moves the weakly separated mass and efficiency by ~10 %.
BASE = "ardrone2,body_drag_area=0"
#: The truth: every fittable parameter off the base but the avionics power (a log sees only P_0 / eta + P_avionics in
#: the constant term: the split between the two is not identifiable, and the fit fixes one of them).
TRUTH = {"mass": 0.45, "rotor_drag": 0.70, "motor_efficiency": 0.55, "profile_power_hover": 13.0,
         "avionics_power": 5.0}
SMOOTHING = 0.05
SAMPLES = os.environ.get("QUADPATH_SAMPLES", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                          "samples"))


def truth_params():
    v = qp.vehicle_from_spec(BASE)
    p = qp.power_from_spec(BASE)
    for name, value in TRUTH.items():
        setattr(v if fit._OWNER[name] == "vehicle" else p, name, value)
    return v, p


@pytest.fixture(scope="module")
def flight_logs(tmp_path_factory):
    # Three laps of a closed 3-D curve (12 m x 6 m, z 1-6 m: climbs and descents of ~1 m/s) at 0.7-1.9 m/s, flown in
    # closed loop by the default set-up (rigid-body AR.Drone, truth fed back) with the truth's parameters.
    v, p = truth_params()
    th = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    path = qp.paths.from_points(np.column_stack([6 * np.cos(th), 3 * np.sin(2 * th), 3.5 + 2.5 * np.sin(2 * th)]),
                                closed=True)
    s = np.asarray(path.arc_length)
    table = qp.speed_table(s, 1.3 + 0.6 * np.sin(2 * np.pi * 3 * s / path.length))
    r = qp.simulate(path, table, setup="default", vehicle=v, power=p, battery="3s1050", distance=3 * path.length,
                    duration=900.0)
    assert r.stop_reason == "Distance"
    rec = record_from_simulation(r.record, path)
    d = tmp_path_factory.mktemp("fit")
    return {"ulog": record_to_ulog(rec, str(d / "flight.ulg"), battery_every=10),
            "dataflash": record_to_dataflash(rec, str(d / "flight.bin"), battery_every=10), "flight": r}


def check_recovered(fitted: dict, fixed: dict):
    assert {"mass", "motor_efficiency", "rotor_drag"} <= set(fitted), (fitted, fixed)  # hover power, drive, drag
    for name, value in fitted.items():
        assert value == pytest.approx(TRUTH[name], rel=kTol), (name, value, TRUTH[name])
    base_v, base_p = qp.vehicle_from_spec(BASE), qp.power_from_spec(BASE)
    for name, value in fixed.items():  # fixed at the base's value, and said so
        assert value == pytest.approx(getattr(base_v if fit._OWNER[name] == "vehicle" else base_p, name)), name


@pytest.fixture(scope="module")
def fitted_spec(flight_logs, tmp_path_factory):
    # quadpath-fit on the ULog, in-process: (exit code, its JSON output, the spec file).
    import contextlib
    import io

    out = tmp_path_factory.mktemp("spec") / "vehicle.spec"
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = fit.main([flight_logs["ulog"], "--out", str(out), "--base", BASE, "--smoothing", str(SMOOTHING),
                         "--format", "json"])
    return code, buf.getvalue(), err.getvalue(), out


def test_quadpath_fit_recovers_known_parameters_from_a_ulog_and_writes_a_spec(flight_logs, fitted_spec, capsys):
    code, stdout, stderr, out = fitted_spec
    assert code == 0, stderr
    d = json.loads(stdout)
    assert d["samples"] > 400 and d["r2"] > 0.99 and d["rms_w"] < 0.5
    check_recovered({n: x["value"] for n, x in d["fitted"].items()}, {n: x["value"] for n, x in d["fixed"].items()})
    # The spec file is the core's format: the fitted values come back through its one parser.
    spec = qp.spec_from_text(out.read_text())
    v, p = qp.vehicle_from_spec(spec), qp.power_from_spec(spec)
    for name, x in d["fitted"].items():
        assert getattr(v if fit._OWNER[name] == "vehicle" else p, name) == pytest.approx(x["value"], rel=1e-5)
    tv, tp = truth_params()
    assert qp.PowerModel(p).hover_power(v) == pytest.approx(qp.PowerModel(tp).hover_power(tv), rel=0.02)
    # --out is never overwritten: refused before anything is read.
    before = out.read_text()
    assert fit.main([flight_logs["ulog"], "--out", str(out), "--base", BASE, "--fit", "mass"]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text() == before
    # The text form prints the fit's quality and the spec's use.
    assert fit.main([flight_logs["ulog"], "--base", BASE, "--fit", "mass,avionics_power"]) == 0
    text = capsys.readouterr().out
    assert "fit quality: R^2" in text and "rms residual" in text and "samples" in text


def test_the_fit_from_a_dataflash_log_recovers_the_same_parameters(flight_logs):
    res = fit.fit_power_model([flight_logs["dataflash"]], base=BASE, smoothing=SMOOTHING)
    check_recovered({n: v for n, (v, _) in res.fitted.items()}, {n: v for n, (v, _) in res.fixed.items()})
    text = fit.format_fit(res)
    for needle in ("R^2", "rms residual", "samples", "fitted:", "fixed (base"):
        assert needle in text, needle
    assert any("not identified" in why or "not asked" in why for _, why in res.fixed.values()) or not res.fixed


def test_the_spec_plugs_into_quadpath_plan_and_simulate(fitted_spec, tmp_path, capsys):
    code, _, _, out = fitted_spec
    assert code == 0
    p = qp.plan("ellipse", profile="eq22", laps=1, setup="default", vehicle=f"@{out}")
    assert p.flight.vehicle.vehicle.mass == pytest.approx(TRUTH["mass"], rel=kTol)
    assert p.flight.vehicle.power.motor_efficiency == pytest.approx(TRUTH["motor_efficiency"], rel=kTol)
    assert planner.main(["ellipse", "--profile", "eq22", "--laps", "1", "--setup", "default", "--vehicle",
                         f"@{out}"]) == 0
    capsys.readouterr()
    spec = qp.spec_from_text(out.read_text())
    r = qp.simulate(qp.paths.ellipse(), 1.0, vehicle=qp.vehicle_from_spec(spec), power=qp.power_from_spec(spec),
                    duration=10.0)
    tv, tp = truth_params()
    t = qp.simulate(qp.paths.ellipse(), 1.0, vehicle=tv, power=tp, duration=10.0)
    assert r.metrics["mean_power_w"] == pytest.approx(t.metrics["mean_power_w"], rel=0.02)
    assert planner.main(["ellipse", "--vehicle", "@" + str(tmp_path / "missing.spec")]) == 2


def test_logs_without_a_usable_current_are_refused_naming_the_problem(tmp_path, capsys):
    brownout = os.path.join(SAMPLES, "px4", "battery_brownout.ulg")
    no_current = os.path.join(SAMPLES, "px4", "sample_px4_events.ulg")
    if not (os.path.isfile(brownout) and os.path.isfile(no_current)):
        pytest.skip("shared samples not found")
    assert fit.main([brownout, no_current]) == 1
    err = capsys.readouterr().err
    assert "battery_brownout.ulg" in err and "sample_px4_events.ulg" in err and "skipped" in err
    assert fit.main([str(tmp_path / "missing.ulg")]) == 2
    assert "not a readable file" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown parameter"):
        fit.fit_power_model([], fit=["mass", "colour"])
    assert fit.main(["--help"]) == 0
    assert "Exit codes" in capsys.readouterr().out


def test_the_px4_hold_out_script_prints_the_model_beside_the_naive_baseline():
    # calibration/fit_px4_power.py on the shared PX4 logs: the one with a current sensor (motor_failure.ulg) is
    # fitted and its second half predicted, the others are listed with the reason they are skipped.
    import subprocess
    import sys

    if not os.path.isfile(os.path.join(SAMPLES, "px4", "motor_failure.ulg")):
        pytest.skip("shared samples not found")
    script = os.path.join(os.path.dirname(__file__), "..", "..", "calibration", "fit_px4_power.py")
    run = subprocess.run([sys.executable, script, SAMPLES], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    out = run.stdout
    assert "| motor_failure.ulg |" in out and "naive" in out and "beats the naive baseline on" in out
    assert "skipped battery_brownout.ulg" in out and "not physical" in out
