#!/usr/bin/env bash
# Install what is missing, build, and run the whole test suite:
#   1. a RelWithDebInfo build, every test (unit, integration, gui offscreen, realdata);
#   2. an AddressSanitizer + UndefinedBehaviorSanitizer build, the unit tests again.
# Set SKIP_SANITIZE=1 to skip step 2 while iterating.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
JOBS="$(nproc)"
export QT_QPA_PLATFORM=offscreen

BUILD_DIR="${BUILD_DIR:-build}"
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$BUILD_DIR" -j"$JOBS"
(cd "$BUILD_DIR" && ctest --output-on-failure -j"$JOBS" --timeout 300)

if [ "${SKIP_SANITIZE:-0}" != "1" ]; then
  SAN_DIR="${SAN_BUILD_DIR:-build-asan}"
  cmake -S . -B "$SAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DPALPATION_SANITIZE=ON \
        -DPALPATION_BUILD_GUI=OFF -DPALPATION_BUILD_BENCH=OFF >/dev/null
  cmake --build "$SAN_DIR" -j"$JOBS"
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  (cd "$SAN_DIR" && ctest --output-on-failure -j"$JOBS" -L unit --timeout 600)
fi
