#!/usr/bin/env bash
# The main job: install, validate the built-in office scenario, and run one whole episode.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
.venv/bin/portal check office --locations 4 --variance low --seed 1
.venv/bin/portal run --scenario office --locations 4 --variance low --seed 1 --algo portal \
  --time-per-action 1 --json logs/main-episode.json
