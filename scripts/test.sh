#!/usr/bin/env bash
# Install everything the tests need and run them.  Usage: bash scripts/test.sh [pytest args]
#   - Debian's chromium for the browser tests (apt, needs root; skipped if present)
#   - a virtual environment (.venv, or $VENV) with the package and its test extras
#   - the wheel check (scripts/check_wheel.sh: build, install in a fresh venv, run from elsewhere;
#     about 2 min with a warm pip cache; SKIP_WHEEL_CHECK=1 skips it)
#   - the documentation site (the docs extras into the same venv; warnings are errors,
#     so a broken docs build fails CI); SKIP_DOCS=1 skips it
#   - pytest over tests/, last
set -euo pipefail
cd "$(dirname "$0")/.."
export DEBIAN_FRONTEND=noninteractive PYTHONDONTWRITEBYTECODE=1
if ! [ -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -q && apt-get install -y -q chromium
  else
    echo "warning: /usr/bin/chromium missing and not root: browser tests will be skipped" >&2
  fi
fi
VENV=${VENV:-.venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q --upgrade pip >/dev/null
"$VENV/bin/pip" install -q -e ".[test]"
if [ "${SKIP_WHEEL_CHECK:-0}" != 1 ]; then
  PYTHON=python3 bash scripts/check_wheel.sh
fi
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$PWD/.numba_cache}
if [ "${SKIP_DOCS:-0}" != 1 ]; then
  "$VENV/bin/pip" install -q -e ".[docs]"
  # output kept aside (shown on failure); the tests run last so that pytest's summary closes the log
  docs_log=$(mktemp)
  if ! PYTHON="$VENV/bin/python" bash scripts/docs.sh -q >"$docs_log" 2>&1; then
    cat "$docs_log" >&2; echo "error: documentation build failed (bash scripts/docs.sh)" >&2; exit 1
  fi
  tail -n 1 "$docs_log" >&2; rm -f "$docs_log"
fi
"$VENV/bin/python" -m pytest "$@"
