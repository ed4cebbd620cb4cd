#!/usr/bin/env bash
# Set up, then run the main job: see README.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/hrc demo --out out/demo "$@"
