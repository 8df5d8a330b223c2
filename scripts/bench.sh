#!/usr/bin/env bash
# Benchmarks: one line per figure, `BENCH <name> <value> <unit> target <value>`.
# Usage: scripts/bench.sh [--json FILE] [--threads N] [--only GROUP]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
build_dir="${STAL3D_BUILD_DIR:-build}"
exec "$build_dir/tests/stal3d_bench" --frame ../shared/data/real/kitti_object/training/velodyne/000000.bin "$@"
