"""quadpath-sim-vehicle: the simulator's vehicle and battery over real LCM, in real time."""
import json
import math
import subprocess
import sys

import pytest

from lcm_fixtures import private_netns  # noqa: F401 (fixture)
from quadpath.onboard.apps import find_executable

SIM_S = 5.0  # the vehicle's --duration [s]: 2.7 s of script after its first state, plenty of slack

SCRIPT = r'''
SIM_S = %r
import json, subprocess, sys, time, lcm
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import vehicle_state_t, velocity_command_t, battery_state_t
lc = lcm.LCM()
states, batt = [], []
t0 = time.monotonic()
lc.subscribe("QUADPATH_STATE", lambda c, d: states.append((time.monotonic() - t0, vehicle_state_t.decode(d))))
lc.subscribe("QUADPATH_BATTERY", lambda c, d: batt.append(battery_state_t.decode(d)))
sim = subprocess.Popen([find_executable("quadpath-sim-vehicle"), "--start", "1,2,1.5,0", "--duration", str(SIM_S),
                        "--stats-json", sys.argv[1]], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
def pump(seconds, cmd=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if cmd is not None:
            c = velocity_command_t(); c.velocity_body = cmd; lc.publish("QUADPATH_COMMAND", c.encode())
        lc.handle_timeout(20)
# The clock starts at the first state heard, so the start-up time of the vehicle eats into nothing.
deadline = time.monotonic() + 15.0
while not states and time.monotonic() < deadline and sim.poll() is None:
    lc.handle_timeout(20)
if not states:
    sim.kill()
    sys.exit("no state from quadpath-sim-vehicle within 15 s: " + sim.communicate()[1])
pump(1.2)                                      # no command: hover
t_cmd = time.monotonic() - t0
pump(1.5, [1.0, 0.0, 0.0, 0.0])                # 1 m/s forward
t_stop = time.monotonic() - t0
bad = velocity_command_t(); bad.velocity_body = [float("nan"), 0, 0, 0]
lc.publish("QUADPATH_COMMAND", bad.encode())
deadline = time.monotonic() + 15.0
while sim.poll() is None and time.monotonic() < deadline:  # keep listening until the vehicle stops
    lc.handle_timeout(20)
out, err = sim.communicate(timeout=10)
print(json.dumps({"rc": sim.returncode, "stdout": out, "stderr": err, "t_cmd": t_cmd, "t_stop": t_stop,
    "states": [[t, *s.position, s.yaw, *s.velocity_body, s.seq, s.source] for t, s in states],
    "battery": [[b.soc, b.voltage, b.current, b.power, b.energy_wh] for b in batt]}))
''' % SIM_S


