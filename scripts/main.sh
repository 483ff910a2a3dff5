#!/usr/bin/env bash
# The main job: install, check the built-in office scenario, and run one whole episode as separate
# processes (coordinator, 2 planning workers, simulated robot, MCAP recorder) over Zenoh in embedded
# peer mode on 127.0.0.1; the recording goes to logs/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
.venv/bin/portal check office --locations 4 --variance low --seed 1
.venv/bin/portal up --scenario office --locations 4 --variance low --seed 1 --algo portal --workers 2 \
  --time-per-action 1 --setting pipeline=true --setting ponder=true --json logs/main-episode.json
