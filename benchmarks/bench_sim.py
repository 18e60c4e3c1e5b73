"""Benchmark: a 180 s hyperellipse flight (the paper's Table III path, curvature profile V_max = 3 m/s).

quadpath: the whole closed loop in C++ (dynamics, power and battery at 1 kHz, the controller at its rate) through
quadpath.simulate_flight, in two set-ups: "default" (the rigid-body vehicle, true pose fed back; controller at 50
and 100 Hz) and "paper" (setup="paper": the identified AR.Drone model, navdata and dead reckoning, the controller
at 30 Hz, the hover overhead drawn from the battery). The forced-landing limit is off so every flight lasts 180 s.

Baseline, in the same command: the same flights with quadpath as it was before the faster step (``--baseline``,
a git revision, default 0b3f04c; built once into build/bench-baseline/<sha>/ with pip, then reused). Baseline and
current flights run in alternating worker processes (the same interpreter, the baseline first on PYTHONPATH), so
a change in this shared machine's load hits both alike. The flights' metrics are compared too: the faster step
may change results only within the stated tolerance (relative 1e-9 on RMSE, TD and energy).

Peer, in the same command: RotorPy's Multirotor (hummingbird parameters) with its velocity-command abstraction
('cmd_vel') stepped at 100 Hz for the same 180 s, the velocity command from the same quadpath controller.

A baseline already built (an installed quadpath, or a copy of the package with its _core module) is given with
``--baseline-site DIR``, DIR being the folder that holds the ``quadpath`` package; it replaces ``--baseline``.

    python benchmarks/bench_sim.py [--rounds 5] [--inner 3] [--baseline REV|none] [--baseline-site DIR]
                                   [--rotorpy-repeats 1]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy's BLAS threads would spin on this 2-core machine

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "0b3f04c"  # main before issue 15's faster step
#: (name, set-up, controller rate [Hz] or None for the set-up's own).
CASES = (("default-50Hz", "default", 50.0), ("default-100Hz", "default", 100.0), ("paper-30Hz", "paper", None))
TARGET_RTF = 10_000.0
TOLERANCE = 1e-9  # relative, on the compared metrics
COMPARED = ("rmse", "true_rmse", "distance", "consumed_energy", "consumed_soc")


def fly(q, setup: str, rate, duration: float):
    """One flight; returns (wall [s], metrics dict)."""
    path = q.paths.hyperellipse()
    s = q.simulation_setup(setup)
    ctrl = q.PathFollowingController(path, q.ControllerConfig(profile=q.SpeedProfileParams(vmax=3.0)))
    vehicle = q.SimulatedVehicle(s.vehicle)
    cfg = s.simulation
    cfg.duration = duration
    cfg.dynamics_rate = 1000.0
    cfg.max_tracking_error = float("inf")
    if rate is not None:
        cfg.controller_rate = rate
    t0 = time.perf_counter()
    _, m = q.simulate_flight(ctrl, vehicle, cfg)
    wall = time.perf_counter() - t0
    # The flight ends at the first controller step at or after `duration` (30 Hz flies at 1000/33 Hz).
    assert m.stop_reason.name == "Duration" and m.time >= duration - 1e-6, m
    return wall, {k: float(getattr(m, k)) for k in COMPARED}


def worker(duration: float, inner: int) -> int:
    """Runs every case `inner` times in this process and prints one JSON line: {case: {walls, metrics}}."""
    import quadpath as q

    fly(q, "default", 50.0, 5.0)  # warm-up (pages, caches)
    out = {}
    for name, setup, rate in CASES:
        runs = [fly(q, setup, rate, duration) for _ in range(inner)]
        out[name] = {"walls": [r[0] for r in runs], "metrics": runs[0][1]}
    out["_module"] = q.__file__
    print(json.dumps(out))
    return 0


def baseline_site(rev: str) -> Path:
    """build/bench-baseline/<sha>: quadpath at `rev`, built once with pip (--target) from `git archive`."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{rev}^{{commit}}"], check=True,
                         capture_output=True, text=True).stdout.strip()
    site = ROOT / "build" / "bench-baseline" / sha[:12]
    if (site / "quadpath").is_dir():
        return site
    src = ROOT / "build" / "bench-baseline" / f"src-{sha[:12]}"
    src.mkdir(parents=True, exist_ok=True)
    print(f"baseline  : building quadpath at {rev} ({sha[:12]}) into {site} (once) ...", flush=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", sha], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target",
                    str(site), str(src)], check=True)
    return site


def run_worker(duration: float, inner: int, site: Path | None) -> dict:
    env = dict(os.environ)
    if site is not None:
        env["PYTHONPATH"] = str(site) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--duration", str(duration), "--inner", str(inner)]
    res = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True, cwd=str(ROOT))
    return json.loads(res.stdout.strip().splitlines()[-1])


