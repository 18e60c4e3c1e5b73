#!/usr/bin/env bash
# Builds quadpath's binary wheel as a user gets it (issue 24) and leaves the repaired wheel in OUTDIR:
#   1. the sdist, from the committed tree (git archive HEAD; the working tree when this is no git checkout);
#   2. the wheel, built FROM that sdist (so the sdist is proven to build), without build isolation, with the
#      build requirements of PYTHON (default: .venv's, which scripts/setup.sh made);
#   3. auditwheel repair: liblcm and GLib (the executables' and _core's) bundled, tagged manylinux for this
#      glibc (or PLAT).
# Nothing is written into the source tree: the work happens in a temporary folder, removed at exit.
#
#   bash scripts/wheel.sh OUTDIR          PYTHON=... PLAT=manylinux_2_36_x86_64 KEEP=1 (keep the work folder)
set -euo pipefail

if [[ $# -ne 1 || $1 == -* ]]; then
  echo "usage: bash scripts/wheel.sh OUTDIR" >&2
  exit 2
fi
OUT=$(mkdir -p "$1" && cd "$1" && pwd)
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PY=${PYTHON:-$REPO/.venv/bin/python}
PLAT=${PLAT:-manylinux_2_36_x86_64}
for mod in build scikit_build_core pybind11 pymavlink auditwheel; do
  if ! "$PY" -c "import $mod" 2>/dev/null; then
    echo "scripts/wheel.sh: $PY cannot import $mod: $PY -m pip install build auditwheel patchelf" \
         "scikit-build-core pybind11 pymavlink" >&2
    exit 2
  fi
done
if ! command -v patchelf >/dev/null && [[ ! -x $(dirname "$PY")/patchelf ]]; then
  echo "scripts/wheel.sh: auditwheel needs patchelf: $PY -m pip install patchelf" >&2
  exit 2
fi
export PATH="$(dirname "$PY"):$PATH"  # patchelf, cmake and ninja of that environment first

WORK=$(mktemp -d /tmp/quadpath-wheel.XXXXXX)
if [[ -z ${KEEP:-} ]]; then trap 'rm -rf "$WORK"' EXIT; else echo "work folder: $WORK"; fi
t0=$(date +%s)
stamp() { echo "[wheel.sh +$(( $(date +%s) - t0 )) s] $*"; }

# ---- 1. the sdist ----
if git -C "$REPO" rev-parse --git-dir >/dev/null 2>&1; then
  mkdir "$WORK/tree"
  git -C "$REPO" archive HEAD | tar -x -C "$WORK/tree"
  SRC=$WORK/tree
  stamp "sources: git archive HEAD ($(git -C "$REPO" rev-parse --short HEAD))"
else
  SRC=$REPO
fi
"$PY" -m build --sdist --no-isolation --outdir "$WORK/sdist" "$SRC" >"$WORK/sdist.log" 2>&1 \
  || { cat "$WORK/sdist.log" >&2; exit 1; }
SDIST=$(ls "$WORK"/sdist/quadpath-*.tar.gz)
stamp "sdist: $(basename "$SDIST") ($(tar -tzf "$SDIST" | wc -l) files)"

# ---- 2. the wheel, from the sdist ----
mkdir "$WORK/unpacked"
tar -xzf "$SDIST" -C "$WORK/unpacked"
"$PY" -m pip wheel -v "$WORK"/unpacked/quadpath-* --no-deps --no-build-isolation -w "$WORK/wheel"  # -v: each compile as it runs
WHEEL=$(ls "$WORK"/wheel/quadpath-*.whl)
stamp "wheel: $(basename "$WHEEL")"

# ---- 3. repaired: the shared libraries it needs beyond the manylinux set, bundled ----
"$PY" -m auditwheel show "$WHEEL"
"$PY" -m auditwheel repair --plat "$PLAT" -w "$WORK/repaired" "$WHEEL"
REPAIRED=$(ls "$WORK"/repaired/quadpath-*.whl)
# GLib (which liblcm links) is on the manylinux policy's list of libraries a system provides, so auditwheel
# leaves it out; a minimal Debian has none (scripts/bare_machine_test.sh). It goes into quadpath.libs/ beside
# liblcm, whose RPATH is that folder, with what it links (libpcre2-8), and the wheel's RECORD is rewritten.
"$PY" - "$REPAIRED" <<'PYEOF'
import base64, hashlib, os, subprocess, sys, tempfile, zipfile
whl = sys.argv[1]
found = {}
for lib in ("libglib-2.0.so.0", "libpcre2-8.so.0"):
    path = subprocess.run(["sh", "-c", f"ldconfig -p | awk '$1 == \"{lib}\" && /x86-64/ {{print $NF; exit}}'"],
                          capture_output=True, text=True).stdout.strip()
    if not path:
        sys.exit(f"scripts/wheel.sh: {lib} not found on this machine (Debian: libglib2.0-0)")
    found[lib] = os.path.realpath(path)
with tempfile.TemporaryDirectory() as tmp:
    with zipfile.ZipFile(whl) as z:
        z.extractall(tmp)
        names = z.namelist()
        modes = {i.filename: i.external_attr for i in z.infolist()}  # extractall drops the executable bits
    libs = next(os.path.dirname(n) for n in names if n.endswith(".libs/") or "/" in n and n.split("/")[0].endswith(".libs"))
    libs = libs.split("/")[0]
    for lib, src in found.items():
        dst = os.path.join(tmp, libs, lib)
        with open(src, "rb") as f, open(dst, "wb") as g:
            g.write(f.read())
        os.chmod(dst, 0o755)
        subprocess.run(["patchelf", "--set-rpath", "$ORIGIN", dst], check=True)
        names.append(f"{libs}/{lib}")
    record = next(n for n in names if n.endswith(".dist-info/RECORD"))
    rows = []
    for n in sorted(set(names)):
        full = os.path.join(tmp, n)
        if n == record or n.endswith("/") or not os.path.isfile(full):
            continue
        data = open(full, "rb").read()
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        rows.append(f"{n},sha256={digest},{len(data)}")
    rows.append(f"{record},,")
    with open(os.path.join(tmp, record), "w") as f:
        f.write("\n".join(rows) + "\n")
    os.remove(whl)
    with zipfile.ZipFile(whl, "w", zipfile.ZIP_DEFLATED) as z:
        for n in sorted(set(names), key=lambda n: (n == record, n)):
            full = os.path.join(tmp, n)
            if os.path.isfile(full):
                info = zipfile.ZipInfo(n, date_time=(2026, 1, 1, 0, 0, 0))
                info.external_attr = modes.get(n, 0o100755 << 16)  # a new file: regular, rwxr-xr-x
                info.compress_type = zipfile.ZIP_DEFLATED
                with open(full, "rb") as f:
                    z.writestr(info, f.read())
print("bundled:", ", ".join(f"{k} ({v})" for k, v in found.items()))
PYEOF
"$PY" -m auditwheel show "$REPAIRED"
cp "$REPAIRED" "$OUT/"
stamp "repaired wheel: $OUT/$(basename "$REPAIRED") ($(du -h "$REPAIRED" | cut -f1))"
