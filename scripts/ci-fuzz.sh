#!/usr/bin/env bash
# The libFuzzer targets of tests/fuzz, built with clang in their own folder (FUZZ_BUILD_DIR,
# default build-fuzz; only those targets), then run side by side for FUZZ_SECONDS each (default
# 30) from their seed corpora in tests/fuzz/corpus/ (read only: what the run finds goes to
# FUZZ_BUILD_DIR/corpus-new/). A crash or a broken invariant fails the step and leaves the input
# in FUZZ_BUILD_DIR/artifacts/: fix it and add the input to tests/fuzz/corpus/<name>/, which the
# normal suite replays (SessionFuzzCorpus.*, CalibrationFuzzCorpus.*). Called by scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
FUZZ_DIR="${FUZZ_BUILD_DIR:-build-fuzz}"
FUZZ_SECONDS="${FUZZ_SECONDS:-30}"
JOBS="${JOBS:-$(nproc)}"
# The I-MON target gets half the time (FUZZ_SECONDS_IMON, default 15): the targets run side by
# side, so the step's wall time stays FUZZ_SECONDS, and the 2-core CI machine carries 15 s of
# extra CPU instead of 30 (its decoder is small: the corpus covers it within seconds).
FUZZ_SECONDS_IMON="${FUZZ_SECONDS_IMON:-$(( (FUZZ_SECONDS + 1) / 2 ))}"
# target:corpus folder[:seconds] (and dictionary, when tests/fuzz/<corpus>.dict exists)
TARGETS=(fuzz_session_json:session_json fuzz_force_csv:force_csv fuzz_ros_camera_info:ros_camera_info fuzz_sm130:sm130
         "fuzz_imon:imon:$FUZZ_SECONDS_IMON")

mkdir -p "$FUZZ_DIR"
CC=clang CXX=clang++ cmake -S . -B "$FUZZ_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPALPATION_BUILD_FUZZ=ON \
  -DPALPATION_BUILD_GUI=OFF -DPALPATION_BUILD_BENCH=OFF >"$FUZZ_DIR/configure.log" 2>&1 ||
  { cat "$FUZZ_DIR/configure.log" >&2; exit 1; }
cmake --build "$FUZZ_DIR" -j"$JOBS" --target "${TARGETS[@]%%:*}"

rm -rf "$FUZZ_DIR/artifacts" "$FUZZ_DIR/corpus-new"
mkdir -p "$FUZZ_DIR/artifacts"
pids=()
for tc in "${TARGETS[@]}"; do
  t="${tc%%:*}" corpus="${tc#*:}" seconds="$FUZZ_SECONDS"
  if [[ "$corpus" == *:* ]]; then seconds="${corpus#*:}" corpus="${corpus%%:*}"; fi
  mkdir -p "$FUZZ_DIR/corpus-new/$t"
  dict=()
  if [ -f "tests/fuzz/$corpus.dict" ]; then dict=("-dict=tests/fuzz/$corpus.dict"); fi
  "$FUZZ_DIR/tests/fuzz/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    "${dict[@]}" -artifact_prefix="$FUZZ_DIR/artifacts/$t-" "$FUZZ_DIR/corpus-new/$t" "tests/fuzz/corpus/$corpus" \
    >"$FUZZ_DIR/$t.log" 2>&1 &
  pids+=("$!")
done
failed=0
for i in "${!pids[@]}"; do
  t="${TARGETS[$i]%%:*}" seconds="$FUZZ_SECONDS"
  rest="${TARGETS[$i]#*:}"
  if [[ "$rest" == *:* ]]; then seconds="${rest#*:}"; fi
  if wait "${pids[$i]}"; then
    runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$FUZZ_DIR/$t.log")"
    cov="$(grep -o 'cov: [0-9]*' "$FUZZ_DIR/$t.log" | tail -1)"
    echo "fuzz: $t ok, $runs inputs in ${seconds} s ($cov)"
  else
    failed=1
    echo "fuzz: $t FAILED (log $FUZZ_DIR/$t.log, input in $FUZZ_DIR/artifacts/):" >&2
    grep -E "^fuzz_|ERROR|SUMMARY|#[0-9]+ 0x" "$FUZZ_DIR/$t.log" | head -30 >&2
  fi
done
exit "$failed"
