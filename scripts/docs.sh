#!/usr/bin/env bash
# Build the documentation site (HTML in docs/_build/html); warnings are errors.
#   Usage: bash scripts/docs.sh [extra sphinx-build args]
# Needs the docs extras: pip install -e '.[docs]'  (PYTHON=/path/to/python to pick the venv;
# default: .venv/bin/python when present, else python3).  The gallery in examples/gallery
# is executed during the build.  MathJax is copied into the site (sphinx-mathjax-offline), and the
# build fails when a page loads a script from another host (docs/_ext/fp_offline_math.py), so a
# site built or read offline shows its equations.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-$([ -x .venv/bin/python ] && echo .venv/bin/python || echo python3)}
export NUMBA_CACHE_DIR=${NUMBA_CACHE_DIR:-$PWD/.numba_cache} MPLBACKEND=Agg PYTHONDONTWRITEBYTECODE=1
start=$(date +%s)
"$PYTHON" -m sphinx -W --keep-going -b html docs docs/_build/html "$@"
echo "docs built in $(( $(date +%s) - start )) s: docs/_build/html/index.html"
