#!/usr/bin/env bash
# Set up the environment and run the main job end to end: build and validate both FMUs, then
# co-simulate the pitot-clog scenario (the paper's incident) through them with the diagnoser
# configuration calibrated for the simulated Banshee (diagnoser v2, the FMUs' start values).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python build_fmu.py
.venv/bin/airspeed-fdi cosim models/scenarios/pitot_clog.toml --out out/pitot_clog \
    --diagnoser models/diagnoser_banshee.toml
