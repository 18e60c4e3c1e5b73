"""Round trips: simulated flights written through the real writers (mcap, mcap_ros2, rosbags ROS 1 and
ROS 2, lcm.EventLog) give the metrics of the simulator's own record, within the stated tolerances."""

import numpy as np
import pytest
from _analyze_helpers import NAVDATA_MSG, kinematic_flight, needs_navdata, record_metrics
from quadpath.analysis import AnalyzeOptions, analyze_file
from quadpath.io.writers import write_log

#: Positions are float64 in every format: TD / RMSE / time agree to rounding.
kTolPosition = 1e-6  # [m]
kTolTime = 1e-6  # [s] (log times are integer ns / us)
#: BatteryState stores current and voltage as float32: relative error ~1e-7 per sample.
kTolEnergyRel = 1e-4
#: Dead-reckoned flights (Navdata: mm/s float32, degrees float32, integer mm): trapezoid vs the
#: simulator's Euler step differ by at most V dt at the end (telescoping sum).
kTolReconTdRel = 5e-3
kTolReconRmse = 0.02  # [m]

FORMATS = ["mcap-ros2", "mcap-lcm", "ros1", "ros2-sqlite3", "ros2-mcap", "lcm"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_roundtrip_metrics_match_the_simulator_record(tmp_path, fmt):
    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    f = write_log(rec, tmp_path / f"flight.{fmt}", fmt)
    r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse"))
    assert r["exit_code"] == 0, r.get("error")
    m = r["metrics"]
    assert m["distance_m"] == pytest.approx(truth["distance_m"], abs=kTolPosition)
    assert m["rmse_m"] == pytest.approx(truth["rmse_m"], abs=kTolPosition)
    assert m["max_error_m"] == pytest.approx(truth["max_error_m"], abs=kTolPosition)
    assert m["airborne_s"] == pytest.approx(truth["airborne_s"], abs=kTolTime)
    assert m["mean_speed_mps"] == pytest.approx(truth["mean_speed_mps"], rel=1e-6)
    assert m["energy_mah"] == pytest.approx(truth["energy_mah"], rel=kTolEnergyRel)
    assert m["energy_wh"] == pytest.approx(truth["energy_wh"], rel=kTolEnergyRel)
    assert m["energy_source"].startswith("logged current")
    # the log holds positions and velocities: the dead-reckoned track is compared with them
    assert r["drift"]["max_m"] < 0.05
    assert r["position_source"].startswith("logged")


@pytest.mark.parametrize("fmt", ["mcap-lcm", "lcm"])
def test_lcm_logs_carry_desired_speed_and_the_reference_path(tmp_path, fmt):
    path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / f"flight.{fmt}", fmt)
    r = analyze_file(str(f))  # no --path: the path_t message in the log is the reference
    assert r["exit_code"] == 0, r.get("error")
    assert r["path"].startswith("from the log")
    assert r["metrics"]["vd"] == "1.50"
    truth = record_metrics(path, rec)
    # the log's path is the equidistant resampling of the same ellipse (0.05 m spacing)
    assert r["metrics"]["rmse_m"] == pytest.approx(truth["rmse_m"], abs=2e-3)


def test_a_speed_profile_is_reported_as_profile(tmp_path):
    import quadpath
    from quadpath.io.writers import record_from_kinematic

    path = quadpath.paths.hyperellipse()
    c = quadpath.PathFollowingController(path, quadpath.ControllerConfig(
        profile=quadpath.SpeedProfileParams(vmax=3.0, ksc=2.0, kc=0.8)))
    res = quadpath.simulate_kinematic(c, np.array([6.0, 0.0, 1.8, 1.57]), 0.02, 1500)
    rec = record_from_kinematic(res, path)
    f = write_log(rec, tmp_path / "p.lcm", "lcm")
    r = analyze_file(str(f), AnalyzeOptions(path_spec="hyperellipse"))
    assert r["metrics"]["vd"] == "profile"
    assert 1.0 < r["metrics"]["vd_mean_mps"] < 3.0


@needs_navdata
@pytest.mark.parametrize("yaw_sign", [1.0, -1.0])
def test_navdata_flight_is_dead_reckoned_section_v(tmp_path, yaw_sign):
    """AR.Drone navdata has no position: x, y come from Section V's integration, z from altd."""
    import dataclasses

    from quadpath.analysis import FlightOptions

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    # yaw_sign -1: a driver that reports rotZ clockwise-positive writes -yaw; --yaw-sign -1 undoes it
    sim = rec if yaw_sign > 0 else dataclasses.replace(rec, yaw=-rec.yaw)
    f = write_log(sim, tmp_path / "nav.bag", "navdata-ros1", navdata_msgdef=NAVDATA_MSG.read_text())
    opt = AnalyzeOptions(path_spec="ellipse", flight=FlightOptions(yaw_sign=yaw_sign, start=rec.position[0]))
    r = analyze_file(str(f), opt)
    assert r["exit_code"] == 0, r.get("error")
    assert r["position_source"].startswith("reconstructed")
    assert r["airborne_source"].startswith("flying state")
    assert r["sources"]["altitude"] == "/ardrone/navdata"
    m = r["metrics"]
    assert m["distance_m"] == pytest.approx(truth["distance_m"], rel=kTolReconTdRel)
    assert m["rmse_m"] == pytest.approx(truth["rmse_m"], abs=kTolReconRmse)
    assert m["energy_source"].startswith("logged state of charge")
    soc_drop = rec.soc[0] - rec.soc[-1]
    assert m["energy_soc_pct"] == pytest.approx(soc_drop, abs=0.5)  # medians over the first/last 2 s


