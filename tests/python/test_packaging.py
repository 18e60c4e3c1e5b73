"""What quadpath ships (issue 24): a build for any x86-64 (no -march=native), an sdist that holds the whole
source and nothing built, and the C++ package's prefix inside the wheel. The wheel itself is built, repaired and
run on a bare Debian by scripts/wheel.sh and scripts/bare_machine_test.sh (docs/install.md has their output)."""
from __future__ import annotations

import re
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NATIVE = re.compile(r"-m(arch|tune|cpu)=native|-xHost|-march=\$\{")


def build_files() -> list[Path]:
    """Every file that sets compile flags: the CMake files (the top, cmake/, cpp/, bindings/) and pyproject."""
    files = [REPO / "CMakeLists.txt", REPO / "pyproject.toml"]
    for d in ("cmake", "cpp", "bindings"):
        files += sorted((REPO / d).rglob("CMakeLists.txt")) + sorted((REPO / d).rglob("*.cmake*"))
    return [f for f in files if f.is_file()]


def test_no_native_cpu_flags():
    """A wheel runs on any x86-64 machine: nothing is compiled for the build machine's CPU alone."""
    files = build_files()
    assert len(files) >= 4
    hits = [f"{f.relative_to(REPO)}:{n}: {line.strip()}" for f in files
            for n, line in enumerate(f.read_text().splitlines(), 1) if NATIVE.search(line)]
    assert not hits, hits


def test_the_native_check_catches_a_planted_flag():
    assert NATIVE.search("target_compile_options(quadpath_core PRIVATE -march=native)")
    assert NATIVE.search('set(CMAKE_CXX_FLAGS "${CMAKE_CXX_FLAGS} -mtune=native")')
    assert not NATIVE.search("target_compile_options(quadpath_core PRIVATE -fno-math-errno)")


@pytest.fixture(scope="module")
def sdist_names(tmp_path_factory) -> list[str]:
    """The file list of the sdist that scikit-build-core makes of this tree (its PEP 517 hook: seconds)."""
    pytest.importorskip("scikit_build_core", reason="the build backend (scripts/setup.sh installs it)")
    out = tmp_path_factory.mktemp("sdist")
    p = subprocess.run([sys.executable, "-c", "import sys; from scikit_build_core.build import build_sdist; "
                        "print(build_sdist(sys.argv[1]))", str(out)], cwd=REPO, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    name = p.stdout.strip().splitlines()[-1]
    with tarfile.open(out / name) as t:
        names = t.getnames()
    top = name[: -len(".tar.gz")]
    assert all(n == top or n.startswith(top + "/") for n in names)
    return [n[len(top) + 1:] for n in names if n != top]


def test_sdist_holds_the_whole_source(sdist_names):
    names = set(sdist_names)
    for f in ("CMakeLists.txt", "pyproject.toml", "PKG-INFO", "README.md", "cmake/quadpathConfig.cmake.in",
              "cmake/lcm_channels.cmake", "cpp/apps/CMakeLists.txt", "bindings/module.cpp",
              "python/quadpath/__init__.py", "python/quadpath/py.typed"):
        assert f in names, f
    tracked = subprocess.run(["git", "ls-files", "cpp", "bindings", "lcm_types", "cmake", "python"], cwd=REPO,
                             capture_output=True, text=True)
    if tracked.returncode == 0 and tracked.stdout.strip():  # a git checkout: every source file it tracks
        missing = [f for f in tracked.stdout.split() if f not in names and (REPO / f).exists()]
        assert not missing, missing
    assert {n for n in names if n.startswith("lcm_types/") and n.endswith(".lcm")}
    assert {n for n in names if n.startswith("cpp/include/quadpath/") and n.endswith(".hpp")}


def test_sdist_holds_nothing_built(sdist_names):
    bad = [n for n in sdist_names if re.match(r"(build|\.venv|site|\.ci|\.git)(/|$)", n)
           or n.endswith((".so", ".pyc", ".o", ".a")) or "__pycache__" in n or "/cmake_prefix/" in n]
    assert not bad, bad[:20]


def test_wheel_carries_the_cpp_package_in_the_python_package():
    """The devel component is installed into the wheel (pyproject's install.components), under
    quadpath/cmake_prefix/ (CMakeLists' install rules under SKBUILD), where quadpath.cmake_prefix() looks."""
    pyproject = (REPO / "pyproject.toml").read_text()
    m = re.search(r"^install\.components\s*=\s*\[([^\]]*)\]", pyproject, re.M)
    assert m and {"python", "devel"} <= set(re.findall(r'"([^"]+)"', m.group(1)))
    cmake = (REPO / "CMakeLists.txt").read_text()
    assert re.search(r"set\(QUADPATH_DEVEL_INCLUDEDIR quadpath/cmake_prefix/include\)", cmake)
    assert re.search(r"set\(QUADPATH_DEVEL_LIBDIR quadpath/cmake_prefix/lib\)", cmake)


def test_cmake_prefix():
    import quadpath

    try:
        prefix = Path(quadpath.cmake_prefix())
    except FileNotFoundError as e:  # a source checkout: no prefix inside the package
        assert "cmake_prefix" in str(e) and "cmake --install" in str(e)
        return
    assert (prefix / "lib" / "cmake" / "quadpath" / "quadpathConfig.cmake").is_file()
    assert (prefix / "lib" / "libquadpath_core.a").is_file()
    assert (prefix / "include" / "quadpath" / "core" / "controller.hpp").is_file()
