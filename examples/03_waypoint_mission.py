"""03 - A waypoint mission with corners, from a CSV with per-waypoint speed limits, flown in closed loop.

    python examples/03_waypoint_mission.py [MISSION.csv | MISSION.plan]

Without an argument it writes a small CSV mission (two gentle turns, a 90-degree and a sharp one, a speed limit)
into a temporary folder. The Path keeps the waypoints and says what it did with each corner (rounded by an arc, or flown
stop-and-turn); the flight stops with EndOfPath, or reports a stall. Exits non-zero unless the end is reached.
"""
import os
import sys
import tempfile

import numpy as np

import quadpath as qp

if len(sys.argv) > 1:
    mission = sys.argv[1]
else:
    mission = os.path.join(tempfile.mkdtemp(prefix="quadpath-example-"), "mission.csv")
    with open(mission, "w") as f:  # x, y, z [m] (ENU), and a speed limit [m/s] per waypoint
        f.write("x,y,z,speed\n0,0,1,2\n6,0,1,2\n9,2,1,2\n9,6,1,0.8\n4,6,1,2\n8,3,1.5,2\n")

path = qp.paths.from_spec(mission)  # CSV or QGroundControl .plan, by extension
print(f"03_waypoint_mission: {mission}: {len(path.waypoints)} waypoints, {path.length:.2f} m")
for c in path.corners:
    print(f"  waypoint {c.waypoint}: turn {np.degrees(c.turn):5.1f} deg, {c.kind.name}, radius {c.radius:.2f} m, "
          f"{c.deviation:.3f} m from the waypoint")

flight = qp.simulate(path, qp.SpeedProfileParams(vmax=2.0, lookahead_points=20), duration=120.0)
m = flight.metrics
print(f"  {m['stop_reason']} after {m['time']:.1f} s, TD {m['distance']:.1f} m, RMSE {m['rmse']:.3f} m, "
      f"{m['consumed_energy_wh']:.2f} Wh, failed {m['failed']}")
sys.exit(0 if m["stop_reason"] == "EndOfPath" and not m["failed"] else 1)
