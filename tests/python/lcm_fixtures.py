"""Fixtures shared by the LCM tests (imported by name from test_node*.py, test_record*.py)."""
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="session")
def private_netns():
    """Skips when this machine cannot make a private network namespace (says so; never fakes it)."""
    from quadpath.netns import NetnsError, check_private_netns

    try:
        check_private_netns()
    except NetnsError as exc:
        pytest.skip(f"no private network namespace: {exc}")
    return True


@pytest.fixture
def lcm_scenario(private_netns):
    """Runs lcm_harness.py with a scenario dict inside a fresh private network namespace; returns its JSON."""
    from quadpath.netns import netns_command

    def run(spec, url=None, timeout=60):
        args = [sys.executable, os.path.join(HERE, "lcm_harness.py"), json.dumps(spec)]
        cmd = netns_command(args, url) if url else netns_command(args)
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        assert r.returncode == 0, f"harness failed ({r.returncode}): {r.stderr[-3000:]}"
        return json.loads(r.stdout.strip().splitlines()[-1])

    return run
