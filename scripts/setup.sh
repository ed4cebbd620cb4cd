#!/usr/bin/env bash
# All set-up on a bare Debian 12 machine as root: Debian packages, a virtual environment
# with the PyPI packages, and the build (the C++ core and the Python package).
#   bash scripts/setup.sh           what the cell and the study need (scripts/run.sh)
#   bash scripts/setup.sh --tests   and what the tests, benchmarks and tools need: GoogleTest
#                                   and the C++ tests, a JDK (lcm-spy's types, LCM's Java
#                                   hub), Chromium (screenshots), the PyPI test packages
# Safe to run again: each step skips what is already done, and a build is incremental.
set -euo pipefail
cd "$(dirname "$0")/.."

tests=OFF
case "${1:-}" in
  --tests) tests=ON ;;
  "") ;;
  *) echo "setup: unknown option '$1' (use --tests or nothing)" >&2; exit 2 ;;
esac

start=$SECONDS
stage() { echo "setup [$((SECONDS - start)) s]: $*"; }

DEBS=(g++ make cmake ninja-build pkg-config python3 python3-venv python3-dev git ccache
      libeigen3-dev libbullet-dev liblcm-dev liblcm-bin libglib2.0-dev nlohmann-json3-dev)
if [ "$tests" = ON ]; then
  DEBS+=(libgtest-dev default-jdk-headless liblcm-java libjchart2d-java chromium)
fi
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  stage "installing ${#missing[@]} Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" > /dev/null
fi

if [ ! -x .venv/bin/python ]; then
  stage "creating .venv"
  python3 -m venv .venv
fi
PY=.venv/bin/python
stage "PyPI packages (scripts/requirements$([ "$tests" = ON ] && echo -test).txt)"
$PY -m pip install -q --upgrade pip
if [ "$tests" = ON ]; then
  $PY -m pip install -q -r scripts/requirements-test.txt
else
  $PY -m pip install -q -r scripts/requirements.txt
fi

# ccache keeps compiled objects across build trees and checkouts (the release build of the
# main job and of the tests share them).
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}" CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
stage "building build/py (tests $tests; ninja on $(nproc) cores, ccache)"
$PY -m pip install -q --no-build-isolation --no-deps \
  -C build-dir=build/py \
  -C cmake.define.HRC_BUILD_TESTS=$tests \
  -C cmake.define.HRC_WERROR=ON \
  -C cmake.define.CMAKE_CXX_COMPILER_LAUNCHER=ccache \
  -C cmake.args=-GNinja \
  .
stage "done"
