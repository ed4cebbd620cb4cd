#!/usr/bin/env bash
# Fuzzes the guarded decoders of every bus message type (truncated, bit-flipped, zero or
# negative or huge counts and string lengths, foreign fingerprints, random bodies after a
# valid fingerprint, trailing bytes) under AddressSanitizer + UndefinedBehaviorSanitizer,
# in build/fuzz. Checks: valid encodings decode, refused ones allocate nothing, accepted
# ones re-encode to exactly their bytes. docs/hostile_messages.md has the figures.
#   scripts/fuzz_decoders.sh [N per type, default 100000] [seed, default 1]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-100000}
seed=${2:-1}
dir=build/fuzz
if [ ! -f "$dir/CMakeCache.txt" ]; then
  # -O1 -g1 as scripts/test.sh's sanitizer build: reports keep line numbers.
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=None "-DCMAKE_CXX_FLAGS=-O1 -g1" \
    -DHRC_BUILD_PYTHON=OFF -DHRC_BUILD_TESTS=ON -DHRC_WERROR=ON \
    -DHRC_SANITIZE=address,undefined > /dev/null
fi
cmake --build "$dir" -j2 --target decode_fuzz
start=$(date +%s.%N)
ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 "$dir/tests/cpp/decode_fuzz" "$n" "$seed"
echo "decode_fuzz: $(echo "$(date +%s.%N) - $start" | bc) s for $n per type (seed $seed)"
