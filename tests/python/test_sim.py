"""quadpath.simulate(): closed-loop flights, the record, metrics, stop conditions and errors."""
import math

import numpy as np
import pytest

import quadpath as q


@pytest.fixture(scope="module")
def ellipse():
    return q.paths.ellipse()


def test_fixed_time_flight_returns_record_and_metrics(ellipse):
    r = q.simulate(ellipse, 1.0, duration=20.0)
    assert r.stop_reason == "Duration" and not r.failed
    assert len(r.record) == 20 * 50 + 1
    assert tuple(r.record.columns) == q.sim.RECORD_COLUMNS
    m = r.metrics
    assert m["time"] == pytest.approx(20.0)
    assert m["distance"] == pytest.approx(20.0, abs=1.0)
    assert m["rmse"] < 0.1
    # The record carries every signal and agrees with the metrics.
    rec = r.record
    err = rec["path_distance"].to_numpy()
    assert m["rmse"] == pytest.approx(float(np.sqrt(np.mean(err ** 2))), rel=1e-9)
    assert m["consumed_soc_percent"] == pytest.approx(100.0 * (1.0 - rec["soc"].iloc[-1]), rel=1e-6)
    assert m["consumed_energy_wh"] == pytest.approx(rec["energy_wh"].iloc[-1], rel=1e-6)
    assert np.all(np.isfinite(r.data))
    assert rec["power_w"].between(50.0, 60.0).all()
    assert "FlightResult(stop=Duration" in repr(r)


def test_distance_stop_and_profile(ellipse):
    r = q.simulate(ellipse, None, vmax=2.0, distance=60.0)
    assert r.stop_reason == "Distance"
    assert r.metrics["distance"] == pytest.approx(60.0, abs=0.05)
    assert r.profile.mode == q.SpeedMode.Curvature
    vd = r.record["desired_speed"]
    assert vd.max() <= 2.0 + 1e-9 and vd.min() >= 2.0 / 3.0 - 1e-9  # eq. (23)


def test_faster_flight_tilts_more_and_needs_more_thrust():
    line = q.paths.line()
    slow = q.simulate(line, 1.0, duration=15.0).record.iloc[-1]
    fast = q.simulate(line, 3.5, duration=15.0).record.iloc[-1]
    assert fast["pitch"] > slow["pitch"] > 0.0
    assert fast["thrust"] > slow["thrust"]  # Fig. 1: E' > E


def test_tracking_error_limit_is_a_forced_landing():
    hyper = q.paths.hyperellipse()
    r = q.simulate(hyper, 3.0, duration=40.0, controller_rate=30.0, command_delay=0.1, max_tracking_error=0.75)
    assert r.stop_reason == "TrackingError" and r.failed
    assert r.metrics["max_error"] > 0.75


def test_battery_empty_stop(ellipse):
    r = q.simulate(ellipse, 1.0, duration=300.0, battery={"capacity": 0.02})
    assert r.stop_reason == "BatteryEmpty" and r.failed


def test_wind_and_noise_are_seeded(ellipse):
    v = q.VehicleParams(velocity_noise_std=0.05, seed=7, wind_world=np.array([0.5, 0.0, 0.0]))
    a = q.simulate(ellipse, 1.0, duration=10.0, vehicle=v)
    b = q.simulate(ellipse, 1.0, duration=10.0, vehicle=v)
    np.testing.assert_array_equal(a.data, b.data)
    calm = q.simulate(ellipse, 1.0, duration=10.0)
    assert a.metrics["rmse"] != calm.metrics["rmse"]


def test_off_path_start_converges():
    line = q.paths.line()
    r = q.simulate(line, 1.0, duration=20.0, initial_pose=[0.0, 2.0, 1.5, 0.3], max_tracking_error=math.inf)
    err = r.record["path_distance"].to_numpy()
    assert err[0] > 2.0 and err[-1] < 0.05


def test_step_api_for_real_time_loops():
    sv = q.SimulatedVehicle()
    sv.reset(np.array([0.0, 0.0, 1.0, 0.0]))
    for _ in range(3000):
        s = sv.step(np.array([1.0, 0.0, 0.0, 0.0]), 1e-3)
    assert s.vehicle == q.VehicleStatus.Ok and s.battery == q.BatteryStatus.Ok
    assert sv.vehicle.velocity_body[0] == pytest.approx(1.0, abs=0.1)
    assert 50.0 < sv.power < 60.0
    assert sv.battery.state.soc < 1.0


@pytest.mark.parametrize("kwargs, field", [
    (dict(vehicle="cessna"), "unknown name"),
    (dict(battery={"capacity": -1.0}), "capacity"),
    (dict(vehicle={"mass": math.nan}), "mass"),
    (dict(duration=math.nan), "duration"),
    (dict(dynamics_rate=100.0), "dynamics_rate"),
    (dict(initial_pose=[0.0, 1.0]), "initial_pose"),
    (dict(vehicle={"mas": 1.0}), "unknown field 'mas'"),
])
def test_bad_input_raises_value_error_naming_the_field(ellipse, kwargs, field):
    with pytest.raises(ValueError, match=field):
        q.simulate(ellipse, 1.0, **kwargs)


