"""Controller update time (closest point + speed profile + law) on paths of 1k, 10k and 100k points.

Prints the median and p99 of PathFollowingController.update() [ns] and the ratio against the same step written
in NumPy (windowed closest point on segments, eq. (22) lookup, eqs. (2)-(3)), both measured in this run on the
same states. Then the same sizes as waypoint missions (random 3-D waypoints, corners rounded or flown
stop-and-turn, the timed update with its stall check), flown through their stops: update() must stay flat in the
path size there too. Usage: python benchmarks/bench_controller.py [--steps N]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

import quadpath as qp

SPACING = 0.05  # [m]: the same spacing for every size, so only the path length changes


def mission_with_points(n_points: int, seed: int = 3) -> qp.Path:
    """Random 3-D waypoints 1-3 m apart in a 10 m box, as many as make a path of about n_points points."""
    rng = np.random.default_rng(seed)
    pts = [np.array([5.0, 5.0, 1.5])]
    length = 0.0
    while length < (n_points - 1) * SPACING:
        step = rng.normal(size=3)
        step *= rng.uniform(1.0, 3.0) / np.linalg.norm(step)
        q = np.clip(pts[-1] + step, [0, 0, 0.5], [10, 10, 3])
        if np.linalg.norm(q - pts[-1]) > 0.3:
            length += np.linalg.norm(q - pts[-1])
            pts.append(q)
    return qp.Path(np.array(pts), spacing=SPACING)


def helix_with_points(n_points: int) -> qp.Path:
    radius, pitch = 3.0, 1.0
    per_turn = math.hypot(2 * math.pi * radius, pitch)
    turns = (n_points - 1) * SPACING / per_turn
    return qp.paths.helix(radius=radius, pitch=pitch, turns=turns, spacing=SPACING)


class NumpyStep:
    """The same step as PathFollowingController.update(), in NumPy (window of the same size in metres)."""

    def __init__(self, path: qp.Path, cfg: qp.ControllerConfig):
        self.p = path.points
        self.seg = np.diff(self.p, axis=0)
        self.len2 = np.einsum("ij,ij->i", self.seg, self.seg)
        self.tan = self.seg / np.sqrt(self.len2)[:, None]
        self.vd = qp.SpeedProfile(path, cfg.profile).table
        self.back = max(1, math.ceil(cfg.window_back / path.spacing))
        self.fwd = max(1, math.ceil(cfg.window_forward / path.spacing))
        self.k = np.asarray(cfg.gains.k)
        self.ks = np.asarray(cfg.gains.ks)
        self.last = None

    def update(self, x: np.ndarray) -> np.ndarray:
        pos = x[:3]
        if self.last is None:
            lo, hi = 0, len(self.seg) - 1
        else:
            lo, hi = max(0, self.last - self.back), min(len(self.seg) - 1, self.last + self.fwd)
        a = self.p[lo:hi + 1]
        d = self.seg[lo:hi + 1]
        t = np.clip(np.einsum("ij,ij->i", pos - a, d) / self.len2[lo:hi + 1], 0.0, 1.0)
        q = a + t[:, None] * d
        dist2 = np.einsum("ij,ij->i", pos - q, pos - q)
        j = int(np.argmin(dist2))
        i = lo + j
        self.last = i
        tg = self.tan[i]
        theta = math.atan2(tg[1], tg[0])
        phi = math.atan2(tg[2], math.hypot(tg[0], tg[1]))
        vd = self.vd[i] + t[j] * (self.vd[min(i + 1, len(self.vd) - 1)] - self.vd[i])
        err = np.empty(4)
        err[:3] = q[j] - pos
        err[3] = math.remainder(theta - x[3], 2 * math.pi)
        v = np.array([vd * math.cos(phi) * math.cos(theta), vd * math.cos(phi) * math.sin(theta), vd * math.sin(phi), 0])
        w = self.ks * np.tanh(self.k * err) + v
        c, s = math.cos(x[3]), math.sin(x[3])
        return np.array([c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2], w[3]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="updates timed per path for the C++ controller")
    ap.add_argument("--numpy-steps", type=int, default=3000, help="updates timed per path for NumPy")
    args = ap.parse_args()
    cfg = qp.ControllerConfig(profile=qp.SpeedProfileParams(vmax=2.0), stop_deceleration=0.0)
    print(f"{'points':>8s} {'C++ median':>11s} {'C++ p99':>9s} {'off-path med':>13s} {'off-path p99':>13s} "
          f"{'NumPy median':>13s} {'NumPy p99':>10s} {'ratio':>7s}")
    for n in (1_000, 10_000, 100_000):
        path = helix_with_points(n)
        # Realistic states: a flight along the path (perfect tracking) from a 0.3 m offset, at 100 Hz.
        fly = qp.PathFollowingController(path, cfg)
        # Stay short of the end of the open path (held there, a cheaper step): at most 80 % of it at <= 2 m/s.
        steps = min(args.steps, int(0.8 * path.length / 2.0 / 0.01))
        states = qp.simulate_kinematic(fly, np.array([3.3, 0.0, 1.0, 1.5]), 0.01, steps)["pose"][:-1]
        ctl = qp.PathFollowingController(path, cfg)
        ctl.update(states[0])  # the first update searches the whole path: not part of the steady state
        ns = qp.time_updates(ctl, states[1:])
        # The same flight 1.5 m above the path: the window must still hold the closest point (no global search).
        off = states + np.array([0.0, 0.0, 1.5, 0.0])
        ctl_off = qp.PathFollowingController(path, cfg)
        ctl_off.update(off[0])
        ns_off = qp.time_updates(ctl_off, off[1:])
        ref = NumpyStep(path, cfg)
        ref.update(states[0])
        ref_ns = []
        for x in states[1: args.numpy_steps + 1]:
            t0 = time.perf_counter_ns()
            ref.update(x)
            ref_ns.append(time.perf_counter_ns() - t0)
        # Same answers, or the comparison means nothing.
        chk = qp.PathFollowingController(path, cfg)
        chk_ref = NumpyStep(path, cfg)
        for x in states[:200]:
            np.testing.assert_allclose(chk.update(x).command_body, chk_ref.update(x), atol=1e-9)
        med, p99 = np.median(ns), np.percentile(ns, 99)
        rmed, rp99 = np.median(ref_ns), np.percentile(ref_ns, 99)
        omed, op99 = np.median(ns_off), np.percentile(ns_off, 99)
        print(f"{path.size:8d} {med:9.0f}ns {p99:7.0f}ns {omed:11.0f}ns {op99:11.0f}ns "
              f"{rmed:11.0f}ns {rp99:8.0f}ns {rmed / med:6.0f}x")
    print("ratio = NumPy median / C++ median, same states, same run. Window: 0.5 m back, 1 m ahead (the defaults).")

    print()
    print(f"{'waypoint missions':>18s} {'points':>8s} {'corners':>8s} {'stops':>6s} {'C++ median':>11s} {'C++ p99':>9s}")
    medians = []
    for n in (1_000, 10_000, 100_000):
        path = mission_with_points(n)
        mcfg = qp.ControllerConfig(profile=qp.SpeedProfileParams(vmax=2.0))
        fly = qp.PathFollowingController(path, mcfg)
        p0 = path.point_at(0.0)
        steps = min(args.steps, 60_000)
        flight = qp.simulate_kinematic(fly, np.array([*p0.point, p0.psi_r]), 0.01, steps)
        states = flight["pose"][:-1]
        passed = int(np.sum(np.asarray(path.arc_length)[path.stops] < flight["progress"].max()))
        ctl = qp.PathFollowingController(path, mcfg)
        ctl.update(states[0], time=0.0)
        ns = qp.time_updates(ctl, states[1:], dt=0.01)
        med, p99 = np.median(ns), np.percentile(ns, 99)
        medians.append(med)
        print(f"{'':>18s} {path.size:8d} {len(path.corners):8d} {passed:3d}/{len(path.stops):<3d} {med:9.0f}ns {p99:7.0f}ns")
    print(f"flat in the path size: 100k / 1k median = {medians[-1] / medians[0]:.2f} (stops passed / stops in the path; "
          "timed update with the stall check, 100 Hz states of a kinematic flight)")


if __name__ == "__main__":
    main()
