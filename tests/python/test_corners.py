"""Corners of waypoint paths (issue 9): every turn from 1 to 179 deg and a reversal is passed, kinematically
(Theorem 1's perfect velocity tracking, simulate_kinematic) and with the vehicle dynamics (simulate), at constant
speed and with eq. (22), on open and closed polylines; real waypoint missions are flown end to end; a stall is
reported.

What is checked, per flight:
- the end of an open path is reached (EndReached / EndOfPath), or a closed one's loop closed (the progress passes
  one length), within 1.5 x the path length over the mean V_d of the flight up to then;
- the distance from the vehicle to the user's polyline stays within the documented corner tolerance (the path's
  max_corner_deviation, plus the controller's stop_tolerance where a corner is flown stop-and-turn) plus the
  smooth-path error: for the kinematic flights KINEMATIC_STEP_ERROR (below), for the dynamic ones the largest
  distance to the path of a straight flight of the same length and profile measured here, times
  SMOOTH_ALLOWANCE (the arcs are curved, a straight line is not).
"""
import glob
import math
import os

import numpy as np
import pytest

import quadpath as qp

HERE = os.path.dirname(os.path.abspath(__file__))
SAMPLES = os.path.join(HERE, "..", "..", "..", "shared", "samples", "crazyflie", "planned")
TURNS = [1, 15, 30, 45, 59, 60, 75, 89, 90, 91, 105, 120, 135, 150, 165, 175, 179, 180]
#: The kinematic flight's own error while the yaw turns: the body command is held over each 0.02 s step while the
#: heading rotates (kinematic_step integrates that exactly); millimetres, bounded here [m].
KINEMATIC_STEP_ERROR = 0.02
#: Allowance of the dynamic flights over the straight-line error, for the arcs' curvature and the stops (the largest
#: ratio measured in the sweep below was 1.09).
SMOOTH_ALLOWANCE = 1.25
DT = 0.02
#: Eq. (22) with a 10-point (0.5 m) look-ahead over the whole window: V_d slows before a corner and until it ends.
CURVATURE = qp.SpeedProfileParams(vmax=2.0, lookahead_points=10, lookahead_window=True)
PROFILES = {"constant 1 m/s": qp.SpeedProfileParams.constant(1.0), "eq. (22)": CURVATURE}


def turn_polyline(turn_deg, closed):
    """A -> B -> C, legs of 4 m, turning by turn_deg at B; closed: the triangle A B C (a reversal: A B C on a line)."""
    t = math.radians(turn_deg)
    if closed and turn_deg >= 180:
        return np.array([[0, 0, 1], [4, 0, 1], [2, 0, 1]], float)
    return np.array([[0, 0, 1], [4, 0, 1], [4 + 4 * math.cos(t), 4 * math.sin(t), 1]], float)


def distance_to_polyline(points, positions, closed):
    segs = list(zip(points[:-1], points[1:])) + ([(points[-1], points[0])] if closed else [])
    best = np.full(len(positions), np.inf)
    for a, b in segs:
        d = b - a
        t = np.clip(((positions - a) @ d) / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(positions - (a + t[:, None] * d), axis=1))
    return best


def lap_index(progress, length):
    """First sample at which the progress (unwrapped) has gone once round the loop, or None."""
    ds = np.diff(progress)
    ds[ds < -length / 2] += length
    ds[ds > length / 2] -= length
    u = progress[0] + np.concatenate([[0.0], np.cumsum(ds)])
    hit = np.nonzero(u >= length - 0.06)[0]
    return int(hit[0]) if len(hit) else None


