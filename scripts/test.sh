#!/usr/bin/env bash
# Every test: the C++ suite (GoogleTest via ctest), the installed-library example, and the Python suite (pytest).
# Does its own set-up on a fresh Debian machine (scripts/setup.sh).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export PATH="$ROOT/.venv/bin:$PATH"
JOBS="${JOBS:-2}"

echo "== C++ build and tests =="
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release -DQUADPATH_BUILD_TESTS=ON -DQUADPATH_BUILD_APPS=ON -DQUADPATH_WERROR=ON \
  -DPython_EXECUTABLE="$ROOT/.venv/bin/python" >/dev/null
cmake --build build/cpp -j"$JOBS"
ctest --test-dir build/cpp --output-on-failure -j"$JOBS"

echo "== C++ consumer example (find_package(quadpath) against the installed library) =="
rm -rf build/install build/example
cmake -S . -B build/core-install -G Ninja -DCMAKE_BUILD_TYPE=Release -DQUADPATH_BUILD_APPS=OFF >/dev/null
cmake --build build/core-install -j"$JOBS" >/dev/null
cmake --install build/core-install --prefix build/install --component devel >/dev/null
cmake -S examples/consumer -B build/example -G Ninja -DCMAKE_PREFIX_PATH="$ROOT/build/install" >/dev/null
cmake --build build/example -j"$JOBS" >/dev/null
./build/example/follow_ellipse

echo "== Python tests =="
cd "$ROOT"
python -m pytest tests/python -q "$@"
