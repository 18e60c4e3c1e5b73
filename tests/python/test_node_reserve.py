"""quadpath-node's energy reserve (issue 20, item 2): the in-flight battery estimator fed quadpath-sim-vehicle's
battery_state_t over real LCM, between real processes, and what controller_status_t says is left, checked against
what the simulated pack then does: the time the cut-off is really reached, and the voltage at the path's end."""
import json
import math
import subprocess
import sys

import pytest

from lcm_fixtures import private_netns  # noqa: F401 (fixture)

SOC0 = 0.10          # the simulated pack starts nearly empty, so its cut-off is reached within the run
SIM_S = 52.0         # quadpath-sim-vehicle --duration [s]
NODE_S = 50.0        # quadpath-node --duration [s]
PATH = "line:length=40"  # open: the path has an end, reached after about 20 s
GARBAGE = 5          # datagrams on the battery channel that are not a battery_state_t
CUTOFF_V = 9.0       # the 3S pack's cut-off, 3 x 3.0 V (BatteryParams.cutoff_cell_voltage)

SCRIPT = r'''
import json, subprocess, sys, time, lcm
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import battery_state_t, controller_status_t, velocity_command_t
SOC0, SIM_S, NODE_S, PATH, GARBAGE = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4], int(sys.argv[5])
lc = lcm.LCM()
batt, status, cmds = [], [], []
def on_battery(c, d):
    try:
        batt.append(battery_state_t.decode(d))
    except ValueError:  # our own garbage
        pass
lc.subscribe("QUADPATH_BATTERY", on_battery)
lc.subscribe("QUADPATH_STATUS", lambda c, d: status.append(controller_status_t.decode(d)))
lc.subscribe("QUADPATH_COMMAND", lambda c, d: cmds.append(velocity_command_t.decode(d)))
sim = subprocess.Popen([find_executable("quadpath-sim-vehicle"), "--start", "0,0,1,0", "--duration", str(SIM_S),
                        "--battery", "ardrone2_3s1050,initial_soc=%r" % SOC0],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
node = subprocess.Popen([find_executable("quadpath-node"), "--path", PATH, "--duration", str(NODE_S),
                         "--status-rate", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
end = time.monotonic() + SIM_S + 15.0
sent = 0
while time.monotonic() < end and (sim.poll() is None or node.poll() is None):
    lc.handle_timeout(20)
    if sent < GARBAGE and len(batt) > 20:
        lc.publish("QUADPATH_BATTERY", b"\x00" * (3 + sent))
        sent += 1
for p in (sim, node):
    if p.poll() is None:
        p.terminate()
so, se = sim.communicate(timeout=10)
no, ne = node.communicate(timeout=10)
F = [f for f in controller_status_t.__slots__ if f.startswith(("reserve_", "battery_"))]
print(json.dumps({"sim_rc": sim.returncode, "node_rc": node.returncode, "node_out": no, "node_err": ne, "sim_err": se,
                  "garbage": sent, "battery": [[b.utime, b.voltage, b.soc] for b in batt],
                  "status": [dict(utime=s.utime, **{f: getattr(s, f) for f in F}) for s in status],
                  "commands": [[c.utime, c.status, *c.velocity_body] for c in cmds]}))
'''


@pytest.fixture(scope="module")
def run(private_netns):
    from quadpath.onboard.netns import netns_command

    r = subprocess.run(netns_command([sys.executable, "-c", SCRIPT, str(SOC0), str(SIM_S), str(NODE_S), PATH,
                                      str(GARBAGE)]), capture_output=True, text=True, timeout=SIM_S + 60)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["sim_rc"] == 0 and res["node_rc"] == 0, res["node_err"] + res["sim_err"]
    t0 = res["battery"][0][0]
    res["t"] = lambda utime: (utime - t0) * 1e-6
    below = [b for b in res["battery"] if b[1] < CUTOFF_V]
    assert below, "the simulated pack never reached its cut-off: the run proves nothing"
    res["t_cutoff"] = res["t"](below[0][0])
    ended = [c for c in res["commands"] if c[1] == 1]  # STATUS_END_REACHED
    assert ended, "the vehicle never reached the path's end"
    res["t_end"] = res["t"](ended[0][0])
    res["v_end"] = next(b[1] for b in res["battery"] if b[0] >= ended[0][0])
    return res


def _live(run):
    return [s for s in run["status"] if s["battery_states"] > 20]


def test_the_status_carries_the_reserve_once_battery_states_arrive(run):
    assert len(_live(run)) > 50
    last = run["status"][-1]
    assert last["battery_states"] > 400                       # 10 Hz for ~50 s
    assert last["battery_states_invalid"] >= run["garbage"] == GARBAGE  # the garbage counted, not used
    assert "energy reserve (ardrone2_3s1050" in run["node_out"]
    for c in run["commands"]:
        assert all(math.isfinite(v) for v in c[2:]), c


def test_the_state_of_charge_follows_the_pack(run):
    battery = run["battery"]
    for s in _live(run):
        truth = min(battery, key=lambda b: abs(b[0] - s["utime"]))[2]
        assert s["reserve_soc"] == pytest.approx(truth, abs=1.5), s
        assert 0.0 < s["reserve_r0_ohm"] < 0.1


def test_the_time_left_is_the_time_the_cut_off_is_really_reached(run):
    checked = 0
    for s in _live(run):
        left = run["t_cutoff"] - run["t"](s["utime"])
        if left < 3.0:
            continue
        assert s["reserve_time_s"] == pytest.approx(left, abs=max(3.0, 0.1 * left)), s
        if run["t"](s["utime"]) > run["t_end"]:  # at the path's end, the cut-off not yet reached: not empty
            assert s["reserve_empty"] == 0, s
        checked += 1
    assert checked > 30


def test_the_landing_voltage_is_the_voltage_at_the_paths_end(run):
    # the time to the end is the speed profile's over the rest of the path, so it holds from take-off on
    near = [s for s in _live(run) if run["t"](s["utime"]) < run["t_end"] - 0.5]
    assert near
    for s in near:
        assert s["reserve_landing_voltage"] == pytest.approx(run["v_end"], abs=0.1), s
        assert s["reserve_empty"] == 0


def test_past_the_cut_off_it_says_empty_never_a_voltage(run):
    after = [s for s in run["status"] if run["t"](s["utime"]) > run["t_cutoff"] + 1.0]
    assert after, "no status after the cut-off"
    for s in after:
        assert s["reserve_empty"] == 1 and s["reserve_time_s"] == 0.0
        assert math.isnan(s["reserve_landing_voltage"])
