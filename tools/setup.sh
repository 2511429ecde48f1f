#!/usr/bin/env bash
# Create .venv and install uavsim into it (editable), pinned by constraints.txt.
#   bash tools/setup.sh        everything the commands need: uavsim[all] (simulator, rendering, training)
#   bash tools/setup.sh dev    + the test suite's tools: uavsim[dev] (pytest, stable-baselines3, hypothesis,
#                              the sweep extra, ...)
# The simulator alone needs no torch: pip install -e . (numpy, pymunk, gymnasium, jsonschema).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
extra="[all]"
[ "${1:-}" = "dev" ] && extra="[dev]"
.venv/bin/python -m pip install -q --disable-pip-version-check -c constraints.txt -e ".${extra}" 2>&1 \
  | grep -v -E "^WARNING: Location .* is ignored" || true
.venv/bin/python -c "import uavsim, torch; print(f'uavsim ready (torch {torch.__version__})')"
