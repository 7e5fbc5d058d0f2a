#!/usr/bin/env bash
# The format check must fail on an unformatted file and pass on a formatted one: run it on a scratch
# tree holding the project's .clang-format and one file, both ways.
set -uo pipefail
clang_format=$1
src=$2
check="$src/tests/style/check_format.sh"
command -v "$clang_format" >/dev/null 2>&1 || { echo "SKIP: $clang_format not found"; exit 77; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cp "$src/.clang-format" "$tmp/"
printf 'int  main( ){return 0 ;}\n' >"$tmp/bad.cc"
if "$check" "$clang_format" "$tmp" >"$tmp/out1" 2>&1; then
  echo "FAIL: check_format passed a file that is not formatted"; cat "$tmp/out1"; exit 1
fi
grep -q "not formatted: ./bad.cc" "$tmp/out1" || { echo "FAIL: the unformatted file was not named"; cat "$tmp/out1"; exit 1; }
"$clang_format" -i "$tmp/bad.cc"
if ! "$check" "$clang_format" "$tmp" >"$tmp/out2" 2>&1; then
  echo "FAIL: check_format rejected a formatted file"; cat "$tmp/out2"; exit 1
fi
echo "check_format self-test: rejects unformatted, accepts formatted"
