"""``quadpath-demo``: the controller following the paper's paths, printed as a short report.

Exit codes: 0 when every flight converged to its path, 1 when one did not, 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .. import paths
from .._core import ControllerConfig, PathFollowingController, SpeedProfileParams, simulate_kinematic


def _fly(name: str, path, vmax: float, x0, duration: float, dt: float) -> dict:
    ctl = PathFollowingController(path, ControllerConfig(profile=SpeedProfileParams(vmax=vmax, ksc=2.0, kc=0.8)))
    steps = int(round(duration / dt))
    r = simulate_kinematic(ctl, np.asarray(x0, float), dt, steps)
    err = np.linalg.norm(r["error"][:, :3], axis=1)
    settled = r["time"][:-1] >= duration / 2
    travelled = np.linalg.norm(np.diff(r["pose"][:, :3], axis=0), axis=1).sum()
    return {
        "name": name,
        "length": path.length,
        "points": path.size,
        "vd_min": r["desired_speed"].min(),
        "vd_max": r["desired_speed"].max(),
        "start_error": err[0],
        "rmse_settled": math.sqrt(np.mean(err[settled] ** 2)),
        "max_settled": err[settled].max(),
        "travelled": travelled,
        "duration": duration,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="quadpath-demo", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="flight time per path [s] (default 60)")
    ap.add_argument("--dt", type=float, default=0.02, help="control period [s] (default 0.02 = 50 Hz)")
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    if not (args.duration > 0 and args.dt > 0 and args.dt < args.duration):
        print("quadpath-demo: --duration and --dt must be positive with dt < duration", file=sys.stderr)
        return 2
    print("quadpath demo: the path-following law of eqs. (2)-(3) with the speed profile of eq. (22)")
    print("(k_sc = 2, k_c = 0.8, N = 0; gains k = (1.6, 1.4, 1.6, 1.8), k_s = 1.5), flown against the kinematic")
    print(f"model of eq. (1) with perfect velocity tracking (Theorem 1), {1 / args.dt:.0f} Hz, from an off-path start.\n")
    flights = [
        _fly("ellipse 8x4 m (Table II)", paths.ellipse(), 2.0, (0.0, 0.0, 0.0, 0.0), args.duration, args.dt),
        _fly("hyperellipse n=4 (Table III)", paths.hyperellipse(), 3.0, (0.0, 0.0, 0.0, 0.0), args.duration, args.dt),
        _fly("figure-eight (crossing)", paths.lemniscate(), 2.0, (6.5, 0.5, 1.0, 1.6), args.duration, args.dt),
    ]
    head = f"{'path':30s} {'length':>8s} {'V_d range':>13s} {'start err':>9s} {'RMSE*':>9s} {'max*':>9s} {'TD':>8s}"
    print(head)
    print("-" * len(head))
    for f in flights:
        print(f"{f['name']:30s} {f['length']:7.2f}m {f['vd_min']:5.2f}-{f['vd_max']:4.2f}m/s {f['start_error']:8.2f}m "
              f"{f['rmse_settled']:8.4f}m {f['max_settled']:8.4f}m {f['travelled']:7.1f}m")
    print(f"\n* over the second half of each {args.duration:.0f} s flight. TD = travelled distance.")
    ok = all(f["max_settled"] < 0.05 for f in flights)
    print("all flights converged to their paths" if ok else "a flight did NOT converge (max error >= 0.05 m)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
