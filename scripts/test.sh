#!/usr/bin/env bash
# Set-up + build, then the test suite. Usage: scripts/test.sh [--all] [ctest args...]
#   The default run skips tests labelled `long` (kept under 15 minutes on 2 cores with the build);
#   `--all` runs them too. `slow` marks tests of 10 s or more that still run by default.
set -euo pipefail
cd "$(dirname "$0")/.."
# Headless Chromium renders the 3-D HTML viewer in its test (tests/viz/test_html_scene.cpp).
STAL3D_EXTRA_PACKAGES="chromium" scripts/setup.sh
build_dir="${STAL3D_BUILD_DIR:-build}"
args=(--output-on-failure)
if [ "${1:-}" = "--all" ]; then
  shift
else
  args+=(-LE long)
fi
cd "$build_dir"
STAL3D_NUM_THREADS="${STAL3D_NUM_THREADS:-1}" ctest "${args[@]}" "$@"