def fly(path, profile, dynamic, duration=60.0):
    """(time, positions, desired speed, progress, index where the end or the lap was reached or None)."""
    if dynamic:
        r = qp.simulate(path, profile, duration=duration, max_tracking_error=math.inf)
        rec = r.record
        t, pos = rec["time"].to_numpy(), rec[["x", "y", "z"]].to_numpy()
        vd, prog = rec["desired_speed"].to_numpy(), rec["progress"].to_numpy()
        done = len(t) - 1 if r.stop_reason == "EndOfPath" else None
    else:
        c = qp.PathFollowingController(path, qp.ControllerConfig(profile=profile))
        p0 = path.point_at(0.0)
        o = qp.simulate_kinematic(c, np.array([*p0.point, p0.psi_r]), DT, int(duration / DT))
        t, pos = o["time"][1:], o["pose"][1:, :3]
        vd, prog, st = o["desired_speed"], o["progress"], o["status"]
        ends = np.nonzero(st == int(qp.Status.EndReached))[0]
        done = int(ends[0]) if len(ends) else None
        assert not np.any(st == int(qp.Status.Stalled))
    if path.closed:
        done = lap_index(prog, path.length)
    return t, pos, vd, prog, done


@pytest.fixture(scope="module")
def straight_3d_error():
    """The dynamic smooth-path error of 3-D missions with eq. (22): the largest distance to a straight path over a
    level, a 45 deg climbing and a vertical flight (the vertical loop is the slowest of the vehicle's)."""
    worst = 0.0
    for w in ([[0, 0, 1], [8, 0, 1]], [[0, 0, 1], [4, 0, 5]], [[0, 0, 1], [0, 0, 5]]):
        line = qp.Path(np.array(w, float))
        _, pos, _, _, done = fly(line, CURVATURE, True)
        worst = max(worst, float(distance_to_polyline(line.waypoints, pos[: done + 1], False).max()))
    return worst


@pytest.fixture(scope="module")
def straight_line_error():
    """The dynamic smooth-path error per profile: the largest distance to an 8 m straight path flown the same way."""
    line = qp.Path(np.array([[0, 0, 1], [8, 0, 1]], float))
    out = {}
    for name, prof in PROFILES.items():
        _, pos, _, _, done = fly(line, prof, True)
        out[name] = float(distance_to_polyline(line.waypoints, pos[: done + 1], False).max())
    return out


@pytest.mark.parametrize("dynamic", [False, True], ids=["kinematic", "dynamic"])
@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
@pytest.mark.parametrize("profile", list(PROFILES), ids=["constant", "eq22"])
def test_every_turn_is_passed_within_the_corner_tolerance(dynamic, closed, profile, straight_line_error):
    stop_tol = qp.ControllerConfig().stop_tolerance
    smooth = SMOOTH_ALLOWANCE * straight_line_error[profile] if dynamic else KINEMATIC_STEP_ERROR
    for turn in TURNS:
        w = turn_polyline(turn, closed)
        path = qp.Path(w, closed=closed)
        t, pos, vd, prog, done = fly(path, PROFILES[profile], dynamic)
        assert done is not None, f"{turn} deg: the end / the loop was never reached (stopped at s = {prog[-1]:.2f})"
        bound = 1.5 * path.length / vd[: done + 1].mean()
        assert t[done] - t[0] <= bound, f"{turn} deg: {t[done]:.1f} s > 1.5 L / mean V_d = {bound:.1f} s"
        tolerance = path.max_corner_deviation + (stop_tol if path.stops else 0.0) + smooth
        farthest = distance_to_polyline(w, pos[: done + 1], closed).max()
        assert farthest <= tolerance, f"{turn} deg: {farthest:.3f} m from the polyline > {tolerance:.3f} m"


def test_the_issues_snippet_now_reaches_the_end():
    # issue 9: hovered at x = 4.50 with the progress stuck at 4.0 of 8 m, status Tracking, "not failed".
    r = qp.simulate(qp.Path([[0, 0, 1], [4, 0, 1], [4, 4, 1]]), 1.0, duration=40, max_tracking_error=math.inf)
    assert r.stop_reason == "EndOfPath" and not r.failed
    assert r.record["progress"].iloc[-1] == pytest.approx(8.0, abs=0.06)
    assert r.record["y"].iloc[-1] == pytest.approx(4.0, abs=0.2)
    assert r.metrics["time"] < 15.0


