"""04 - The energy-optimal speed profile and "will this mission fit in my battery?" (beyond the paper).

    python examples/04_energy_optimal_profile.py

On the paper's hyperellipse with the paper's set-up (AR.Drone 2.0, its power model and pack): the profile that
minimises the battery energy under V_max = 2 m/s, |dV/dt| <= 1 m/s^2 and the tilt limit (quadpath.energy,
energy_profile.hpp), against eq. (22) evaluated with the same models; then quadpath.plan flies 500 m of it in closed
loop with the paper's set-up and gives the verdict against a 20 % reserve, and writes the V_d(s) table the onboard
node flies (quadpath-node --speed-table). Exits non-zero unless the optimum keeps its bounds, needs no more energy
per metre than eq. (22), and the plan's closed-loop energy is within 15 % of the optimiser's prediction.
"""
import sys

import numpy as np

import quadpath as qp

path = qp.paths.hyperellipse()
setup = qp.simulation_setup("paper")
v = setup.vehicle
params = qp.energy.energy_params(vmax=2.0, max_acceleration=1.0)
opt = qp.energy.optimal_profile(path, "paper", params=params, closed_loop=False)  # the programme alone (steady)
eq22_speed = qp.SpeedProfile(path, qp.SpeedProfileParams()).table  # eq. (22): V_max 2 m/s, k_sc 2, k_c 0.8
eq22 = qp.evaluate_speed_profile(path, eq22_speed, v.vehicle, v.power, v.battery, params)
bounds = (opt.speed.max() <= params.vmax + 1e-9 and np.all(opt.tilt <= opt.tilt_limit + 1e-9)
          and np.all(np.abs(opt.acceleration) <= params.max_acceleration + 1e-9))
per_m = {name: e.battery_energy / e.length * 1000.0 for name, e in (("optimum", opt), ("eq. (22)", eq22))}
print(f"04_energy_optimal_profile: one lap of the hyperellipse ({opt.length:.1f} m), the paper's vehicle and pack")
for name, e in (("optimum", opt), ("eq. (22)", eq22)):
    print(f"  {name:9s} {e.time:6.1f} s  {e.battery_energy:.4f} Wh  {per_m[name]:.3f} mWh/m  "
          f"speed {e.speed.min():.2f}-{e.speed.max():.2f} m/s")

mission = qp.plan(path, profile=opt, setup="paper", distance=500.0)
print(f"  plan, 500 m in closed loop: {mission.time:.1f} s, {mission.energy_wh:.3f} Wh, final SOC "
      f"{100 * mission.final_soc:.1f} %: {mission.verdict}")
predicted_wh = per_m["optimum"] * 500.0 / 1000.0
qp.write_speed_table("optimal_profile.csv", opt, comments=["04_energy_optimal_profile: hyperellipse, paper set-up"])
back = qp.read_speed_table("optimal_profile.csv")
print(f"  wrote optimal_profile.csv ({len(back.table_s)} knots) for quadpath-node --speed-table")
# the closed-loop flight (the paper's set-up: its inner loops, navdata and delays) against the optimiser's model
flown_wh = mission.flight.metrics["consumed_energy_wh"]
ok = bounds and per_m["optimum"] <= per_m["eq. (22)"] * (1 + 1e-9) and abs(flown_wh / predicted_wh - 1) < 0.15
print(f"  optimiser's 500 m prediction {predicted_wh:.3f} Wh against the closed-loop flight's {flown_wh:.3f} Wh "
      f"({100 * (flown_wh / predicted_wh - 1):+.1f} %); bounds kept: {'yes' if bounds else 'NO'}")
sys.exit(0 if ok else 1)
