#!/usr/bin/env bash
# The main job. For now: the geometry ops on the real KITTI frames in ../shared/data/real
# (voxelization, points in boxes, rotated IoU and NMS), with a BEV picture and a JSON summary per
# frame under output/ops_demo/. Later issues turn this into the full adaptation demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build_dir="${STAL3D_BUILD_DIR:-build}"
data="${STAL3D_KITTI_DIR:-../shared/data/real/kitti_object}"
for frame in 000000 000001 000002; do
  "$build_dir/stal3d/stal3d" ops-demo --data "$data" --frame "$frame" --out output/ops_demo
  echo
done
