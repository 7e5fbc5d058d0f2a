#!/usr/bin/env bash
# The two Quick start commands (README.md):
#   deploy/quickstart.sh demo   install what is missing, build, run a session with simulated participants
#   deploy/quickstart.sh test   install what is missing, build, run the test suite (what CI runs)
# Builds into build/ (executables in build/bin/). With CI=true warnings are errors.
set -euo pipefail
cd "$(dirname "$0")/.."

job=${1:-}
case "$job" in
  demo|test) ;;
  -h|--help) sed -n '2,5p' "$0" | sed 's/^# //'; exit 0 ;;
  *) echo "usage: deploy/quickstart.sh demo|test" >&2; exit 2 ;;
esac

deploy/install-deps.sh
# ccache (when installed) then reuses objects across clones of the repository.
export CCACHE_BASEDIR=$PWD
preset=release
[ "${CI:-}" = "true" ] && preset=ci
cmake --preset "$preset" >/dev/null
cmake --build build

if [ "$job" = demo ]; then
  exec deploy/demo.sh
fi
# The default run excludes the `slow` and `lint` labels (README: Building and testing by hand).
cd build
exec ctest --output-on-failure --label-exclude 'slow|lint' --timeout 300 -j2
