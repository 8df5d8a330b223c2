#!/usr/bin/env bash
# BF16 against FP32 on the full demo's lite task (issue 20's accuracy record):
#   1. every model-zoo checkpoint (models/lite, FP32 weights) evaluated in fp32 and in bf16 on the
#      demo's 200 simulated KITTI-like target val frames, and on 800 fresh ones (1b);
#   2. Stage I (source with ROS) and Stage II (STAL3D from those weights) trained in bf16 and in
#      fp32, seeds 0 .. N-1, with the full demo's data and schedule, each evaluated in its own
#      precision.
#   3. the bf16-trained checkpoints evaluated in fp32.
# Writes results/precision_bf16_{eval,eval_large,training,cross}.{md,json};
# results/precision_bf16.md is the reading. Runs live in output/precision/ (resumable: a rerun
# skips finished runs and resumes an interrupted one, so --seeds 5 after --seeds 3 adds two seeds);
# about 12 minutes per seed on 2 cores of an AVX512-BF16 machine.
#
#   scripts/precision_record.sh [--seeds N]    (default 3; the committed record used --seeds 5)
#
# It runs frozen copies of the binaries (output/precision/bin), so rebuilding the tree meanwhile
# changes nothing in it.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=3
while (($#)); do
  case "$1" in
    --seeds) seeds="$2"; shift ;;
    *) echo "precision_record.sh: unknown argument '$1' (expected --seeds N)" >&2; exit 2 ;;
  esac
  shift
done
[[ $seeds =~ ^[1-9][0-9]*$ ]] || { echo "precision_record.sh: --seeds needs a positive integer, got '$seeds'" >&2; exit 2; }
seed_list=$(seq 0 $((seeds - 1)))

scripts/setup.sh
source scripts/lib/freeze_binaries.sh  # copy_build_binaries
build="${STAL3D_BUILD_DIR:-build}"
frozen=output/precision/bin
if [[ ! -x $frozen/stal3d ]]; then
  rm -rf "$frozen.tmp"
  copy_build_binaries "$build" "$frozen.tmp"
  mv "$frozen.tmp" "$frozen"
fi
export LD_LIBRARY_PATH="$frozen${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"  # before the build tree's RUNPATH
bin="$frozen/stal3d"
threads="${STAL3D_NUM_THREADS:-0}"

# The full demo's data and schedule (scripts/demo.sh).
data=data/demo_full
out=output/precision
"$bin" --threads "$threads" simulate --domain configs/domains/waymo_like.json --frames 400 --seed 1 \
  --out "$data/sim_waymo" --no-progress
"$bin" --threads "$threads" simulate --domain configs/domains/kitti_like.json --frames 400 --seed 2 \
  --out "$data/sim_kitti" --no-progress
common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=320" --set "target.max_train_frames=200"
        --set "target.max_val_frames=200" --set "tag=precision")

# eval_zoo <folder> <table> <frames> [--set ...]: the six zoo checkpoints in both precisions.
eval_zoo() {
  local folder=$1 table=$2 frames=$3; shift 3
  local runs=() m p dir
  for m in source_only source_ros oracle st st_bsal stal3d; do
    for p in fp32 bf16; do
      dir="$out/$folder/${m}_$p"
      [[ -f $dir/summary.json ]] || "$bin" --threads "$threads" eval --config "configs/experiments/$m.json" \
        --checkpoint "models/lite/$m.pt" "${common[@]}" "$@" --precision "$p" --out "$dir" | tail -n 1
      runs+=(--run "${m}_$p=$dir")
    done
  done
  "$bin" compare --title "The model zoo (FP32 weights) evaluated in fp32 and in bf16, lite waymo_like -> kitti_like, $frames target val frames, AP_BEV / AP_3D (moderate, R40)" \
    "${runs[@]}" --out "$table"
}

echo "== 1. the model zoo in fp32 and bf16 on 200 target val frames"
eval_zoo eval results/precision_bf16_eval 200
# One box crossing IoU 0.7 moves AP_3D by ~0.4 on 200 frames' ~300 cars, the size of the issue's
# 0.5 target: the same comparison on a fresh simulated val split four times as large.
echo "== 1b. the model zoo in fp32 and bf16 on 800 fresh target val frames"
"$bin" --threads "$threads" simulate --domain configs/domains/kitti_like.json --frames 1600 --seed 11 \
  --out "$data/sim_kitti_val_large" --no-progress
eval_zoo eval_large results/precision_bf16_eval_large 800 --set "target.set.root=$data/sim_kitti_val_large" \
  --set "target.max_val_frames=800"

# train <name> <method> <precision> <seed> [--set ...]: fresh, resumed, or skipped when finished.
train() {
  local name=$1 method=$2 precision=$3 seed=$4; shift 4
  local dir="$out/runs/$name"
  if [[ -f "$dir/report.json" ]]; then
    echo "== $name: finished earlier"
    return
  fi
  local resume=()
  [[ -f "$dir/ckpt/latest.txt" ]] && resume=(--resume)
  echo "== $name"
  "$bin" --threads "$threads" train --config "configs/experiments/$method.json" --output "$dir" --no-progress \
    "${common[@]}" --set "seed=$seed" --precision "$precision" "$@" "${resume[@]}"
}

echo "== 2. Stage I and Stage II trained in each precision"
runs=()
for seed in $seed_list; do
  for p in bf16 fp32; do
    train "source_ros_${p}_s$seed" source_ros "$p" "$seed" --set "pretrain.epochs=10"
    train "stal3d_${p}_s$seed" stal3d "$p" "$seed" \
      --set "adapt.init_checkpoint=$out/runs/source_ros_${p}_s$seed/ckpt/pretrain_final.pt" \
      --set "adapt.epochs=6" --set "adapt.pseudo_label.interval=2"
  done
done
for stage in source_ros stal3d; do
  for p in fp32 bf16; do
    for seed in $seed_list; do runs+=(--run "${stage}_${p}_s$seed=$out/runs/${stage}_${p}_s$seed"); done
  done
done
"$bin" compare --title "Trained in fp32 and in bf16 (seeds 0 to $((seeds - 1))), lite waymo_like -> kitti_like, 200 target val frames, AP_BEV / AP_3D (moderate, R40)" \
  "${runs[@]}" --out results/precision_bf16_training

echo "== 3. the bf16-trained checkpoints evaluated in fp32 (checkpoints do not depend on the precision)"
runs=()
for seed in $seed_list; do
  for stage in source_ros stal3d; do
    ckpt="$out/runs/${stage}_bf16_s$seed/ckpt/$([[ $stage == stal3d ]] && echo adapt_final || echo pretrain_final).pt"
    dir="$out/eval/${stage}_bf16_s${seed}_in_fp32"
    [[ -f $dir/summary.json ]] || "$bin" --threads "$threads" eval --config "configs/experiments/$stage.json" \
      --checkpoint "$ckpt" "${common[@]}" --precision fp32 --out "$dir" | tail -n 1
    runs+=(--run "${stage}_bf16_s${seed}=$out/runs/${stage}_bf16_s$seed" --run "${stage}_bf16_s${seed}_in_fp32=$dir")
  done
done
"$bin" compare --title "Trained in bf16, evaluated in bf16 (the run's own evaluation) and in fp32, 200 target val frames, AP_BEV / AP_3D (moderate, R40)" \
  "${runs[@]}" --out results/precision_bf16_cross
echo "tables: results/precision_bf16_eval.md, results/precision_bf16_training.md, results/precision_bf16_cross.md"
