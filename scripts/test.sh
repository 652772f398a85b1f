#!/usr/bin/env bash
# The README's second command: builds softcam and runs the whole test suite.
#   scripts/test.sh             g++, Release, in build/
#   scripts/test.sh --sanitize  clang++ with AddressSanitizer and UndefinedBehaviorSanitizer, in
#                               build-asan/ (CI's second configuration, DECISIONS D3)
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "--sanitize" ]]; then
  dir=build-asan
  CXX=clang++ cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSOFTCAM_SANITIZE=ON
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0"
  export LSAN_OPTIONS="suppressions=$PWD/tests/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
else
  dir=build
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$dir"
ctest --test-dir "$dir" --output-on-failure -j 2 --timeout 600