def rotorpy_run(q, duration: float, rate: float) -> tuple[float, float]:
    import numpy as np
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    path = q.paths.hyperellipse()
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
    ap.add_argument("--rounds", type=int, default=5, help="alternating baseline/current worker rounds")
    ap.add_argument("--inner", type=int, default=3, help="flights of each case per worker round")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE,
                    help=f"git revision timed as the baseline (default {DEFAULT_BASELINE}); 'none' to skip")
    ap.add_argument("--baseline-site", type=Path, default=None,
                    help="folder holding an already built quadpath package, timed as the baseline (replaces --baseline)")
    ap.add_argument("--rotorpy-repeats", type=int, default=1, help="RotorPy runs (median); 0 to skip")
    ap.add_argument("--rotorpy-rate", type=float, default=100.0, help="RotorPy step / controller rate [Hz]")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.duration, args.inner)

    if args.baseline_site is not None:
        if not (args.baseline_site / "quadpath" / "__init__.py").is_file():
            ap.error(f"--baseline-site {args.baseline_site}: no quadpath package in that folder")
        site = args.baseline_site.resolve()
    else:
        site = None if args.baseline == "none" else baseline_site(args.baseline)
    impls = {"current": None} if site is None else {"baseline": site, "current": None}
    walls: dict[str, dict[str, list[float]]] = {k: {c[0]: [] for c in CASES} for k in impls}
    metrics: dict[str, dict] = {}
    for r in range(args.rounds):
        order = list(impls) if r % 2 == 0 else list(reversed(list(impls)))
        for impl in order:
            out = run_worker(args.duration, args.inner, impls[impl])
            for name, _, _ in CASES:
                walls[impl][name] += out[name]["walls"]
                metrics.setdefault(impl, {})[name] = out[name]["metrics"]
            metrics[impl]["_module"] = out["_module"]
    n = args.rounds * args.inner
    med = {impl: {c: statistics.median(w) for c, w in cs.items()} for impl, cs in walls.items()}
    for impl in impls:
        print(f"{impl:9s} : {metrics[impl]['_module']}")
    for name, setup, rate in CASES:
        for impl in impls:
            w = med[impl][name]
            rtf = args.duration / w
            print(f"{impl:9s} : {name:13s} {args.duration:g} s flight, 1 kHz step: median {w * 1e3:6.1f} ms over {n} runs "
                  f"(min {min(walls[impl][name]) * 1e3:.1f}) -> {rtf:8,.0f}x real time, RMSE "
                  f"{metrics[impl][name]['rmse']:.4f} m, energy {metrics[impl][name]['consumed_energy']:.4f} Wh")
    worst = 0.0
    if "baseline" in impls:
        for name, _, _ in CASES:
            b, c = metrics["baseline"][name], metrics["current"][name]
            rel = max(abs(c[k] - b[k]) / max(abs(b[k]), 1e-300) for k in COMPARED)
            worst = max(worst, rel)
            print(f"speed-up  : {name:13s} {med['baseline'][name] / med['current'][name]:.2f}x "
                  f"(baseline {med['baseline'][name] * 1e3:.1f} ms -> {med['current'][name] * 1e3:.1f} ms); "
                  f"largest relative change of {', '.join(COMPARED)}: {rel:.1e}")
    for name, _, _ in CASES:
        rtf = args.duration / med["current"][name]
        print(f"target    : {name:13s} >= {TARGET_RTF:,.0f}x real time: {'met' if rtf >= TARGET_RTF else 'MISSED'} "
              f"({rtf:,.0f}x)")
    if "baseline" in impls:
        print(f"tolerance : results within {TOLERANCE:g} relative of the baseline: "
              f"{'yes' if worst <= TOLERANCE else 'NO'} (largest {worst:.1e})")

    if args.rotorpy_repeats > 0:
        try:
            import rotorpy  # noqa: F401
        except ImportError as e:
            print(f"RotorPy   : not available ({e}); install with `pip install \".[bench-sim]\"`")
            return 1
        import quadpath as q

        rp = [rotorpy_run(q, args.duration, args.rotorpy_rate) for _ in range(args.rotorpy_repeats)]
        rp_wall = statistics.median(r[0] for r in rp)
        print(f"RotorPy   : {args.duration:g} s flight, cmd_vel at {args.rotorpy_rate:g} Hz (solve_ivp per step): median "
              f"{rp_wall:.2f} s over {args.rotorpy_repeats} runs -> {args.duration / rp_wall:.1f}x real time, "
              f"RMSE {rp[0][1]:.3f} m")
        for name, _, _ in CASES:
            for impl in impls:
                print(f"ratio     : {impl:8s} {name:13s} is {rp_wall / med[impl][name]:,.0f}x faster than RotorPy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
