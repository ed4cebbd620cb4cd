#!/usr/bin/env bash
# Set up, then run the main job: a short study of paper 000 §VI (see README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/hrc study --subjects 4 --tasks-per-phase 2 --seed 1 --jobs 2 --out out/study "$@"