def test_bad_path_and_profile():
    with pytest.raises(ValueError):
        q.simulate(q.Path(np.zeros((0, 3))), 1.0)
    with pytest.raises(ValueError, match="path"):
        q.simulate([[0, 0, 0], [1, 0, 0]], 1.0)
    with pytest.raises(ValueError, match="profile"):
        q.simulate(q.paths.line(), -1.0)


def test_open_path_ends_when_the_vehicle_stops_at_its_end():
    r = q.simulate(q.paths.line(end=(10.0, 0.0, 1.0)), 1.5, duration=60.0)
    assert r.stop_reason == "EndOfPath" and not r.failed
    assert r.metrics["time"] < 30.0
    assert r.record["x"].iloc[-1] == pytest.approx(10.0, abs=0.3)


def test_full_vehicle_config_keeps_its_own_battery_and_is_not_mutated(ellipse):
    cfg = q.sim.make_vehicle_config("ardrone2", battery={"capacity": 0.5})
    r = q.simulate(ellipse, 1.0, duration=10.0, vehicle=cfg)
    assert r.vehicle.battery.capacity == 0.5
    # SOC is counted against the config's own 500 mAh pack, not the 1050 mAh default.
    assert r.metrics["consumed_soc_percent"] == pytest.approx(r.metrics["consumed_charge_mah"] / 5.0, rel=1e-6)
    # An explicit battery= overrides it, on a copy: the caller's config keeps its 0.5 Ah.
    r2 = q.simulate(ellipse, 1.0, duration=10.0, vehicle=cfg, battery="3s1050")
    assert r2.vehicle.battery.capacity == pytest.approx(1.05)
    assert cfg.battery.capacity == 0.5
    assert r.vehicle is not cfg and r2.vehicle is not cfg


def test_make_vehicle_config_copies_a_full_config():
    cfg = q.sim.make_vehicle_config("ardrone2", battery={"capacity": 0.5})
    out = q.sim.make_vehicle_config(cfg, battery="3s1050", power={"avionics_power": 1.0})
    assert out.battery.capacity == pytest.approx(1.05) and out.power.avionics_power == 1.0
    assert cfg.battery.capacity == 0.5 and cfg.power.avionics_power != 1.0
    same = q.sim.make_vehicle_config(cfg)
    assert same.battery.capacity == 0.5 and same.vehicle.mass == cfg.vehicle.mass
    same.vehicle.mass = 9.0
    assert cfg.vehicle.mass != 9.0


def test_controller_config_keeps_its_profile_and_is_not_mutated(ellipse):
    ctrl = q.ControllerConfig(profile=q.SpeedProfileParams.constant(0.5))
    r = q.simulate(ellipse, controller=ctrl, duration=5.0)
    assert r.profile.mode == q.SpeedMode.Constant and r.profile.vmax == pytest.approx(0.5)
    assert r.record["desired_speed"].to_numpy() == pytest.approx(0.5)
    # profile= / vmax= / gains= override, on a copy.
    gains = q.ControllerGains(np.full(4, 0.5), np.full(4, 1.0))
    r2 = q.simulate(ellipse, None, vmax=1.5, controller=ctrl, gains=gains, duration=5.0)
    assert r2.profile.mode == q.SpeedMode.Constant and r2.profile.vmax == pytest.approx(1.5)
    r3 = q.simulate(ellipse, 1.2, controller=ctrl, duration=5.0)
    assert r3.profile.vmax == pytest.approx(1.2)
    assert ctrl.profile.mode == q.SpeedMode.Constant and ctrl.profile.vmax == pytest.approx(0.5)
    np.testing.assert_array_equal(ctrl.gains.k, q.ControllerGains().k)


def test_metrics_report_the_controller_rate_flown(ellipse):
    r = q.simulate(ellipse, 1.0, duration=2.0, controller_rate=30.0)  # 1 kHz / 33 substeps
    assert r.metrics["controller_rate_hz"] == pytest.approx(1000.0 / 33.0)
    assert float(np.diff(r.record["time"].to_numpy())[0]) == pytest.approx(0.033)
    assert r.config.controller_rate == 30.0  # the request, as given
    assert q.simulate(ellipse, 1.0, duration=2.0).metrics["controller_rate_hz"] == pytest.approx(50.0)


def test_rmse_covers_every_controller_step_whatever_is_recorded(ellipse):
    a = q.simulate(ellipse, 1.5, duration=10.0)
    b = q.simulate(ellipse, 1.5, duration=10.0, record_every=10)
    assert len(b.record) == 51
    assert b.metrics["rmse"] == a.metrics["rmse"]