@pytest.fixture(scope="module")
def run(private_netns, tmp_path_factory):
    from quadpath.onboard.netns import netns_command

    stats = tmp_path_factory.mktemp("sim") / "stats.json"
    r = subprocess.run(netns_command([sys.executable, "-c", SCRIPT, str(stats)]), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res["stats"] = json.loads(stats.read_text())
    return res


def test_hovers_in_place_without_commands(run):
    hover = [s for s in run["states"] if s[0] < run["t_cmd"]]
    assert len(hover) > 50
    for s in hover:
        assert s[1:4] == pytest.approx([1.0, 2.0, 1.5], abs=1e-3)


def test_flies_forward_under_a_velocity_command(run):
    moving = [s for s in run["states"] if run["t_cmd"] + 1.0 < s[0] < run["t_stop"]]
    assert moving
    last = moving[-1]
    assert last[1] > 1.5                      # moved along +x (yaw 0)
    assert abs(last[2] - 2.0) < 0.1
    assert last[5] == pytest.approx(1.0, abs=0.25)  # body v_ax approaching the command


def test_states_are_sequenced_in_real_time(run):
    seqs = [s[8] for s in run["states"]]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert run["states"][0][9] == "quadpath-sim-vehicle"
    st = run["stats"]
    assert st["ticks"] == round(SIM_S * 100) and st["simulated_s"] == pytest.approx(SIM_S)


def test_battery_discharges_at_about_the_hover_power(run):
    b = run["battery"]
    assert len(b) >= 30  # 10 Hz over the 5 s run, all of it listened to
    assert b[-1][0] < b[0][0] <= 100.0          # SOC [%] falls
    assert 45.0 < b[5][3] < 65.0                 # ~55 W in hover (models.md section 3)
    assert 10.0 < b[-1][1] < 12.8                # a 3S pack's terminal voltage
    assert b[-1][4] > 0.0


def test_nan_command_is_rejected_and_counted(run):
    assert run["stats"]["commands_rejected"] == 1
    assert run["rc"] == 0


@pytest.mark.parametrize("args, names", [(["--rate", "x"], "--rate"), (["--vehicle", "blimp"], "blimp"),
                                         (["--start", "1,2"], "--start"), (["--nope"], "--nope")])
def test_bad_flags_exit_2_naming_the_problem(args, names):
    r = subprocess.run([find_executable("quadpath-sim-vehicle"), *args], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and names in r.stderr


HOSTILE = r'''
import json, random, subprocess, sys, time, lcm
from quadpath.onboard.apps import find_executable
from quadpath.onboard.msgs import vehicle_state_t, velocity_command_t
lc = lcm.LCM()
states = []
lc.subscribe("QUADPATH_STATE", lambda c, d: states.append(vehicle_state_t.decode(d).seq))
sim = subprocess.Popen([find_executable("quadpath-sim-vehicle"), "--duration", "2.5", "--stats-json", sys.argv[1],
                        "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
deadline = time.monotonic() + 15.0
while not states and time.monotonic() < deadline:
    lc.handle_timeout(20)
rng = random.Random(3)
good = velocity_command_t().encode()
sent = 0
end = time.monotonic() + 1.5
while time.monotonic() < end:  # about 1 kHz of commands that must all be rejected
    kind = sent % 4
    if kind == 0:
        data = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 200)))
    elif kind == 1:
        data = good[:rng.randint(0, len(good) - 1)]
    elif kind == 2:
        data = good + bytes(rng.randint(1, 100))
    else:
        data = vehicle_state_t().encode()  # another type on the command channel
    lc.publish("QUADPATH_COMMAND", data)
    sent += 1
    lc.handle_timeout(1)
out, err = sim.communicate(timeout=15)
print(json.dumps({"rc": sim.returncode, "err": err, "sent": sent, "states": len(states)}))
'''


def test_hostile_commands_are_rejected_counted_and_the_vehicle_keeps_its_rate(private_netns, tmp_path):  # noqa: F811
    from quadpath.onboard.netns import netns_command

    stats = tmp_path / "stats.json"
    r = subprocess.run(netns_command([sys.executable, "-c", HOSTILE, str(stats)]), capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["rc"] == 0, res["err"]
    st = json.loads(stats.read_text())
    assert st["commands_rejected"] == st["commands_received"] == res["sent"] > 300
    assert st["ticks"] == 250  # 2.5 s at 100 Hz, every tick run through the flood
    assert st["hold_ticks"] == st["ticks"]  # no command accepted: it held a hover throughout


@pytest.mark.parametrize("args, names", [(["--battery", "4x5000"], "series_cells"),
                                         (["--battery", "4s5000,volts=3"], "volts"),
                                         (["--vehicle", "mass=-1"], "mass"),
                                         (["--battery", "@/nonexistent/pack.txt"], "/nonexistent/pack.txt")])
def test_vehicle_and_battery_specs_are_the_analyzers_and_bad_ones_exit_2(args, names):
    """One parser of specs in the core (model_spec.hpp): the same errors as quadpath-analyze's."""
    r = subprocess.run([find_executable("quadpath-sim-vehicle"), *args], capture_output=True, text=True, timeout=10)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and names in r.stderr
    from quadpath.analysis.cli import main

    if not args[1].startswith("@"):
        flag = args[0]
        assert main(["/dev/null", flag, args[1]]) == 2
