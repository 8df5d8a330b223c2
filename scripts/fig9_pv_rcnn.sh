#!/usr/bin/env bash
# The paper's Fig. 9 in small (issue 22): STAL3D is not tied to SECOND-IoU. The lite PV-RCNN
# (configs/models/pv_rcnn_lite.json) on the demo's simulated Waymo -> KITTI task (the same domains,
# frames, splits and schedule as scripts/demo.sh), the rows Source only, ST3D, ST3D++, STAL3D and
# Oracle (configs/experiments/pv_rcnn/; ST3D, ST3D++ and STAL3D start from the PV-RCNN ROS
# weights), AP_BEV / AP_3D of Car, Pedestrian and Cyclist on the target val split.
#
# Resumable: a finished row is skipped, an interrupted one resumes from its last checkpoint. Each
# finished row's report.json is kept in results/fig9_pv_rcnn/<row>/ (committed), so a new machine
# rebuilds the table without training; Source w/ ROS is trained again there only when a Stage-II
# row still needs its weights. Writes results/fig9_pv_rcnn.md + .json.
#
#   scripts/fig9_pv_rcnn.sh [--jobs J]    (J runs at a time, 1 thread each; default 2)
# The first start copies the build's binaries into output/fig9_pv_rcnn/bin (scripts/lib/freeze_binaries.sh)
# and every run uses that copy.
set -euo pipefail
[[ ${STAL3D_PRIVATE_COPY:-} == "$0" ]] && lib=$STAL3D_PRIVATE_REPO/scripts/lib || lib=$(dirname "$0")/lib
source "$lib/private_copy.sh"  # runs a private copy of this script (an edit meanwhile is safe)
jobs=2
while (($#)); do
  case "$1" in
    --jobs) jobs="$2"; shift ;;
    *) echo "usage: scripts/fig9_pv_rcnn.sh [--jobs J]" >&2; exit 2 ;;
  esac
  shift
done
out=output/fig9_pv_rcnn
data=data/demo_full  # the demo's frames (scripts/demo.sh writes the same ones)
archive=results/fig9_pv_rcnn
mkdir -p "$out/runs" "$archive"
source scripts/lib/freeze_binaries.sh
use_frozen_binaries "$out"
start=$(date +%s)

echo "== simulating the demo's domains into $data (frames already there are kept)"
"$bin" simulate --domain configs/domains/waymo_like.json --frames 400 --seed 1 --out "$data/sim_waymo" --no-progress
"$bin" simulate --domain configs/domains/kitti_like.json --frames 400 --seed 2 --out "$data/sim_kitti" --no-progress
common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=320" --set "target.max_train_frames=200" --set "target.max_val_frames=200"
        --set "tag=fig9_pv_rcnn")
pre_epochs=10
# The oracle sees 200 target frames for the source runs' 320: as many optimizer steps (epochs x 320 / 200).
declare -A extra=(
  [source_only]="--set pretrain.epochs=$pre_epochs"
  [source_ros]="--set pretrain.epochs=$pre_epochs"
  [oracle]="--set source.set.root=$data/sim_kitti --set source.max_train_frames=200 --set pretrain.epochs=$(( (pre_epochs * 320 + 199) / 200 ))"
)
for r in st3d st3d_pp stal3d; do
  extra[$r]="--set adapt.init_checkpoint=$out/runs/source_ros/ckpt/pretrain_final.pt --set adapt.epochs=6 --set adapt.pseudo_label.interval=2"
done

done_row() { [[ -f $out/runs/$1/report.json || -f $archive/$1/report.json ]]; }
ros_weights="$out/runs/source_ros/ckpt/pretrain_final.pt"
# Stage II needs the ROS weights, which the archive does not keep: Source w/ ROS trains again when a
# Stage-II row is still to run and its weights are not here.
needs_training() {
  if [[ $1 == source_ros && ! -f $ros_weights ]]; then
    local r
    for r in st3d st3d_pp stal3d; do done_row "$r" || return 0; done
  fi
  ! done_row "$1"
}
# train ROW: fresh, resumed, or skipped when finished (here or in the archive).
train() {
  local row=$1 dir="$out/runs/$1"
  if ! needs_training "$row"; then echo "== $row: finished earlier"; return; fi
  local resume=()
  [[ -f $dir/ckpt/latest.txt ]] && resume=(--resume)
  echo "== $row: training ($dir/train.log)"
  mkdir -p "$dir"
  # shellcheck disable=SC2086  # extra[] holds --set pairs
  "$bin" --threads 1 train --config "configs/experiments/pv_rcnn/$row.json" --output "$dir" --no-progress \
    "${common[@]}" ${extra[$row]} "${resume[@]}" >> "$dir/train.log" 2>&1
  mkdir -p "$archive/$row"
  cp "$dir/report.json" "$archive/$row/report.json.tmp" && mv "$archive/$row/report.json.tmp" "$archive/$row/report.json"
  echo "== $row: done, $(( $(date +%s) - start )) s since the start"
}

# `jobs` rows at a time in this order; the Stage-II rows wait for the ROS weights.
train source_ros &
for r in source_only oracle; do
  while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; done
  train "$r" &
done
for r in st3d st3d_pp stal3d; do
  if needs_training "$r"; then
    while [[ ! -f $ros_weights ]] && (($(jobs -rp | wc -l) > 0)); do wait -n || true; done
    [[ -f $ros_weights ]] || { echo "fig9: no ROS weights ($ros_weights); see $out/runs/source_ros/train.log" >&2; exit 1; }
  fi
  while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; done
  train "$r" &
done
wait
for r in source_only source_ros oracle st3d st3d_pp stal3d; do
  done_row "$r" || { echo "fig9: $r did not finish (see $out/runs/$r/train.log); rerun to resume" >&2; exit 1; }
done

# The table names the committed copies of the reports.
run_dir() { if [[ -f $archive/$1/report.json ]]; then echo "$archive/$1"; else echo "$out/runs/$1"; fi; }
"$bin" compare --title "Fig. 9 in small: lite PV-RCNN, simulated waymo_like -> kitti_like, AP_BEV / AP_3D (moderate, R40), target val" \
  --run "source_only=$(run_dir source_only)" --run "source_ros=$(run_dir source_ros)" --run "st3d=$(run_dir st3d)" \
  --run "st3d_pp=$(run_dir st3d_pp)" --run "stal3d=$(run_dir stal3d)" --run "oracle=$(run_dir oracle)" \
  --source-only source_only --oracle oracle --gap-class Car --out results/fig9_pv_rcnn
echo "fig9 finished in $(( $(date +%s) - start )) s; table: results/fig9_pv_rcnn.md (rerun: scripts/fig9_pv_rcnn.sh)"
