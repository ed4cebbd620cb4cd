#!/usr/bin/env bash
# Development build in build/<name> (default: dev), with tests and the Python module, staged
# as an importable package in build/<name>/stage. Needs scripts/setup.sh --tests to
# have run once (GoogleTest, the test packages).
#   scripts/dev-build.sh NAME [cmake --build args, e.g. --target skt_test]
#   PYTHONPATH=build/NAME/stage .venv/bin/python -m pytest tests/python/...
set -euo pipefail
cd "$(dirname "$0")/.."
name=${1:-dev}; shift || true
dir=build/$name
PY=$PWD/.venv/bin/python
# ccache, where installed, shares compiled objects between build trees and checkouts.
launcher=()
if command -v ccache > /dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$(cd .. && pwd)}" CCACHE_NOHASHDIR=1
fi
if [ ! -f "$dir/CMakeCache.txt" ]; then
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DHRC_BUILD_TESTS=ON "${launcher[@]}" \
    -DHRC_BUILD_PYTHON=ON -DPython_EXECUTABLE="$PY" \
    -Dpybind11_DIR="$($PY -m pybind11 --cmakedir)" > /dev/null
fi
cmake --build "$dir" -j2 "$@"
if [ $# -eq 0 ]; then
  rm -rf "$dir/stage"  # a module moved or deleted in python/ must not linger in the stage
  cmake --install "$dir" --prefix "$dir/stage" > /dev/null
fi
