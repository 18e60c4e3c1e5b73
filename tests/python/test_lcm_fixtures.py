"""lcm_fixtures: without network namespaces the multi-process LCM tests skip, except under CI=true, where
they must fail (a CI run that silently skipped every LCM test would look green)."""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

PROBE = '''
import quadpath.onboard.netns as netns


def _unavailable():
    raise netns.NetnsError("simulated: namespaces unavailable")


netns.check_private_netns = _unavailable
from lcm_fixtures import private_netns  # noqa: E402,F401


def test_needs_a_namespace(private_netns):
    pass
'''


def run_probe(tmp_path, ci):
    f = tmp_path / "test_probe_netns.py"
    f.write_text(PROBE)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    env["PYTHONPATH"] = HERE + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", str(f)],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=60)


def test_skips_with_the_reason_outside_ci(tmp_path):
    r = run_probe(tmp_path, None)
    assert r.returncode == 0, r.stdout
    assert "1 skipped" in r.stdout and "simulated: namespaces unavailable" in r.stdout


def test_fails_with_the_reason_under_ci(tmp_path):
    r = run_probe(tmp_path, "true")
    assert r.returncode == 1, r.stdout
    assert "CI=true but no private network namespace" in r.stdout and "simulated" in r.stdout
