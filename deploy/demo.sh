#!/usr/bin/env bash
# The main job: a session with simulated participants on loopback, no hardware needed.
# Expects a build in build/ (deploy/quickstart.sh demo makes it).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin
"$bin/facecast-capture" --help
