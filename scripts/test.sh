#!/usr/bin/env bash
# Set up the environment, then run the linter and every test (unit, slave, FMU integration).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check .
.venv/bin/python -m pytest "$@"
