#!/usr/bin/env bash
# Create .venv and install uavsim into it (editable), pinned by constraints.txt.
#   bash tools/setup.sh        runtime only
#   bash tools/setup.sh dev    runtime + test tools (pytest, stable-baselines3, ...)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
extra=""
[ "${1:-}" = "dev" ] && extra="[dev]"
.venv/bin/python -m pip install -q --disable-pip-version-check -c constraints.txt -e ".${extra}" 2>&1 \
  | grep -v -E "^WARNING: Location .* is ignored" || true
.venv/bin/python -c "import uavsim, torch; print(f'uavsim ready (torch {torch.__version__})')"
