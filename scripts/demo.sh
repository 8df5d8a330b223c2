#!/usr/bin/env bash
# The main job: unsupervised domain adaptation from a simulated Waymo-like source to a simulated
# KITTI-like target with the lite SECOND-IoU, end to end on this machine:
#   set-up + build -> simulate both domains -> Stage I (source only; ROS) -> oracle on the target
#   -> Stage II from the ROS weights, the rows of the paper's Table 3: ST (self-training on the target
#      only), ST + BS-AL (source + target batches, background-suppressed adversarial alignment) and
#      STAL3D (ST + BS-AL + SFM)
#   -> evaluation on the target val split
#   -> the AP table with the closed gap on Car (Markdown + JSON) and BEV pictures.
# The paper's full tables, over seeds, are scripts/paper_tables.sh.
# Everything lands in output/demo/<tag>/ (runs in output/demo/<tag>/runs/<method>/). A rerun skips
# finished runs and resumes an interrupted one from its last checkpoint.
#
#   scripts/demo.sh            full demo (under 45 minutes on 2 cores)
#   scripts/demo.sh --quick    a few minutes: the model zoo's lite checkpoints (models/lite/, which
#                              this full demo trains, scripts/model_zoo.sh) evaluated on fresh
#                              simulated target frames none of them saw, and STAL3D continued for one
#                              epoch from the shipped ROS weights on them (the training path, smoke-sized)
# Environment: STAL3D_BIN runs that stal3d binary instead of the build's (scripts/model_zoo.sh
# freezes one, so rebuilding the tree meanwhile changes nothing in a running demo).
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
case "${1:-}" in
  --quick) quick=1 ;;
  "") ;;
  *) echo "usage: scripts/demo.sh [--quick]" >&2; exit 2 ;;
esac

if [[ -n ${STAL3D_BIN:-} ]]; then
  scripts/setup.sh --no-build
  bin="$STAL3D_BIN"
else
  scripts/setup.sh
  bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
fi
threads="${STAL3D_NUM_THREADS:-0}"
zoo=models/lite

if [[ $quick == 1 ]]; then
  # Other seeds than the full demo's: scenes no zoo model trained on.
  tag=quick; src_frames=30; tgt_frames=120; src_seed=11; tgt_seed=12; adapt_epochs=1
  src_train=24; tgt_train=16; tgt_val=60
else
  tag=full; src_frames=400; tgt_frames=400; src_seed=1; tgt_seed=2; pre_epochs=10; adapt_epochs=6; interval=2
  src_train=320; tgt_train=200; tgt_val=200
fi
out="output/demo/$tag"
data="data/demo_$tag"
mkdir -p "$out/runs"
start=$(date +%s)

echo "== simulating the domains into $data (frames already there are kept)"
"$bin" --threads "$threads" simulate --domain configs/domains/waymo_like.json --frames "$src_frames" --seed "$src_seed" \
  --out "$data/sim_waymo" --no-progress
"$bin" --threads "$threads" simulate --domain configs/domains/kitti_like.json --frames "$tgt_frames" --seed "$tgt_seed" \
  --out "$data/sim_kitti" --no-progress

common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=$src_train" --set "target.max_train_frames=$tgt_train"
        --set "target.max_val_frames=$tgt_val" --set "tag=$tag")

# train <method> [extra --set ...]: fresh, resumed, or skipped when its report exists.
train() {
  local method=$1; shift
  local dir="$out/runs/$method"
  if [[ -f "$dir/report.json" ]]; then
    echo "== $method: finished earlier ($dir/report.json)"
    return
  fi
  local resume=()
  [[ -f "$dir/ckpt/latest.txt" ]] && resume=(--resume)
  echo "== $method"
  "$bin" --threads "$threads" train --config "configs/experiments/$method.json" --output "$dir" \
    "${common[@]}" "$@" "${resume[@]}"
}

