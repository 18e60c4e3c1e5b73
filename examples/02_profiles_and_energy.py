"""02 - Compare speed profiles and their energy: the paper's Tables II and IV in the closed-loop simulator.

    python examples/02_profiles_and_energy.py

The ellipse is flown for 80 s (Table II) and for 500 m (Table IV) at a constant 1.5 m/s and with the curvature
profile of eq. (22) (V_max = 2 m/s, k_sc = 2, k_c = 0.8), with the paper's set-up (``setup="paper"``: the AR.Drone
as its authors identified it, 30 Hz over a delayed link, dead-reckoned navdata, the LiPo model). Exits non-zero
unless eq. (22) covers more distance in 80 s and spends less battery on 500 m.
"""
import sys

import quadpath as qp

ellipse = qp.paths.ellipse()
profiles = {"constant 1.5 m/s": 1.5, "eq. (22), V_max 2 m/s": qp.SpeedProfileParams(vmax=2.0, ksc=2.0, kc=0.8)}

print("02_profiles_and_energy: the paper's ellipse, its set-up")
print(f"  {'profile':24s} {'RMSE m':>8s} {'TD 80 s':>8s} {'% / 80 s':>9s} {'% / 500 m':>10s} {'Wh / 500 m':>11s}")
rows = {}
for name, profile in profiles.items():
    t2 = qp.simulate(ellipse, profile, setup="paper", duration=80.0).metrics
    t4 = qp.simulate(ellipse, profile, setup="paper", distance=500.0).metrics
    rows[name] = (t2, t4)
    print(f"  {name:24s} {t2['rmse']:8.3f} {t2['distance']:8.1f} {t2['consumed_soc_percent']:9.2f} "
          f"{t4['consumed_soc_percent']:10.2f} {t4['consumed_energy_wh']:11.2f}")
(c2, c4), (p2, p4) = rows.values()
print(f"  eq. (22): {100 * (p2['distance'] / c2['distance'] - 1):+.1f} % distance in 80 s, "
      f"{100 * (p4['consumed_soc_percent'] / c4['consumed_soc_percent'] - 1):+.1f} % energy for 500 m")
sys.exit(0 if p2["distance"] > c2["distance"] and p4["consumed_soc_percent"] < c4["consumed_soc_percent"] else 1)
