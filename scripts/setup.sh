#!/usr/bin/env bash
# Create .venv (if missing) and install the project with the given extras, e.g. "test" or "test bench".
# Installing one extra leaves the packages of another installed: `scripts/setup.sh bench` after
# `scripts/setup.sh test` keeps the test tools.
# Usage: scripts/setup.sh [extra ...]
set -euo pipefail
cd "$(dirname "$0")/.."
extras="$(IFS=,; echo "$*")"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
if [ -n "$extras" ]; then
  .venv/bin/python -m pip install --quiet -e ".[$extras]"
else
  .venv/bin/python -m pip install --quiet -e .
fi
