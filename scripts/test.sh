#!/usr/bin/env bash
# Set up, then run every test: ctest on the release build, ctest again under
# AddressSanitizer + UndefinedBehaviorSanitizer, and pytest on the installed package.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --tests

echo "== include graph"
.venv/bin/python scripts/check_includes.py

echo "== ctest (release)"
ctest --test-dir build/py --output-on-failure -j2

echo "== ctest (address,undefined sanitizers)"
# -O1 -g1: the sanitizers' reports keep line numbers; the build stays short on 2 cores.
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}" CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=None "-DCMAKE_CXX_FLAGS=-O1 -g1" \
  -DHRC_BUILD_PYTHON=OFF -DHRC_BUILD_TESTS=ON -DHRC_WERROR=ON -DCMAKE_CXX_COMPILER_LAUNCHER=ccache \
  -DHRC_SANITIZE=address,undefined > /dev/null
cmake --build build/asan -j2
ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
  ctest --test-dir build/asan --output-on-failure -j2

echo "== ruff"
.venv/bin/ruff check python tests bench examples
.venv/bin/ruff format --check python tests bench examples

echo "== mypy"
# Over python/hrc_cpp and examples/ (pyproject.toml [tool.mypy]); hrc_cpp._core's stubs come
# from the installed package, generated when it was built.
.venv/bin/mypy

# Each run draws a fresh hypothesis seed and prints it, so the property tests search anew
# and a failure repeats with that seed (HYPOTHESIS_SEED=N bash scripts/test.sh, or pytest's
# --hypothesis-seed=N); hypothesis also prints the failing example's blob
# (tests/python/conftest.py). scripts/safety_sweep.py and scripts/fuzz_decoders.sh sweep
# far more cases than the suite.
# HRC_CI=1: a test that skips fails (tests/python/conftest.py): the set-up installs all it needs.
# The findings over seeds (-m reproduce, about 8 minutes) run by hand: README, "On seeds
# nobody chose".
seed=${HYPOTHESIS_SEED:-$(.venv/bin/python -c 'import secrets; print(secrets.randbelow(2**32))')}
echo "== pytest: hypothesis seed $seed (repeat: HYPOTHESIS_SEED=$seed bash scripts/test.sh)"
HRC_CI=1 .venv/bin/python -m pytest -q --hypothesis-seed="$seed" -m "not reproduce"
