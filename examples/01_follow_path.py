"""01 - Follow a path: the paper's ellipse with the controller of eqs. (2)-(3) and the speed profile of eq. (22),
flown against the kinematic model of eq. (1) with perfect velocity tracking (Theorem 1).

    python examples/01_follow_path.py

Exits non-zero unless the tracking error converges.
"""
import sys

import numpy as np

import quadpath as qp

path = qp.paths.from_spec("ellipse:a=8,b=4,z=1")  # the one path grammar (also quadpath-node --path)
controller = qp.PathFollowingController(path)      # the paper's gains k = (1.6, 1.4, 1.6, 1.8), ks = 1.5

out = controller.update(np.array([0.0, 0.0, 0.0, 0.0]))  # state [x, y, z, psi], world ENU [m, rad]
print(f"first step: status {out.status.name}, V_d {out.desired_speed:.2f} m/s, command {np.round(out.command_body, 3)}")

controller.reset()
run = qp.simulate_kinematic(controller, np.zeros(4), 0.02, 3000)  # 60 s at 50 Hz, the loop in C++
late = np.linalg.norm(run["error"][2500:, :3], axis=1).max()
print(f"01_follow_path: 60 s on the ellipse, V_d {run['desired_speed'].min():.2f}-{run['desired_speed'].max():.2f} m/s, "
      f"late error {late:.4f} m")
sys.exit(0 if late < 0.01 else 1)
