#!/usr/bin/env bash
# Build the wheel, install it in a fresh virtual environment outside the checkout and use it from
# another folder: the installed package must find its bundled workbook, cycles and EPA tables
# without a source tree, and serve the dashboard (the main job) on its bundled workbook.
# Usage: bash scripts/check_wheel.sh   (PYTHON=python3.X to pick one)
#   - the wheel is built from the checkout's tracked and new (not ignored) files, so stale
#     build/ or egg-info folders cannot hide a missing package-data entry
#   - dependencies come from the package index through pip's cache (fast after the first time)
#   - numba compiles the engine once in the new environment (NUMBA_CACHE_DIR in the temp folder)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PYTHON=${PYTHON:-python3}
TMP=$(mktemp -d "${TMPDIR:-/tmp}/fastsim_panel-wheel.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
case "$TMP" in "$ROOT"/*) echo "check_wheel: temp folder $TMP is inside the checkout" >&2; exit 1;; esac
t0=$SECONDS

# 1. a clean copy of the sources (tracked + untracked-not-ignored files that exist)
mkdir -p "$TMP/src" "$TMP/dist" "$TMP/work" "$TMP/cache"
if git -C "$ROOT" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  git -C "$ROOT" ls-files -z --cached --others --exclude-standard \
    | while IFS= read -r -d '' f; do [ -f "$f" ] && printf '%s\0' "$f"; done \
    | tar --null -T - -cf - | tar -xf - -C "$TMP/src"
else
  tar --exclude=./.venv --exclude=./build --exclude='./*.egg-info' -cf - . | tar -xf - -C "$TMP/src"
fi

# 2. the wheel, and a fresh environment with it and its dependencies
"$PYTHON" -m venv "$TMP/venv"
VPY="$TMP/venv/bin/python"
pip_() {  # pip, without the per-package notes about configured index folders that do not exist
  "$VPY" -m pip "$@" 2>&1 | { grep -v "is ignored: it is neither a file nor a directory" || true; }
}
pip_ install -q --upgrade pip >/dev/null
pip_ wheel -q --no-deps -w "$TMP/dist" "$TMP/src"
WHEEL=$(ls "$TMP"/dist/fastsim_panel-*.whl)
echo "check_wheel: built $(basename "$WHEEL") ($((SECONDS - t0)) s)"
"$VPY" - "$WHEEL" <<'EOF'
import sys, zipfile
names = set(zipfile.ZipFile(sys.argv[1]).namelist())
need = ["fastsim_panel/data/workbooks/vehicles.xlsx", "fastsim_panel/data/cycles/udds.csv",
        "fastsim_panel/data/cycles/hwfet.csv", "fastsim_panel/data/epa/longparams.json",
        "fastsim_panel/data/thermal/param_sets.json"]
missing = [n for n in need if n not in names]
assert not missing, f"wheel lacks {missing}"
assert not any(n.startswith(("workbooks/", "cycles/", "tests/")) for n in names), "repository folders in the wheel"
EOF
pip_ install -q --no-compile "$WHEEL"
echo "check_wheel: installed with dependencies ($((SECONDS - t0)) s)"

# 3. use it from another folder, with nothing of the checkout on the path
cd "$TMP/work"
export NUMBA_CACHE_DIR="$TMP/numba" FASTSIM_PANEL_CACHE_DIR="$TMP/cache"
unset PYTHONPATH PYTHONHOME || true
"$TMP/venv/bin/fastsim-panel" --help >/dev/null
"$TMP/venv/bin/fastsim-panel" run --cycles udds --vehicles "2012 Ford Fusion" --out X.csv -q
"$VPY" - "$ROOT" <<'EOF'
import csv, sys
from pathlib import Path

import fastsim_panel as fp

root = Path(sys.argv[1]).resolve()
pkg = Path(fp.__file__).resolve().parent
assert root not in pkg.parents, f"imported the checkout, not the wheel: {pkg}"
rows = list(csv.DictReader(open("X.csv", newline="", encoding="utf-8")))
assert [(r["vehicle_name"], r["cycle"]) for r in rows] == [("2012 Ford Fusion", "udds")], rows
assert 20 < float(rows[0]["mpgge"]) < 50, rows  # FASTSim 2.1.5: about 34 mi/gge on UDDS
wb = fp.load_workbook()
assert len(wb) == 72, len(wb)
assert pkg in wb.path.resolve().parents, wb.path
cyc = fp.load_cycle("udds")
assert len(cyc.time_s) == 1370 and abs(cyc.time_s[-1] - 1369.0) < 1e-9, len(cyc.time_s)
from fastsim_panel.cycle import list_cycles
assert sorted(p.stem for p in (root / "cycles").glob("*.csv")) == list_cycles(), list_cycles()
lab = fp.label_fe(wb["2012 Ford Fusion"])  # EPA label: data/epa/longparams.json
print(f"check_wheel: ok -- {pkg}: 72 vehicles, {len(list_cycles())} cycles, "
      f"UDDS {float(rows[0]['mpgge']):.2f} mi/gge, label {type(lab).__name__}")
EOF
# 4. the main job: the dashboard, served by the installed package on its bundled workbook
PORT=$("$VPY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$TMP/venv/bin/fastsim-panel" serve --port "$PORT" --address 127.0.0.1 >"$TMP/serve.log" 2>&1 &
SERVE_PID=$!
served=0
for _ in $(seq 1 120); do  # first page within 2 minutes (numba loads, the workbook is parsed)
  if "$VPY" - "$PORT" 2>/dev/null <<'EOF'
import sys
import urllib.request

body = urllib.request.urlopen(f"http://127.0.0.1:{sys.argv[1]}/app", timeout=30).read().decode()
assert "bokeh" in body.lower(), body[:200]
EOF
  then served=1; break; fi
  kill -0 "$SERVE_PID" 2>/dev/null || break
  sleep 1
done
kill "$SERVE_PID" 2>/dev/null || true
wait "$SERVE_PID" 2>/dev/null || true
if [ "$served" != 1 ]; then
  cat "$TMP/serve.log" >&2; echo "check_wheel: the installed package's dashboard did not answer" >&2; exit 1
fi
echo "check_wheel: the installed package serves the dashboard on its bundled workbook"
echo "check_wheel: passed in $((SECONDS - t0)) s"
