#!/usr/bin/env bash
# Set up the environment and run the main job end to end.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/airspeed-fdi demo
