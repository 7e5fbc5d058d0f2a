#!/usr/bin/env bash
# Fails (exit 1) when any C++ file of the project differs from what clang-format makes of it under
# the project's .clang-format, naming each file; exit 77 (CTest: skipped) when clang-format is absent.
#   check_format.sh CLANG_FORMAT SOURCE_DIR
# In a git checkout the files are those git tracks plus untracked ones it does not ignore; elsewhere
# every *.cc/*.h below SOURCE_DIR except build folders.
set -uo pipefail
clang_format=$1
src=$2
if ! command -v "$clang_format" >/dev/null 2>&1; then
  echo "SKIP: $clang_format not found (deploy/install-deps.sh installs clang-format)"
  exit 77
fi
cd "$src" || { echo "check_format: cannot enter $src" >&2; exit 2; }
if git rev-parse --is-inside-work-tree >/dev/null 2>&1 && [ "$(git rev-parse --show-toplevel)" = "$(pwd -P)" ]; then
  mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cc' '*.h' | while read -r f; do [ -f "$f" ] && echo "$f"; done)
else
  mapfile -t files < <(find . -path './build*' -prune -o -type f \( -name '*.cc' -o -name '*.h' \) -print)
fi
bad=0
for f in "${files[@]}"; do
  if ! "$clang_format" --dry-run -Werror "$f" >/dev/null 2>&1; then
    echo "not formatted: $f   (fix: $clang_format -i $f)"
    bad=$((bad + 1))
  fi
done
echo "check_format: ${#files[@]} files, $bad not formatted"
[ "$bad" -eq 0 ]
