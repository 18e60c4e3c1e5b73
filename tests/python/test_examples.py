"""Examples are tests (conventions.md): every Python program in examples/ runs and exits 0, as a user runs it.
The C++ ones are built against the installed library and run by scripts/test.sh."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PROGRAMS = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))


def test_every_cpp_example_has_a_cmake_target_and_is_run_by_the_test_command():
    cmake = (EXAMPLES / "CMakeLists.txt").read_text()
    test_sh = (EXAMPLES.parent / "scripts" / "test.sh").read_text()
    for cpp in sorted(EXAMPLES.glob("[0-9][0-9]_*.cpp")):
        assert cpp.stem in cmake, cpp.name
        assert cpp.stem in test_sh, cpp.name


@pytest.mark.parametrize("program", PROGRAMS)
def test_python_example_runs(program, tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLES / program)], capture_output=True, text=True, timeout=600,
                       cwd=tmp_path, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert program.split(".")[0] in r.stdout  # each prints its own name with its result