def test_corner_report_in_python():
    p = qp.Path([[0, 0, 1], [4, 0, 1], [4 + 4 * math.cos(0.5), 4 * math.sin(0.5), 1], [0, 4, 1]])
    kinds = [c.kind for c in p.corners]
    assert kinds[0] == qp.CornerKind.Arc and kinds[1] == qp.CornerKind.Stop
    assert 0 < p.corners[0].deviation <= p.options.corner_tolerance
    assert p.max_corner_deviation == pytest.approx(p.corners[0].deviation)
    np.testing.assert_array_equal(p.waypoints[1], [4, 0, 1])
    assert len(p.stops) == 1 and np.allclose(p.points[p.stops[0]], p.waypoints[2])
    assert "PathCorner(waypoint=1" in repr(p.corners[0])
    # corner_radius from a speed and a lateral-acceleration limit
    assert qp.corner_radius_for(2.0, 4.0) == pytest.approx(1.0)
    q = qp.Path([[0, 0, 1], [4, 0, 1], [8, 1, 1]], options=qp.PathOptions(corner_radius=0.0))
    assert q.corners[0].kind == qp.CornerKind.Sharp


MISSIONS = sorted(glob.glob(os.path.join(SAMPLES, "*.csv")))


@pytest.mark.skipif(not MISSIONS, reason="../shared/samples/crazyflie/planned not present")
@pytest.mark.parametrize("dynamic", [False, True], ids=["kinematic", "dynamic"])
def test_the_crazyflie_waypoint_missions_are_flown_end_to_end(dynamic, straight_3d_error):
    """The waypoints real Crazyflie flights were sent (random 3-D points in a room): every mission to its end."""
    assert len(MISSIONS) == 20
    smooth = SMOOTH_ALLOWANCE * straight_3d_error if dynamic else KINEMATIC_STEP_ERROR
    for f in MISSIONS:
        path = qp.paths.from_csv(f)
        t, pos, vd, prog, done = fly(path, CURVATURE, dynamic, duration=300.0)
        name = os.path.basename(f)
        assert done is not None, f"{name}: stopped at s = {prog[-1]:.1f} of {path.length:.1f} m"
        assert t[done] - t[0] <= 1.5 * path.length / vd[: done + 1].mean(), name
        tol = path.max_corner_deviation + qp.ControllerConfig().stop_tolerance + smooth
        assert distance_to_polyline(path.waypoints, pos[: done + 1], False).max() <= tol, name


def test_a_stall_is_reported_and_fails_the_flight():
    # A headwind the vehicle cannot beat: the reference cannot advance.
    v = qp.VehicleParams(wind_world=np.array([-8.0, 0.0, 0.0]))
    r = qp.simulate(qp.paths.line(end=(20.0, 0.0, 1.0)), 1.0, vehicle=v, duration=60.0, max_tracking_error=math.inf)
    assert r.stop_reason == "Stalled" and r.failed
    assert r.record["controller_status"].iloc[-1] == int(qp.Status.Stalled)
    # The controller alone: a state held still, with times.
    c = qp.PathFollowingController(qp.paths.line(), qp.ControllerConfig(stall_timeout=1.0))
    statuses = [c.update(np.array([5.0, 0.3, 1.0, 0.0]), time=0.25 * k).status for k in range(8)]
    assert statuses[:4] == [qp.Status.Tracking] * 4 and statuses[4:] == [qp.Status.Stalled] * 4
    assert c.update(np.array([5.0, 0.3, 1.0, 0.0])).status == qp.Status.Tracking  # untimed: no stall check


def test_an_open_path_not_flown_to_its_end_is_a_failed_flight():
    r = qp.simulate(qp.paths.line(end=(100.0, 0.0, 1.0)), 1.0, duration=5.0)
    assert r.stop_reason == "Duration" and r.failed
    closed = qp.simulate(qp.paths.ellipse(), 1.0, duration=5.0)
    assert closed.stop_reason == "Duration" and not closed.failed
