#!/usr/bin/env bash
# Idempotent set-up on a fresh Debian machine: Debian packages (only those missing), a virtual environment in
# .venv with quadpath's Python dependencies, and the build of the package itself (incremental).
# Sourced or run by scripts/test.sh and scripts/demo.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

APT_PACKAGES=(build-essential pkg-config libeigen3-dev nlohmann-json3-dev libgtest-dev liblcm-dev liblcm-bin iproute2 util-linux chromium)
missing=()
for p in "${APT_PACKAGES[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v ninja >/dev/null 2>&1 || missing+=(ninja-build)
# A venv needs ensurepip (python3-venv on Debian's python3); the extension needs Python.h (python3-dev).
python3 -c 'import ensurepip' >/dev/null 2>&1 || missing+=(python3-venv)
inc="$(python3 -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
[ -f "$inc/Python.h" ] || missing+=(python3-dev)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating the virtual environment .venv"
  python3 -m venv .venv
fi
PY="$ROOT/.venv/bin/python"
stamp=.venv/.quadpath-deps
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing Python build and test dependencies"
  "$PY" -m pip install -q --upgrade pip
  # The build requirements of pyproject.toml (the build below runs without isolation, in .venv; pymavlink's
  # generator makes the MAVLink C headers for quadpath-mavlink).
  "$PY" -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" "pymavlink>=2.4.40"
  touch "$stamp"
fi
echo "setup: building and installing quadpath into .venv"
"$PY" -m pip install -q --no-build-isolation ".[test]"