# ---- set-ups (issue 14): simulate(setup="paper") flies the paper's set-up, the default stays as it was ----

def test_default_setup_is_the_structs_defaults(ellipse):
    r = q.simulate(ellipse, 1.0, duration=5.0)
    m = r.metrics
    assert m["pose_feedback"] == "Truth" and m["true_rmse"] == m["rmse"]
    assert m["controller_rate_hz"] == pytest.approx(50.0)
    assert m["overhead_soc_percent"] == 0.0
    assert r.vehicle.vehicle.model == q.VehicleModel.RigidBody and not r.vehicle.navdata.enabled
    assert r.config.command_delay == q.SimulationConfig().command_delay


def test_paper_setup_flies_the_identified_ardrone_on_dead_reckoned_navdata(ellipse):
    paper = q.simulation_setup("paper")
    r = q.simulate(ellipse, 1.5, setup="paper", duration=30.0)
    m = r.metrics
    assert r.vehicle.vehicle.model == q.VehicleModel.Identified and r.vehicle.navdata.enabled
    assert m["pose_feedback"] == "DeadReckoned"
    assert m["true_rmse"] != m["rmse"]
    assert m["controller_rate_hz"] == pytest.approx(1000.0 / 33.0)
    assert m["overhead_soc_percent"] > 0.0
    assert r.config.start_offset == paper.simulation.start_offset > 0.0
    assert r.vehicle.battery.capacity == pytest.approx(paper.vehicle.battery.capacity)
    # The record starts off the path and carries the pose the controller was fed.
    rec = r.record
    assert rec["path_distance"].iloc[0] == pytest.approx(paper.simulation.start_offset, rel=0.05)
    assert not np.allclose(rec["x_est"], rec["x"])
    assert m["rmse"] == pytest.approx(float(np.sqrt(np.mean(rec["path_distance"] ** 2))), rel=1e-9)
    assert m["true_rmse"] == pytest.approx(float(np.sqrt(np.mean(rec["true_path_distance"] ** 2))), rel=1e-9)


def test_setup_keywords_override_and_vehicle_replaces_only_the_model(ellipse):
    r = q.simulate(ellipse, 1.5, setup="paper", vehicle="ardrone2_tum", controller_rate=50.0,
                   pose_feedback="truth", start_offset=0.0, hover_overhead=0.0, duration=10.0)
    assert r.vehicle.vehicle.model == q.VehicleModel.TumArdrone
    assert r.vehicle.navdata.enabled  # kept from the set-up
    assert r.vehicle.adaptation.max_tilt == r.vehicle.vehicle.max_tilt
    assert r.metrics["controller_rate_hz"] == pytest.approx(50.0)
    assert r.metrics["pose_feedback"] == "Truth" and r.metrics["overhead_soc_percent"] == 0.0
    custom = q.simulation_setup("paper")
    custom.simulation.command_delay = 0.0
    r2 = q.simulate(ellipse, 1.5, setup=custom, duration=5.0)
    assert r2.config.command_delay == 0.0
    assert q.simulation_setup("paper").simulation.command_delay > 0.0  # the given set-up was copied


def test_bad_setup_and_feedback_are_named(ellipse):
    with pytest.raises(ValueError, match="paper"):
        q.simulate(ellipse, 1.0, setup="lab")
    with pytest.raises(ValueError, match="pose_feedback"):
        q.simulate(ellipse, 1.0, pose_feedback="gps")
    with pytest.raises(ValueError, match="navdata"):  # dead reckoning needs the navdata
        q.simulate(ellipse, 1.0, pose_feedback="dead_reckoned", duration=1.0)


def test_conflicting_speed_arguments_are_refused():
    # issue 10: simulate(path, 2.5, vmax=3) silently flew 2.5 m/s.
    line = q.paths.line(end=(10.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="both set the speed"):
        q.simulate(line, 2.5, vmax=3)
    with pytest.raises(ValueError, match="both set the speed"):
        q.simulate(line, q.SpeedProfileParams(vmax=2.0), vmax=3)
    r = q.simulate(line, None, vmax=1.5, duration=2.0)  # vmax alone: the curvature profile at 1.5 m/s
    assert r.profile.vmax == 1.5 and r.profile.mode == q.SpeedMode.Curvature


def test_unset_settings_are_the_cpp_defaults():
    r = q.simulate(q.paths.ellipse(), 1.0, duration=1.0)
    d = q.SimulationConfig()
    for name in ("controller_rate", "dynamics_rate", "command_delay", "max_tracking_error", "error_check_delay",
                 "stop_when_battery_empty", "record_every"):
        assert getattr(r.config, name) == getattr(d, name), name
    assert q.SpeedProfileParams().vmax == q.sim.make_profile(None).vmax
