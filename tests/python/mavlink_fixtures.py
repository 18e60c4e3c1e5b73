"""Runs a scenario of mavlink_scenarios.py in a fresh private network namespace and returns its JSON."""
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def run_scenario(name, timeout=120, **options):
    """The scenario's result (the last JSON line it prints); fails the test when it does not finish."""
    from quadpath.onboard.netns import netns_command

    args = [sys.executable, os.path.join(HERE, "mavlink_scenarios.py"), name, json.dumps(options)]
    r = subprocess.run(netns_command(args), capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"scenario {name} failed ({r.returncode}): {r.stderr[-4000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])
