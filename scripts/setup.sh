#!/usr/bin/env bash
# All set-up on a bare Debian 12 machine as root: Debian packages, a virtual environment
# with the PyPI packages, and the build (the C++ core, its tests and the Python package).
# Safe to run again: each step skips what is already done.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBS=(g++ make cmake ninja-build pkg-config python3 python3-venv python3-dev git
      libeigen3-dev libbullet-dev liblcm-dev liblcm-bin liblcm-java libglib2.0-dev
      libgtest-dev default-jdk-headless libjchart2d-java nlohmann-json3-dev chromium)
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
PY=.venv/bin/python
$PY -m pip install -q --upgrade pip
$PY -m pip install -q -r scripts/requirements.txt

echo "setup: building (build/py)"
$PY -m pip install -q --no-build-isolation --no-deps \
  -C build-dir=build/py \
  -C cmake.define.HRC_BUILD_TESTS=ON \
  -C cmake.define.HRC_WERROR=ON \
  -C cmake.args=-GNinja \
  .
