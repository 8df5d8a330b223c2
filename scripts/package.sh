#!/usr/bin/env bash
# Builds the Debian package: build/stal3d_<version>_amd64.deb (then: sudo apt install ./build/stal3d_*.deb).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build_dir="${STAL3D_BUILD_DIR:-build}"
(cd "$build_dir" && cpack -G DEB --config CPackConfig.cmake)
ls "$build_dir"/stal3d_*_amd64.deb
