"""The optimal profile is never worse than eq. (22) in closed loop (issue 20, item 5): on six paths outside Table V,
``quadpath.energy.optimal_profile`` on the paper's set-up returns a profile whose closed-loop flight, flown here again
by the simulator (independently of what the search reports), uses no more energy than eq. (22) at the same V_max
and the paper's (k_sc, k_c) = (2, 0.8), with no higher RMSE."""
import os

import numpy as np
import pytest

import quadpath as qp
from quadpath import energy as qe

SETUP = "paper"
#: RMSE tolerance of the check [m]: none (optimal_profile's RMSE_TOLERANCE is 0 too).
RMSE_TOL = qe.RMSE_TOLERANCE
SAMPLES = os.environ.get("QUADPATH_SAMPLES", os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                          "samples"))
#: A Crazyflie flight plan of the shared samples other than Table V's (Trajectories_4), raised 1 m above the ground.
MISSION = os.path.join(SAMPLES, "crazyflie", "planned", "Trajectories_7.csv")


def rounded_square():
    # 5 m half side, corners rounded to 1 m (started mid-side); flown for 150 m at V_max 2.5 m/s.
    h = 5.0
    return qp.paths.polyline([(0, -h, 1.5), (h, -h, 1.5), (h, h, 1.5), (-h, h, 1.5), (-h, -h, 1.5)], closed=True,
                             corner_radius=1.0, corner_tolerance=5.0, stop_angle=2.0)


def figure_eight():
    t = np.linspace(0.0, 2.0 * np.pi, 200, endpoint=False)  # 200 points of a Gerono figure-eight, 8 m by 4 m
    return qp.paths.from_points(np.column_stack([4.0 * np.sin(t), 4.0 * np.sin(t) * np.cos(t), np.full(200, 1.5)]),
                                closed=True)


def spiral():
    return qp.paths.helix(radius=3.0, pitch=1.0, turns=3.0, z0=1.0)  # open, climbing 3 m over 3 turns


def lemniscate():
    return qp.paths.lemniscate()


def crazyflie_mission():
    if not os.path.isfile(MISSION):
        pytest.skip(f"shared samples not found ({MISSION})")
    w = qp.paths.read_waypoints(MISSION)
    return qp.paths.polyline([(x, y, z + 1.0) for x, y, z in w.xyz])


def random_closed_curve(seed=7):
    # r(theta) = 4 m + three random harmonics, z = 1.5 m +- 0.3 m: smooth, closed, fixed seed.
    rng = np.random.default_rng(seed)
    th = np.linspace(0.0, 2.0 * np.pi, 400, endpoint=False)
    r = 4.0 + sum(rng.uniform(-0.6, 0.6) / k * np.cos(k * th + rng.uniform(0.0, 2.0 * np.pi)) for k in range(2, 5))
    z = 1.5 + 0.3 * np.sin(th + rng.uniform(0.0, 2.0 * np.pi))
    return qp.paths.from_points(np.column_stack([r * np.cos(th), r * np.sin(th), z]), closed=True)


CASES = {  # name: (path, V_max [m/s], distance [m]: None = one lap of a closed path, an open one to its end)
    "rounded_square": (rounded_square, 2.5, 150.0),
    "figure_eight_200_points": (figure_eight, 2.0, None),
    "spiral_3d": (spiral, 2.0, None),
    "lemniscate": (lemniscate, 2.0, None),
    "crazyflie_mission": (crazyflie_mission, 2.0, None),
    "random_smooth_closed_curve": (random_closed_curve, 2.0, None),
}


def fly(path, profile, distance):
    kw = {"distance": distance} if distance is not None else ({"distance": path.length} if path.closed else {})
    return qp.simulate(path, profile, setup=SETUP, duration=20.0 * path.length / 0.3 + 120.0, **kw)


@pytest.mark.parametrize("case", list(CASES))
def test_the_returned_profile_is_never_worse_than_eq22_in_closed_loop(case):
    make, vmax, distance = CASES[case]
    path = make()
    chosen = qe.optimal_profile(path, SETUP, vmax=vmax, distance=distance)
    assert isinstance(chosen, qe.ClosedLoopProfile) and chosen.kind in ("optimal", "eq22")
    assert chosen.mode == qp.SpeedMode.Table and np.max(chosen.table_speed) <= vmax + 1e-9
    # Flown again here: the returned table and eq. (22) (V_max, the paper's k_sc = 2, k_c = 0.8) in its own mode.
    mine = fly(path, chosen, distance)
    ref = fly(path, qp.SpeedProfileParams(mode=qp.SpeedMode.Curvature, vmax=vmax, ksc=2.0, kc=0.8), distance)
    assert not ref.failed, (case, ref.stop_reason)  # the paths are ones eq. (22) flies: the comparison means something
    assert not mine.failed, (case, mine.stop_reason)
    e, e22 = mine.metrics["consumed_energy_wh"], ref.metrics["consumed_energy_wh"]
    assert e <= e22, (case, e, e22, chosen.summary())
    assert mine.metrics["rmse"] <= ref.metrics["rmse"] + RMSE_TOL, (case, mine.metrics["rmse"], ref.metrics["rmse"])
    # What it says it is: its figures are the flight's, and "wins by" is what the two flights give.
    assert chosen.energy_wh == pytest.approx(e, rel=1e-9) and chosen.eq22_energy_wh == pytest.approx(e22, rel=1e-9)
    assert chosen.saving_percent == pytest.approx(100.0 * (1.0 - e / e22), abs=1e-9)
    assert chosen.kind in chosen.summary() or "eq. (22)" in chosen.summary()
    print(f"{case}: {chosen.summary()}")


def test_a_failed_eq22_flight_bounds_nothing_and_a_flyable_candidate_is_returned():
    # A square with tight corners (the default 0.1 m corner tolerance), started on a corner: eq. (22) at V_max
    # 2.5 m/s is forced to land within metres (the start off the path on the paper's set-up); the programme's
    # gentler profiles fly it.
    h = 5.0
    path = qp.paths.polyline([(-h, -h, 1.5), (h, -h, 1.5), (h, h, 1.5), (-h, h, 1.5)], closed=True,
                             corner_radius=1.0, stop_angle=2.0)
    chosen = qe.optimal_profile(path, SETUP, vmax=2.5, distance=80.0)
    ref = fly(path, qp.SpeedProfileParams(vmax=2.5), 80.0)
    if not ref.failed:
        pytest.skip("eq. (22) flies this start: nothing to check here")
    assert chosen.eq22_failed == ref.stop_reason
    assert chosen.kind == "optimal" and "fails" in chosen.summary()
    assert not fly(path, chosen, 80.0).failed


def test_knobs_given_are_kept_and_closed_loop_false_is_the_programme_alone():
    path = qp.paths.ellipse()
    steady = qe.optimal_profile(path, "default", closed_loop=False, vmax=2.0, max_lateral_acceleration=0.8)
    assert isinstance(steady, qp.EnergyProfile)
    chosen = qe.optimal_profile(path, "default", vmax=2.0, max_lateral_acceleration=0.8)
    assert all(c.knobs["max_lateral_acceleration"] == 0.8 for c in chosen.candidates if c.knobs)
    assert chosen.flights >= 2 and chosen.wall_time_s > 0.0
    if chosen.kind == "optimal":
        assert chosen.steady is not None and chosen.time > 0.0  # the steady EnergyProfile's fields read through
    with pytest.raises(ValueError, match="rmse_tolerance"):
        qe.optimal_profile(path, "default", rmse_tolerance=-1.0)
