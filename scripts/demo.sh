#!/usr/bin/env bash
# The main job: quadpath-node flies the paper's ellipse against the simulated vehicle over LCM (in a private
# network namespace), the flight is recorded (LCM log + MCAP) and analysed (set-up included on a fresh machine).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh >&2
exec "$ROOT/.venv/bin/quadpath-fly" "$@"
