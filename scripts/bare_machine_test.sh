#!/usr/bin/env bash
# Proof that the binary wheel runs on a bare machine (issue 24): a minimal Debian 12 root made with debootstrap,
# holding python3 and no compiler, no Eigen, no LCM, no GLib. In it: a venv, `pip install WHEEL` (its
# dependencies from PyPI) timed, then quadpath-analyze on a shared PX4 log, quadpath-node --help and a short
# quadpath-fly (the node against the simulated vehicle over LCM, in a private network namespace). Prints the
# timings. Run as root (debootstrap, chroot, mount).
#
#   sudo bash scripts/bare_machine_test.sh dist/quadpath-*.whl
#
# The root is kept in QUADPATH_BARE_ROOT (default /tmp/quadpath-bare-root) and reused when it exists, so a rerun
# skips debootstrap (and pip's cache in it skips the downloads); delete the folder for a fresh one. The only
# packages added to the minimal root are iproute2 (`ip`, which quadpath-fly's private network namespace needs
# beside util-linux's `unshare`) and, after quadpath's own binaries have run without it, libglib2.0-0 for the
# PyPI lcm wheel that quadpath-fly's recorder imports (that wheel links the system's GLib).
set -euo pipefail

if [[ $# -ne 1 || ! -f $1 || $1 != *.whl ]]; then
  echo "usage: sudo bash scripts/bare_machine_test.sh WHEEL (a .whl file; bash scripts/wheel.sh OUTDIR makes it)" >&2
  exit 2
fi
if [[ $(id -u) -ne 0 ]]; then
  echo "scripts/bare_machine_test.sh: needs root (debootstrap, chroot, mount /proc)" >&2
  exit 2
fi
WHEEL=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
ROOT=${QUADPATH_BARE_ROOT:-/tmp/quadpath-bare-root}
MIRROR=${QUADPATH_DEBIAN_MIRROR:-http://deb.debian.org/debian}
# A real flight from the shared samples (MANIFEST.md: a hexacopter losing a motor, 44 s, 39 s airborne).
LOG=${QUADPATH_BARE_LOG:-$REPO/../shared/samples/px4/motor_failure.ulg}
[[ -f $LOG ]] || { echo "scripts/bare_machine_test.sh: no log $LOG (set QUADPATH_BARE_LOG)" >&2; exit 2; }

declare -a TIMES=()
FAILED=0
timed() {  # timed LABEL COMMAND...: runs it, records its wall time and exit code (a failure fails the script)
  local label=$1 s e rc=0
  shift
  s=$(date +%s.%N)
  "$@" || rc=$?
  e=$(date +%s.%N)
  TIMES+=("$(printf '%-52s %7.1f s  exit %d' "$label" "$(echo "$e - $s" | bc)" "$rc")")
  if [[ $rc -ne 0 ]]; then FAILED=1; fi
}
# Where this machine's network intercepts TLS, pip needs the host's CA bundle (PIP_CERT, else the system one's
# extra authorities): it is copied into the root and named there, nothing else of the host's pip settings.
HOST_CA=${PIP_CERT:-}
in_root() {  # a clean environment inside the root (no host PIP_* settings but the CA bundle, no host PATH)
  chroot "$ROOT" /usr/bin/env -i HOME=/root LANG=C.UTF-8 PATH=/qp/venv/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    ${HOST_CA:+PIP_CERT=/etc/ssl/certs/host-ca-bundle.crt} \
    ${https_proxy:+https_proxy=$https_proxy} ${http_proxy:+http_proxy=$http_proxy} "$@"
}
command -v bc >/dev/null || { echo "scripts/bare_machine_test.sh: needs bc (apt-get install bc)" >&2; exit 2; }

# ---- the root: made once, reused ----
if [[ -x $ROOT/usr/bin/python3 ]]; then
  echo "reusing the Debian root $ROOT (delete it for a fresh one)"
else
  command -v debootstrap >/dev/null || apt-get install -y debootstrap
  timed "debootstrap (minbase + python3, once)" \
    debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates bookworm "$ROOT" "$MIRROR"
fi
cp /etc/resolv.conf "$ROOT/etc/resolv.conf"
if [[ -n $HOST_CA ]]; then cp "$HOST_CA" "$ROOT/etc/ssl/certs/host-ca-bundle.crt"; fi
mount -t proc proc "$ROOT/proc"
trap 'umount "$ROOT/proc" 2>/dev/null || true' EXIT
if ! in_root sh -c 'command -v ip' >/dev/null; then
  timed "apt-get install iproute2 (once)" in_root sh -c \
    'apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends iproute2 >/dev/null'
fi

# ---- what the root does not hold ----
echo "the root: $(in_root python3 --version), $(in_root sh -c '. /etc/os-release; echo $PRETTY_NAME')"
for tool in cc gcc g++ c++ clang cmake; do
  if in_root sh -c "command -v $tool" >/dev/null; then echo "FAIL: the root has $tool" >&2; exit 1; fi
done
for pattern in 'usr/include/eigen3' 'usr/lib/x86_64-linux-gnu/liblcm*' 'usr/lib/x86_64-linux-gnu/libglib-2.0*'; do
  if compgen -G "$ROOT/$pattern" >/dev/null; then echo "FAIL: the root has $pattern" >&2; exit 1; fi
done
echo "the root has no compiler, no CMake, no Eigen, no liblcm, no GLib"

# ---- the wheel, installed and run ----
rm -rf "$ROOT/qp"
mkdir -p "$ROOT/qp/out"
cp "$WHEEL" "$LOG" "$ROOT/qp/"
W=/qp/$(basename "$WHEEL")
L=/qp/$(basename "$LOG")
timed "python3 -m venv" in_root python3 -m venv /qp/venv
if in_root sh -c 'ls /root/.cache/pip >/dev/null 2>&1'; then CACHED="pip's cache from an earlier run"; else CACHED="nothing cached"; fi
timed "pip install WHEEL (deps from PyPI; $CACHED)" in_root pip install -q "$W"
echo "--- pip list ---"; in_root pip list 2>/dev/null | grep -i -E '^(quadpath|numpy|pandas|lcm|mcap|rosbags|pymavlink|matplotlib|bokeh) '
echo "--- quadpath-analyze $L ---"
timed "quadpath-analyze (a 44 s PX4 flight)" in_root quadpath-analyze "$L"
echo "--- quadpath-node --help (first lines) ---"
in_root quadpath-node --help | head -5
timed "quadpath-node --help" in_root sh -c 'quadpath-node --help >/dev/null'
echo "--- ldd quadpath-node's binary: every library found, liblcm and GLib from the wheel ---"
in_root sh -c "for f in /qp/venv/bin/quadpath-node \$(find /qp/venv/lib -path '*quadpath*' -name 'quadpath-node*' -type f); do
  if head -c4 \$f | grep -q ELF; then ldd \$f; fi; done" | grep -E 'lcm|glib|not found' || true
# The PyPI lcm wheel (quadpath-fly's recorder imports it) links the system's GLib, which the manylinux policy
# assumes present and a minimal Debian lacks: `import lcm` fails there. quadpath's own binaries ran above
# without it; for the flight, Debian's GLib is added (one runtime library, no compiler or LCM).
if ! in_root python3 -c 'import lcm' 2>/dev/null && ! in_root sh -c 'ls /usr/lib/x86_64-linux-gnu/libglib-2.0.so.0' >/dev/null 2>&1; then
  echo "import lcm fails without GLib (the PyPI lcm wheel links the system's): apt-get install libglib2.0-0"
  timed "apt-get install libglib2.0-0 (for the lcm wheel)" in_root sh -c \
    'apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends libglib2.0-0 >/dev/null'
fi
echo "--- quadpath-fly --duration 10 ---"
timed "quadpath-fly --duration 10" in_root sh -c 'cd /qp/out && quadpath-fly --duration 10'
in_root sh -c 'dpkg -s libglib2.0-0 >/dev/null 2>&1 && dpkg --purge libglib2.0-0 >/dev/null' || true  # bare again for a rerun
echo "--- the C++ package: quadpath.cmake_prefix() ---"
in_root python3 -c 'import quadpath; print(quadpath.cmake_prefix())'
ls "$ROOT$(in_root /qp/venv/bin/python -c 'import quadpath; print(quadpath.cmake_prefix())')/lib/cmake/quadpath"

echo
echo "=== timings (wheel $(basename "$WHEEL"), $(du -h "$WHEEL" | cut -f1)) ==="
printf '%s\n' "${TIMES[@]}"
exit $FAILED
