#!/bin/sh
# Regenerates the face model and avatars in this folder from the project's own generator.
# Usage: assets/face/regenerate.sh [BUILD_DIR]   (default: build)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-"$here/../../build"}
"$build/bin/facecast-capture" make-face --out "$here" --avatar a=1 b=2
