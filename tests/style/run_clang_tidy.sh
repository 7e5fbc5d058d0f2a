#!/usr/bin/env bash
# clang-tidy, with the checks the project's .clang-tidy names, over the C++ sources changed since
# FACECAST_TIDY_BASE (default HEAD~1: what the last commit changed; set it to the branch point,
# e.g. FACECAST_TIDY_BASE=main, to lint a whole branch). Fails, naming file:line and the check,
# on any finding in our own code; exit 77 (CTest: skipped) when clang-tidy, git history or the
# compilation database is missing.
#   run_clang_tidy.sh CLANG_TIDY SOURCE_DIR BUILD_DIR
set -uo pipefail
clang_tidy=$1
src=$2
build=$3
base=${FACECAST_TIDY_BASE:-HEAD~1}
command -v "$clang_tidy" >/dev/null 2>&1 || { echo "SKIP: $clang_tidy not found (deploy/install-deps.sh installs clang-tidy)"; exit 77; }
[ -f "$build/compile_commands.json" ] || { echo "SKIP: no $build/compile_commands.json"; exit 77; }
cd "$src" || exit 2
git rev-parse --verify -q "$base^{commit}" >/dev/null || { echo "SKIP: no commit $base to compare with (shallow clone?)"; exit 77; }
mapfile -t changed < <(git diff --name-only --diff-filter=AMR "$base" -- '*.cc')
files=()
for f in "${changed[@]}"; do
  # Only files the build compiles: the compilation database holds their absolute paths.
  [ -f "$f" ] && grep -q "\"file\": \"$src/$f\"" "$build/compile_commands.json" && files+=("$f")
done
if [ ${#files[@]} -eq 0 ]; then
  echo "run_clang_tidy: no compiled C++ source changed since $base"
  exit 0
fi
echo "run_clang_tidy: ${#files[@]} files changed since $base"
out=$(mktemp); trap 'rm -f "$out" "$out.err"' EXIT
# GCC-only warning flags in the database mean nothing to clang: do not let them count as errors.
"$clang_tidy" -p "$build" --quiet --extra-arg=-Wno-unknown-warning-option "${files[@]}" >"$out" 2>"$out.err"
status=$?
findings=$(grep -E "^$src/[^:]+:[0-9]+:[0-9]+: (warning|error):" "$out" | grep -v "^$src/build" | sort -u)
if [ -n "$findings" ]; then
  echo "$findings"
  echo "run_clang_tidy: $(echo "$findings" | wc -l) findings in ${#files[@]} files"
  exit 1
fi
# Findings are warnings, which leave the status 0; anything else (a crash, a file it could not
# parse) is a failure too, or a crashed run would read as "clean".
if [ "$status" -ne 0 ]; then
  tail -n 20 "$out.err"
  echo "run_clang_tidy: $clang_tidy exited with status $status and no finding in our code (crashed, or could not parse a file: see above)"
  exit 1
fi
echo "run_clang_tidy: ${#files[@]} files clean"
