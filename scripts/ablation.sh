#!/usr/bin/env bash
# The ablation study of the paper on the lite waymo_like -> kitti_like task, fixed seeds:
#   source_only, source_ros, st, st_bsal, stal3d, oracle (+ with --variants the BS-AL variants
#   (plain AL, channel attention beta 2 / 4, FRS k 0.05 ... 0.50) and the SFM loss-term combinations)
# then results/ablation.md + results/ablation.json: AP_BEV / AP_3D (moderate, R40) per class, the
# mean and the closed gap, final models (and a second table of the best evaluations, selected with
# target labels as the ST3D code bases do). Runs land in output/ablation/runs/<method>; a rerun skips
# finished runs and resumes interrupted ones. A few hours on 2 cores (STAL3D_ABLATION_FRAMES and
# STAL3D_ABLATION_EPOCHS scale it).
set -euo pipefail
cd "$(dirname "$0")/.."
variants=0
[[ "${1:-}" == "--variants" ]] && variants=1
scripts/setup.sh
bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
threads="${STAL3D_NUM_THREADS:-0}"
frames="${STAL3D_ABLATION_FRAMES:-800}"
epochs="${STAL3D_ABLATION_EPOCHS:-12}"
out=output/ablation
data=data/ablation
mkdir -p "$out/runs" results

"$bin" --threads "$threads" simulate --domain configs/domains/waymo_like.json --frames "$frames" --seed 1 \
  --out "$data/sim_waymo" --no-progress
"$bin" --threads "$threads" simulate --domain configs/domains/kitti_like.json --frames "$frames" --seed 2 \
  --out "$data/sim_kitti" --no-progress

common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=0" --set "target.max_train_frames=0" --set "target.max_val_frames=0"
        --set "pretrain.epochs=$epochs" --set "seed=0" --set "tag=ablation")
adapt=(--set "adapt.init_checkpoint=$out/runs/source_ros/ckpt/pretrain_final.pt" --set "adapt.epochs=$epochs")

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

train source_only.json
train source_ros.json
train oracle.json --set "source.set.root=$data/sim_kitti"
for m in st st_bsal stal3d; do train "$m.json" "${adapt[@]}"; done
rows=(--run "source_only=$out/runs/source_only" --run "source_ros=$out/runs/source_ros" --run "st=$out/runs/st"
      --run "st_bsal=$out/runs/st_bsal" --run "stal3d=$out/runs/stal3d" --run "oracle=$out/runs/oracle")
if [[ $variants == 1 ]]; then
  for f in configs/experiments/ablation/*.json; do
    train "ablation/$(basename "$f")" "${adapt[@]}"
    rows+=(--run "$(basename "$f" .json)=$out/runs/$(basename "$f" .json)")
  done
fi

title="lite waymo_like -> kitti_like ($frames frames per domain, $epochs epochs per stage)"
"$bin" compare --title "$title, final models" "${rows[@]}" --source-only source_only --oracle oracle \
  --out results/ablation_final > /dev/null
"$bin" compare --which best --title "$title" "${rows[@]}" --source-only source_only --oracle oracle \
  --out results/ablation_best > /dev/null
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
cp results/ablation_final.json results/ablation.json
cat results/ablation.md
