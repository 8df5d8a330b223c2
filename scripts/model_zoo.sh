#!/usr/bin/env bash
# The model zoo (models/lite/): the lite SECOND-IoU checkpoints the full demo trains (source only,
# source with ROS, oracle, ST, ST + BS-AL, STAL3D), exported without their optimizer state
# (`stal3d export`), with models/lite/zoo.{md,json}: each model's config, its AP on the demo's
# simulated KITTI-like target val split (200 frames) and its size. models/README.md lists them.
#
#   scripts/model_zoo.sh      runs (or resumes) the full demo, then exports; about 45 minutes on 2 cores
#
# The demo runs frozen copies of the binaries (output/zoo/bin), so rebuilding the tree while it
# runs changes nothing in it; a rerun reuses finished demo runs.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh
source scripts/lib/freeze_binaries.sh  # copy_build_binaries
build="${STAL3D_BUILD_DIR:-build}"
frozen=output/zoo/bin
rm -rf "$frozen.tmp"
copy_build_binaries "$build" "$frozen.tmp"
rm -rf "$frozen"
mv "$frozen.tmp" "$frozen"
export LD_LIBRARY_PATH="$frozen${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"  # before the build tree's RUNPATH
bin="$frozen/stal3d"

STAL3D_BIN="$bin" scripts/demo.sh

runs=output/demo/full/runs
zoo=models/lite
mkdir -p "$zoo"
rows=()
for m in source_only source_ros oracle st st_bsal stal3d; do
  ckpt="$runs/$m/ckpt/adapt_final.pt"
  [[ -f $ckpt ]] || ckpt="$runs/$m/ckpt/pretrain_final.pt"
  "$bin" export --checkpoint "$ckpt" --out "$zoo/$m.pt"
  rows+=(--run "$m=$runs/$m")
done
"$bin" compare --title "The model zoo: lite SECOND-IoU, simulated waymo_like -> kitti_like, target val (200 frames), AP_BEV / AP_3D (moderate, R40)" \
  "${rows[@]}" --source-only source_only --oracle oracle --gap-class Car --out "$zoo/zoo"

# Size, config and checksum per model, beside the AP table.
{
  echo
  echo "| model | config | file | size | sha256 (first 16) |"
  echo "|---|---|---|---|---|"
  for m in source_only source_ros oracle st st_bsal stal3d; do
    size=$(stat -c %s "$zoo/$m.pt")
    sum=$(sha256sum "$zoo/$m.pt" | cut -c1-16)
    echo "| $m | configs/experiments/$m.json | $zoo/$m.pt | $(awk -v s="$size" 'BEGIN { printf "%.2f MB", s / 1048576 }') | $sum |"
  done
} >> "$zoo/zoo.md"
echo "model zoo: $zoo/*.pt, table $zoo/zoo.md"
