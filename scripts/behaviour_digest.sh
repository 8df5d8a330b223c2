#!/usr/bin/env bash
# Digests of four short deterministic runs (STAL3D, ST3D++ with DSNorm, RG_AL, ST) on tiny simulated
# data with one thread: one line per experiment, a hash of its step, round and evaluation records
# with the times left out. Run it before and after a refactoring that must not change behaviour; the
# lines must be equal (they depend on the CPU's arithmetic, so compare on one machine).
# Usage: scripts/behaviour_digest.sh [BINARY] [WORK_DIR]   (default build/stal3d/stal3d, /tmp/stal3d_digest)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-build/stal3d/stal3d}"
work="${2:-/tmp/stal3d_digest}"
repo="$PWD"
mkdir -p "$work/runs"
for d in waymo_like:11 kitti_like:12; do
  name="${d%%:*}"
  [ -d "$work/data/$name" ] || "$bin" simulate --domain "configs/domains/$name.json" --frames 12 --seed "${d##*:}" \
    --out "$work/data/$name" --threads 1 --no-progress
done
sets=(model="$repo/configs/models/second_iou_lite.json" source.dataset="$repo/configs/datasets/waymo_like.json"
  target.dataset="$repo/configs/datasets/kitti_like.json" source.set.root="$work/data/waymo_like"
  target.set.root="$work/data/kitti_like" source.max_train_frames=8 target.max_train_frames=8
  target.max_val_frames=4 log_every=1000 pretrain.epochs=1 pretrain.batch_size=2 pretrain.accumulate_steps=1
  adapt.epochs=2 adapt.batch_size=2 adapt.accumulate_steps=1 adapt.pseudo_label.interval=1
  adapt.pseudo_label.threshold_rule=fixed "adapt.pseudo_label.pos_thresh=[0.1]" "adapt.pseudo_label.neg_thresh=[0.05]")
args=()
for s in "${sets[@]}"; do args+=(--set "$s"); done
for e in stal3d st3d_pp paper/rg_al st; do
  out="$work/runs/${e//\//_}"
  rm -rf "$out"
  STAL3D_NUM_THREADS=1 "$bin" train --config "configs/experiments/$e.json" "${args[@]}" --output "$out" --no-progress \
    > "$out.log" 2>&1 || { echo "$e FAILED (see $out.log)"; continue; }
  python3 - "$e" "$out/metrics.jsonl" <<'PY'
import hashlib, json, sys
h = hashlib.md5()
for line in open(sys.argv[2]):
    r = json.loads(line)
    if r.get("kind") not in ("step", "round", "eval"):
        continue
    r = {k: v for k, v in r.items() if not k.startswith("time/") and k not in ("wall_time", "mem/rss_mb")}
    for k in ("time", "file"):
        r.get("details", {}).pop(k, None)
    h.update(json.dumps(r, sort_keys=True).encode())
print(sys.argv[1], h.hexdigest()[:12])
PY
done
