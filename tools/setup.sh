#!/usr/bin/env bash
# Create .venv and install uavsim into it (editable), pinned by constraints.txt.
#   bash tools/setup.sh        everything the commands need: uavsim[all] (simulator, rendering, training)
#   bash tools/setup.sh dev    + the test suite's tools: uavsim[dev] (pytest, stable-baselines3, hypothesis,
#                              the sweep extra, ...)
# PYTHON=python3.11 bash tools/setup.sh picks the interpreter that creates .venv (default python3).
# The simulator alone needs no torch: pip install -e . (numpy, pymunk, gymnasium, jsonschema).
#
# Quiet when it works: one "uavsim ready" line. Each step's output goes to a log; the first step
# that fails stops the script, which prints the command, the end of its output (pip's own error)
# and where the whole log is, and exits with that step's status.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
case "${1:-}" in
  "") extra="[all]" ;;
  dev) extra="[dev]" ;;
  *) echo "tools/setup.sh: unknown argument '$1' (usage: bash tools/setup.sh [dev])" >&2; exit 2 ;;
esac
log=$(mktemp "${TMPDIR:-/tmp}/uavsim-setup.XXXXXX.log")

step() {  # run "$@" with its output in $log; on failure show it and stop
  local status=0
  "$@" >"$log" 2>&1 || status=$?
  if [ "$status" -ne 0 ]; then
    {
      echo "tools/setup.sh: this step failed (exit status $status):"
      echo "  $*"
      echo "--- the last 40 lines of its output ---"
      tail -n 40 "$log"
      echo "--- the whole output: $log"
    } >&2
    exit "$status"
  fi
}

[ -x .venv/bin/python ] || step "$PY" -m venv .venv
step .venv/bin/python -m pip install --disable-pip-version-check -c constraints.txt -e ".${extra}"
step .venv/bin/python -c "import uavsim, torch; print(f'uavsim ready (torch {torch.__version__})')"
cat "$log"
rm -f "$log"