if [[ $quick == 1 ]]; then
  for m in source_only source_ros oracle st st_bsal stal3d; do
    [[ -f $zoo/$m.pt ]] || { echo "demo --quick: $zoo/$m.pt is missing (scripts/model_zoo.sh makes it)" >&2; exit 1; }
    echo "== $m (zoo): $zoo/$m.pt on $tgt_val fresh target val frames"
    "$bin" --threads "$threads" eval --config "configs/experiments/$m.json" --checkpoint "$zoo/$m.pt" \
      "${common[@]}" --out "$out/runs/zoo_$m" | tail -n 1
  done
  train stal3d --set "adapt.init_checkpoint=$zoo/source_ros.pt" --set "pretrain.epochs=0" \
    --set "adapt.epochs=$adapt_epochs" --set "adapt.pseudo_label.interval=1"
  "$bin" compare --title "lite waymo_like -> kitti_like: the model zoo (models/lite/) on $tgt_val fresh target val frames, AP_BEV / AP_3D (moderate, R40)" \
    --run "source_only=$out/runs/zoo_source_only" --run "source_ros=$out/runs/zoo_source_ros" \
    --run "st=$out/runs/zoo_st" --run "st_bsal=$out/runs/zoo_st_bsal" --run "stal3d=$out/runs/zoo_stal3d" \
    --run "oracle=$out/runs/zoo_oracle" --run "stal3d_1_epoch_here=$out/runs/stal3d" \
    --source-only source_only --oracle oracle --gap-class Car --out "$out/results"
  frame=$(head -n 1 "$data/sim_kitti/ImageSets/val.txt")
  "$bin" --threads "$threads" viz --points "$data/sim_kitti/training/velodyne/$frame.bin" \
    --labels "$data/sim_kitti/training/label_2/$frame.txt" --calib "$data/sim_kitti/training/calib/$frame.txt" \
    --checkpoint "$zoo/stal3d.pt" --frs --out "$out/frame_${frame}_zoo_stal3d.png"
  cat <<EOF
What these numbers are: the first six rows are the shipped lite checkpoints (trained by the full
demo: scripts/model_zoo.sh, models/README.md) evaluated on $tgt_val simulated KITTI-like frames that
none of them trained on, so they show the adaptation result in small; with $tgt_val frames a row
moves by a few AP between frame sets (the full demo evaluates on 200). The last row continues
STAL3D for $adapt_epochs epoch from the shipped ROS weights on $tgt_train fresh target frames: it
exercises the training path (pseudo-labels, BS-AL, SFM) and is no result of its own (one epoch on
round-0 labels pulls the weights off their start; the full demo's six epochs recover from that).
EOF
  echo "demo (quick) finished in $(( $(date +%s) - start )) s; table: $out/results.md"
  exit 0
fi

pre=(--set "pretrain.epochs=$pre_epochs")
train source_only "${pre[@]}"
train source_ros "${pre[@]}"
# The oracle sees fewer target frames than the source runs see source frames: it gets as many
# optimizer steps (epochs scaled by src_train / tgt_train).
train oracle --set "source.set.root=$data/sim_kitti" --set "source.max_train_frames=$tgt_train" \
  --set "pretrain.epochs=$(( (pre_epochs * src_train + tgt_train - 1) / tgt_train ))"
adapt=(--set "adapt.init_checkpoint=$out/runs/source_ros/ckpt/pretrain_final.pt" --set "adapt.epochs=$adapt_epochs"
       --set "adapt.pseudo_label.interval=$interval")
train st "${adapt[@]}"
train st_bsal "${adapt[@]}"
train stal3d "${adapt[@]}"

echo "== results"
"$bin" compare --title "lite waymo_like -> kitti_like, AP_BEV / AP_3D (moderate, R40), target val" \
  --run "source_only=$out/runs/source_only" --run "source_ros=$out/runs/source_ros" --run "st=$out/runs/st" \
  --run "st_bsal=$out/runs/st_bsal" --run "stal3d=$out/runs/stal3d" --run "oracle=$out/runs/oracle" \
  --source-only source_only --oracle oracle --gap-class Car --out "$out/results"

# A target val frame: points, ground truth (green) and STAL3D's detections (red), its FRS map and
# the top-20% mask.
frame=$(head -n 1 "$data/sim_kitti/ImageSets/val.txt")
"$bin" --threads "$threads" viz --points "$data/sim_kitti/training/velodyne/$frame.bin" \
  --labels "$data/sim_kitti/training/label_2/$frame.txt" --calib "$data/sim_kitti/training/calib/$frame.txt" \
  --checkpoint "$out/runs/stal3d/ckpt/adapt_final.pt" --frs --out "$out/frame_${frame}_stal3d.png"
echo "curves: $out/runs/*/plots/*.png; pseudo-labels: $out/runs/stal3d/ps_label/"
echo "demo ($tag) finished in $(( $(date +%s) - start )) s; table: $out/results.md"
