#!/usr/bin/env bash
# The pseudo-label threshold rules side by side on the lite demo task (issue 18: the rule decides
# the benchmark more than any row does): the Table 3 rows of the full demo (ST, ST + BS-AL,
# STAL3D, from the same ROS weights, same data and schedule) under each rule:
#   quantile           each round keeps the top 30 % of its own candidates (the demo's rule)
#   fixed              ST3D's 0.6 / 0.2 (0.55 / 0.2 pedestrian, cyclist)
#   source_precision   calibrated once from the ROS weights on the labelled source val split
#                      (score at precision 0.8 / 0.5)
# Needs the full demo's runs (scripts/demo.sh; the quantile rows are its own). Writes
# results/threshold_rules_lite.{md,json} with the AP table, and per run the pseudo-label precision
# / recall of each round.
#
#   scripts/threshold_rules.sh        about 25 minutes on 2 cores after the demo
set -euo pipefail
cd "$(dirname "$0")/.."

bin="${STAL3D_BIN:-${STAL3D_BUILD_DIR:-build}/stal3d/stal3d}"
demo=output/demo/full
data=data/demo_full
out=output/threshold_rules
for m in source_only source_ros oracle st st_bsal stal3d; do
  [[ -f $demo/runs/$m/report.json ]] || { echo "threshold_rules: run scripts/demo.sh first ($demo/runs/$m)" >&2; exit 1; }
done
mkdir -p "$out"
common=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set "source.max_train_frames=320" --set "target.max_train_frames=200" --set "target.max_val_frames=200"
        --set "adapt.init_checkpoint=$demo/runs/source_ros/ckpt/pretrain_final.pt" --set "adapt.epochs=6"
        --set "adapt.pseudo_label.interval=2")
runs=(--run "source_only=$demo/runs/source_only" --run "source_ros=$demo/runs/source_ros")
for rule in quantile fixed source_precision; do
  for m in st st_bsal stal3d; do
    if [[ $rule == quantile ]]; then
      runs+=(--run "${m}_${rule}=$demo/runs/$m")
      continue
    fi
    dir="$out/${m}_${rule}"
    runs+=(--run "${m}_${rule}=$dir")
    [[ -f $dir/report.json ]] && { echo "== ${m}_${rule}: finished earlier"; continue; }
    resume=()
    [[ -f $dir/ckpt/latest.txt ]] && resume=(--resume)
    echo "== ${m}_${rule}"
    "$bin" --threads "${STAL3D_NUM_THREADS:-0}" train --config "configs/experiments/$m.json" --output "$dir" \
      --no-progress "${common[@]}" --set "adapt.pseudo_label.threshold_rule=$rule" --set "name=${m}_${rule}" \
      "${resume[@]}" > "$dir.log" 2>&1 || { tail -n 20 "$dir.log" >&2; exit 1; }
    grep -E "calibrated|eval final" "$dir.log" || true
  done
done
runs+=(--run "oracle=$demo/runs/oracle")
mkdir -p results
"$bin" compare --title "Pseudo-label threshold rules on the lite demo task (waymo_like -> kitti_like, 200 target val frames), AP_BEV / AP_3D (moderate, R40), one seed" \
  "${runs[@]}" --source-only source_only --oracle oracle --gap-class Car --out results/threshold_rules_lite
