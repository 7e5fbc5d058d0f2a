#!/usr/bin/env bash
# The real coverage-guided run of one fuzz target, for the `slow` label:
#   tests/fuzz/run-libfuzzer.sh SOURCE_DIR TARGET SECONDS
# Builds the targets with clang -fsanitize=fuzzer,address,undefined in SOURCE_DIR/build-fuzz (a
# separate configure, since the main build may use g++), then runs TARGET for SECONDS and prints
# libFuzzer's final stats. Skips (exit 0 with a note) when clang or libFuzzer is missing.
set -euo pipefail
src=$1 target=$2 seconds=$3
if ! command -v clang++ >/dev/null; then
  echo "SKIP: clang++ not installed, no libFuzzer run for $target"; exit 0
fi
if ! echo 'extern "C" int LLVMFuzzerTestOneInput(const char*, unsigned long){return 0;}' |
     clang++ -x c++ -fsanitize=fuzzer - -o /dev/null 2>/dev/null; then
  echo "SKIP: clang++ has no libFuzzer runtime (libclang-rt-*-dev), no run for $target"; exit 0
fi
build=$src/build-fuzz
# One build for all fuzz targets; flock keeps parallel ctest runs from configuring it twice.
exec 9>"$build.lock"
flock 9
if [ ! -f "$build/build.ninja" ]; then
  CC=clang CXX=clang++ cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DFACECAST_FUZZ=ON >/dev/null
fi
cmake --build "$build" --target "$target" >/dev/null
flock -u 9
corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
log=$corpus.log
status=0
"$build/fuzz/$target" -max_total_time="$seconds" -print_final_stats=1 -seed=1 \
  -artifact_prefix="$build/fuzz/$target-" "$corpus" >"$log" 2>&1 || status=$?
grep -E 'stat::number_of_executed_units|stat::peak_rss|ERROR|SUMMARY|Test unit written|^0x' "$log" || true
rm -f "$log"
[ "$status" -eq 0 ] && echo "libFuzzer: $target ran ${seconds}s without a failure"
exit "$status"
