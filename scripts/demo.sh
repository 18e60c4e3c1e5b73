#!/usr/bin/env bash
# The main job: a short demonstration of quadpath (set-up included on a fresh Debian machine).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh >&2
exec "$ROOT/.venv/bin/quadpath-demo" "$@"
