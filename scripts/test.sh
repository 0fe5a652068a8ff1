#!/usr/bin/env bash
# Install what is missing, build, and run the whole test suite:
#   1. a RelWithDebInfo build, every test (unit, integration, gui offscreen, realdata);
#   2. the Debian package built from that build, unpacked into a fresh prefix and run from
#      there with the source tree out of reach (scripts/ci-package.sh);
#   3. the libFuzzer targets built with clang (their own folder, only those targets) and run
#      for FUZZ_SECONDS (default 30) each from their seed corpora (scripts/ci-fuzz.sh);
#   4. an AddressSanitizer + UndefinedBehaviorSanitizer build of the unit tests (only those
#      targets), the unit tests again;
#   5. a ThreadSanitizer build of the threaded libraries' tests (acquisition: the capture
#      threads, recorder, player; pipeline: the live pipeline's and the surface's workers),
#      run with scripts/tsan.supp (third-party libraries only); any report fails the run.
# SKIP_SANITIZE=1, SKIP_PACKAGE=1, SKIP_FUZZ=1, SKIP_TSAN=1 skip steps 4, 2, 3, 5 while
# iterating. Each step prints how long it took.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
JOBS="$(nproc)"
export QT_QPA_PLATFORM=offscreen
step_t0=$SECONDS
step_done() { echo "test.sh: $1 took $((SECONDS - step_t0)) s"; step_t0=$SECONDS; }

BUILD_DIR="${BUILD_DIR:-build}"
# Line tables only (-g1): backtraces keep file:line, and compiling takes noticeably less than
# with full debug info (-g); the generated code is the same either way. DEBUG_INFO=full for -g.
DEBUG_FLAG="-g1"
if [ "${DEBUG_INFO:-}" = "full" ]; then DEBUG_FLAG="-g"; fi
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 $DEBUG_FLAG -DNDEBUG" >/dev/null
cmake --build "$BUILD_DIR" -j"$JOBS"
step_done "build"
(cd "$BUILD_DIR" && ctest --output-on-failure -j"$JOBS" --timeout 300)
step_done "tests"

if [ "${SKIP_PACKAGE:-0}" != "1" ]; then
  BUILD_DIR="$BUILD_DIR" bash scripts/ci-package.sh
  step_done "package (cpack, dpkg -x, installed programs)"
fi

if [ "${SKIP_FUZZ:-0}" != "1" ]; then
  JOBS="$JOBS" bash scripts/ci-fuzz.sh
  step_done "fuzz (clang build of the fuzz targets, ${FUZZ_SECONDS:-30} s runs)"
fi

if [ "${SKIP_SANITIZE:-0}" != "1" ]; then
  SAN_DIR="${SAN_BUILD_DIR:-build-asan}"
  # -O1, as the AddressSanitizer documentation suggests for reasonable performance (the unit
  # tests run much faster than at -O0; higher levels can optimise away accesses it would check).
  # Without precompiled headers: at -O1 they cost more than they save here (346 s with, 305 s
  # without), and a build without them shows a file that does not include what it uses.
  cmake -S . -B "$SAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 $DEBUG_FLAG" -DPALPATION_SANITIZE=ON \
        -DPALPATION_BUILD_GUI=OFF -DPALPATION_BUILD_BENCH=OFF -DPALPATION_PCH=OFF >/dev/null
  # Only what `ctest -L unit` runs (cmake/Warnings.cmake: palpation_unit_tests).
  cmake --build "$SAN_DIR" -j"$JOBS" --target palpation_unit_tests
  step_done "sanitizer build (unit tests)"
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  (cd "$SAN_DIR" && ctest --output-on-failure -j"$JOBS" -L unit --timeout 600)
  step_done "sanitizer unit tests"
fi

if [ "${SKIP_TSAN:-0}" != "1" ]; then
  TSAN_DIR="${TSAN_BUILD_DIR:-build-tsan}"
  cmake -S . -B "$TSAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 $DEBUG_FLAG" -DPALPATION_TSAN=ON \
        -DPALPATION_BUILD_GUI=OFF -DPALPATION_BUILD_BENCH=OFF -DPALPATION_PCH=OFF >/dev/null
  cmake --build "$TSAN_DIR" -j"$JOBS" --target acquisition_tests pipeline_tests
  step_done "thread sanitizer build (acquisition and pipeline tests)"
  export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/scripts/tsan.supp"
  "$TSAN_DIR"/src/acquisition/acquisition_tests
  # The surface's 3 s lung run renders 90 frames (minutes under ThreadSanitizer); its worker's
  # locking is what FramesFromOneThreadControlFromAnother exercises.
  "$TSAN_DIR"/src/pipeline/pipeline_tests --gtest_filter=-LiveSurface.GivesTheOfflineTrackersNumbersAndAMap
  step_done "thread sanitizer tests"
fi
