#!/usr/bin/env bash
# The ablation study of the paper on the lite waymo_like -> kitti_like task, fixed seeds:
#   source_only, source_ros, st, st_bsal, stal3d, oracle (+ with --variants the BS-AL variants
#   (plain AL, channel attention beta 2 / 4, FRS k 0.05 ... 0.50) and the SFM loss-term combinations)
# then results/ablation.md + results/ablation.json: AP_BEV / AP_3D (moderate, R40) per class, the
# mean and the closed gap, final models (and a second table of the best evaluations, selected with
# target labels as the ST3D code bases do). Runs land in output/ablation/runs/<method>; a rerun skips
# finished runs and resumes interrupted ones. A few hours on 2 cores with the defaults; the
# environment scales it: STAL3D_ABLATION_FRAMES (per domain), STAL3D_ABLATION_PRETRAIN_EPOCHS,
# STAL3D_ABLATION_ADAPT_EPOCHS, STAL3D_ABLATION_DATA (simulated data folder), STAL3D_ABLATION_OUT
# (run folder). With the demo's settings (400 frames, 10 + 6 epochs, data/demo_full,
# output/demo/full) it reuses the demo's four runs and adds st and st_bsal.
set -euo pipefail
cd "$(dirname "$0")/.."
variants=0
[[ "${1:-}" == "--variants" ]] && variants=1
scripts/setup.sh
bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
threads="${STAL3D_NUM_THREADS:-0}"
frames="${STAL3D_ABLATION_FRAMES:-800}"
pre_epochs="${STAL3D_ABLATION_PRETRAIN_EPOCHS:-12}"
adapt_epochs="${STAL3D_ABLATION_ADAPT_EPOCHS:-8}"
out="${STAL3D_ABLATION_OUT:-output/ablation}"
data="${STAL3D_ABLATION_DATA:-data/ablation}"
mkdir -p "$out/runs" results

"$bin" --threads "$threads" simulate --domain configs/domains/waymo_like.json --frames "$frames" --seed 1 \
  --out "$data/sim_waymo" --no-progress
"$bin" --threads "$threads" simulate --domain configs/domains/kitti_like.json --frames "$frames" --seed 2 \
  --out "$data/sim_kitti" --no-progress

common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=0" --set "target.max_train_frames=0" --set "target.max_val_frames=0"
        --set "seed=0" --set "tag=ablation")
pre=(--set "pretrain.epochs=$pre_epochs")
adapt=(--set "adapt.init_checkpoint=$out/runs/source_ros/ckpt/pretrain_final.pt" --set "adapt.epochs=$adapt_epochs")

train() {
  local config=$1; shift
  local method
  method=$(basename "$config" .json)
  local dir="$out/runs/$method"
  if [[ -f "$dir/report.json" ]]; then echo "== $method: finished earlier"; return; fi
  local resume=()
  [[ -f "$dir/ckpt/latest.txt" ]] && resume=(--resume)
  echo "== $method"
  "$bin" --threads "$threads" train --config "configs/experiments/$config" --output "$dir" "${common[@]}" "$@" \
    "${resume[@]}"
}

train source_only.json "${pre[@]}"
train source_ros.json "${pre[@]}"
# The oracle gets as many optimizer steps as the source runs (the target split is smaller).
src_n=$(wc -l < "$data/sim_waymo/ImageSets/train.txt")
tgt_n=$(wc -l < "$data/sim_kitti/ImageSets/train.txt")
train oracle.json --set "source.set.root=$data/sim_kitti" \
  --set "pretrain.epochs=$(( (pre_epochs * src_n + tgt_n - 1) / tgt_n ))"
for m in st st_source_label st_bsal stal3d; do train "$m.json" "${adapt[@]}"; done
rows=(--run "source_only=$out/runs/source_only" --run "source_ros=$out/runs/source_ros" --run "st=$out/runs/st"
      --run "st_source_label=$out/runs/st_source_label"
      --run "st_bsal=$out/runs/st_bsal" --run "stal3d=$out/runs/stal3d" --run "oracle=$out/runs/oracle")
if [[ $variants == 1 ]]; then
  for f in configs/experiments/ablation/*.json; do
    train "ablation/$(basename "$f")" "${adapt[@]}"
    rows+=(--run "$(basename "$f" .json)=$out/runs/$(basename "$f" .json)")
  done
fi

title="lite waymo_like -> kitti_like ($frames frames per domain, $pre_epochs + $adapt_epochs epochs)"
"$bin" compare --title "$title, final models" "${rows[@]}" --source-only source_only --oracle oracle --gap-class Car \
  --out results/ablation_final > /dev/null
"$bin" compare --which best --title "$title" "${rows[@]}" --source-only source_only --oracle oracle --gap-class Car \
  --out results/ablation_best > /dev/null
# results/ablation.md holds the written analysis of a study (runs, seeds, diagnosis); a rerun never
# overwrites it. The fresh tables always land in results/ablation_{final,best}.md / .json; a first
# run (no ablation.md yet) starts ablation.md from them.
cp results/ablation_final.json results/ablation.json
if [[ -f results/ablation.md ]]; then
  cat results/ablation_final.md
  echo "results/ablation.md (the analysis) was kept; this run's tables: results/ablation_final.md, results/ablation_best.md"
  exit 0
fi
{
  echo "# STAL3D ablation on the simulated lite task"
  echo
  echo "Produced by \`scripts/ablation.sh\` on $(date -u +%Y-%m-%d) ($(nproc) cores). Expected ordering (the paper):"
  echo "source_only < st < st_bsal < stal3d <= oracle. The paper's own numbers are on real Waymo -> KITTI with the"
  echo "full SECOND-IoU and are not comparable to these simulated lite figures; they are not reproduced here."
  echo
  cat results/ablation_final.md
  echo
  cat results/ablation_best.md
} > results/ablation.md.tmp
mv results/ablation.md.tmp results/ablation.md
cat results/ablation.md