@needs_navdata
def test_navdata_wrong_yaw_sign_gives_a_mirrored_track(tmp_path):
    from quadpath.analysis import FlightOptions

    path, rec = kinematic_flight("ellipse", 1.5)
    f = write_log(rec, tmp_path / "nav.bag", "navdata-ros1", navdata_msgdef=NAVDATA_MSG.read_text())
    right = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse",
                                               flight=FlightOptions(yaw_sign=1.0, start=rec.position[0])))
    wrong = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse",
                                               flight=FlightOptions(yaw_sign=-1.0, start=rec.position[0])))
    assert right["metrics"]["rmse_m"] < 0.1
    assert wrong["metrics"]["rmse_m"] > 1.0


def test_json_channel_with_a_user_mapping(tmp_path):
    from quadpath.analysis import parse_mapping

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    f = write_log(rec, tmp_path / "state.mcap", "mcap-json")
    bare = analyze_file(str(f))
    assert bare["exit_code"] == 4 and "no usable position" in bare["error"]
    mapping = [parse_mapping(s) for s in ("x=/state:pos[0]", "y=/state:pos[1]", "z=/state:pos[2]",
                                          "yaw=/state:heading_deg@deg", "vx=/state:vel.fwd_mm_s@mm/s",
                                          "vy=/state:vel.left_mm_s*0.001")]
    r = analyze_file(str(f), AnalyzeOptions(mapping=mapping, path_spec="ellipse"))
    assert r["exit_code"] == 0, r.get("error")
    assert r["metrics"]["distance_m"] == pytest.approx(truth["distance_m"], abs=kTolPosition)
    assert r["drift"]["max_m"] < 0.05  # velocities in mm/s and yaw in degrees were converted right


def test_reconstructed_matches_logged_when_forced(tmp_path):
    from quadpath.analysis import FlightOptions

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    f = write_log(rec, tmp_path / "f.mcap", "mcap-ros2")
    r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse", flight=FlightOptions(position="reconstructed")))
    assert r["position_source"].startswith("reconstructed")
    assert r["metrics"]["distance_m"] == pytest.approx(truth["distance_m"], rel=kTolReconTdRel)
    assert r["metrics"]["rmse_m"] == pytest.approx(truth["rmse_m"], abs=kTolReconRmse)


# ---- flights of the real simulator (dynamics + adaptation + power + battery, issue 3) ----
#: The sim integrates at 1 kHz and records at the controller rate (50 Hz): TD from the recorded samples
#: and energy from the recorded current (zero-order hold) differ from its own 1 kHz figures by this much.
kTolSimTdRel = 2e-3
kTolSimEnergyRel = 1e-2
kTolSimRmse = 5e-3  # [m]


@pytest.mark.parametrize("fmt", FORMATS)
def test_simulated_flight_metrics_match_the_simulators_own(tmp_path, fmt):
    from _analyze_helpers import sim_flight

    path, rec, sim = sim_flight("ellipse", 1.5, 40.0)
    f = write_log(rec, tmp_path / f"sim.{fmt}", fmt)
    r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse"))
    assert r["exit_code"] == 0, r.get("error")
    m = r["metrics"]
    assert m["airborne_s"] == pytest.approx(sim.time, abs=0.05)
    assert m["distance_m"] == pytest.approx(sim.distance, rel=kTolSimTdRel)
    assert m["mean_speed_mps"] == pytest.approx(sim.mean_speed, rel=kTolSimTdRel)
    assert m["rmse_m"] == pytest.approx(sim.rmse, abs=kTolSimRmse)
    assert m["energy_soc_pct"] == pytest.approx(sim.consumed_soc * 100.0, rel=kTolSimEnergyRel)
    assert m["energy_wh"] == pytest.approx(sim.consumed_energy, rel=kTolSimEnergyRel)
    assert m["energy_mah"] == pytest.approx(sim.consumed_charge, rel=kTolSimEnergyRel)
    assert "battery model" in m["energy_source"]


def test_recordings_of_quadpath_record_are_analysed(tmp_path):
    """quadpath-record's LCM-in-MCAP files (the node helper's recorder, if in this build)."""
    record = pytest.importorskip("quadpath.onboard.record", reason="quadpath.onboard.record (node helper) not in this build")
    from quadpath.io.writers import _lcm_classes, _lcm_events

    path, rec = kinematic_flight("ellipse", 1.5)
    truth = record_metrics(path, rec)
    classes, _ = _lcm_classes()
    out = tmp_path / "rec.mcap"
    with record.McapLcmWriter(out) as w:
        for ut, channel, _, data in _lcm_events(rec, classes):
            w.write(channel, data, ut * 1000)
    r = analyze_file(str(out), AnalyzeOptions(path_spec="ellipse"))
    assert r["exit_code"] == 0, r.get("error")
    assert r["metrics"]["distance_m"] == pytest.approx(truth["distance_m"], abs=kTolPosition)
    assert r["metrics"]["vd"] == "1.50"


def test_liblcm_self_test_channel_is_ignored_without_a_note(tmp_path):
    """liblcm publishes LCM_SELF_TEST on every udpm bus, so every real recording holds it."""
    import lcm

    from quadpath.analysis import AnalyzeOptions, analyze_file

    path, rec = kinematic_flight()
    src = write_log(rec, tmp_path / "f.lcm", "lcm")
    f = tmp_path / "with_self_test.lcm"
    out = lcm.EventLog(str(f), "w")
    events = list(lcm.EventLog(str(src), "r"))
    out.write_event(events[0].timestamp, "LCM_SELF_TEST", b"lcm self test")
    for e in events:
        out.write_event(e.timestamp, e.channel, e.data)
    out.close()
    r = analyze_file(str(f), AnalyzeOptions(path_spec="ellipse"))
    assert r["exit_code"] == 0
    assert not [n for n in r["notes"] if "LCM_SELF_TEST" in n]
