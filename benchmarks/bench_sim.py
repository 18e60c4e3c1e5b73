"""Benchmark: a 180 s hyperellipse flight (the paper's Table III path, curvature profile V_max = 3 m/s).

quadpath: the whole closed loop in C++ (dynamics, power and battery at 1 kHz, controller at 100 Hz) through
quadpath.simulate_flight. Baseline, in the same process: RotorPy's Multirotor (hummingbird parameters) with
its velocity-command abstraction ('cmd_vel') stepped at 100 Hz for the same 180 s, the velocity command coming
from the same quadpath controller. Prints medians, real-time factors and the ratio.

    python benchmarks/bench_sim.py [--repeats 7] [--rotorpy-repeats 1] [--duration 180]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy's BLAS threads would spin on this 2-core machine

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import quadpath as q  # noqa: E402


def quadpath_run(path, duration: float, controller_rate: float) -> tuple[float, float]:
    ctrl = q.PathFollowingController(path, q.ControllerConfig(profile=q.SpeedProfileParams(vmax=3.0)))
    vehicle = q.SimulatedVehicle()
    cfg = q.SimulationConfig(duration=duration, dynamics_rate=1000.0, controller_rate=controller_rate,
                             max_tracking_error=float("inf"))
    t0 = time.perf_counter()
    _, m = q.simulate_flight(ctrl, vehicle, cfg)
    wall = time.perf_counter() - t0
    assert abs(m.time - duration) < 1e-6, m
    return wall, m.rmse


def rotorpy_run(path, duration: float, rate: float) -> tuple[float, float]:
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    ctrl = q.PathFollowingController(path, q.ControllerConfig(profile=q.SpeedProfileParams(vmax=3.0)))
    p0 = np.array(path.point_at(0.0).point)
    state = {"x": p0, "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
             "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
    vehicle = Multirotor(quad_params, initial_state=state, control_abstraction="cmd_vel")
    dt = 1.0 / rate
    steps = int(round(duration * rate))
    sq = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        yaw = Rotation.from_quat(state["q"]).as_euler("zyx")[0]
        out = ctrl.update(np.array([state["x"][0], state["x"][1], state["x"][2], yaw]))
        sq += out.distance ** 2
        v_world = q.body_to_world(out.command_body, yaw)
        state = vehicle.step(state, {"cmd_v": v_world[:3]}, dt)
    wall = time.perf_counter() - t0
    return wall, float(np.sqrt(sq / steps))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=180.0, help="simulated time [s]")
    ap.add_argument("--repeats", type=int, default=7, help="quadpath runs (median)")
    ap.add_argument("--rotorpy-repeats", type=int, default=1, help="RotorPy runs (median)")
    ap.add_argument("--controller-rate", type=float, default=100.0, help="RotorPy step / controller rate [Hz]")
    ap.add_argument("--quadpath-rates", default="50,100", help="quadpath controller rates to time [Hz]")
    args = ap.parse_args(argv)

    path = q.paths.hyperellipse()
    quadpath_run(path, 5.0, args.controller_rate)  # warm-up
    qp = {}
    for rate in [float(x) for x in args.quadpath_rates.split(",")]:
        runs = [quadpath_run(path, args.duration, rate) for _ in range(args.repeats)]
        wall = statistics.median(r[0] for r in runs)
        qp[rate] = wall
        print(f"quadpath  : {args.duration:g} s flight, dynamics + power + battery 1000 Hz, controller {rate:g} Hz: "
              f"median {wall * 1e3:.1f} ms over {args.repeats} runs (min {min(r[0] for r in runs) * 1e3:.1f}) -> "
              f"{args.duration / wall:,.0f}x real time, RMSE {runs[0][1]:.3f} m")
    try:
        import rotorpy  # noqa: F401
    except ImportError as e:
        print(f"RotorPy   : not available ({e}); install with `pip install rotorpy`")
        return 1
    rp = [rotorpy_run(path, args.duration, args.controller_rate) for _ in range(args.rotorpy_repeats)]
    rp_wall = statistics.median(r[0] for r in rp)
    rp_rtf = args.duration / rp_wall
    print(f"RotorPy   : {args.duration:g} s flight, cmd_vel at {args.controller_rate:g} Hz (solve_ivp per step): "
          f"median {rp_wall:.2f} s over {args.rotorpy_repeats} runs -> {rp_rtf:.1f}x real time, RMSE {rp[0][1]:.3f} m")
    for rate, wall in qp.items():
        ratio = rp_wall / wall
        rtf = args.duration / wall
        print(f"ratio     : quadpath (controller {rate:g} Hz) is {ratio:,.0f}x faster than RotorPy "
              f"(targets: >= 5,000x real time: {'met' if rtf >= 5000 else 'MISSED'}; "
              f">= 1,000x RotorPy: {'met' if ratio >= 1000 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
