#!/usr/bin/env bash
# A larger copy of a simulated target that keeps its val split (issue 18: would more target frames make
# the benchmark's Stage-II runs stabler?). Simulates FRAMES frames with the settings FROM was simulated
# with (its sim_meta.json: domain preset, seed, rain, fog) into OUT. The simulator draws each frame from
# its own index, so OUT's first frames are FROM's frames; this is checked byte for byte, and a mismatch
# (another build of the simulator, or a changed preset) is refused. OUT's train split is every frame the
# simulator puts in train; its val split is FROM's val split, so a run on OUT is judged on the very
# frames the benchmark's runs are. The simulator's own val split of OUT (FROM's and the new frames'
# val frames) is kept as ImageSets/val_all.txt. Idempotent: frames on disk are kept.
#
#   scripts/grow_target.sh --frames N [--from data/paper/sim_kitti_rain] [--out DIR] [--bin BIN]
#
# OUT defaults to FROM_t<N>; BIN to the benchmark's frozen binary (output/paper/bin/stal3d), which
# simulated FROM.
set -euo pipefail
cd "$(dirname "$0")/.."

frames="" from=data/paper/sim_kitti_rain out="" bin="${STAL3D_PAPER_OUT:-output/paper}/bin/stal3d"
while (($#)); do
  case "$1" in
    --frames) frames="$2"; shift ;;
    --from) from="$2"; shift ;;
    --out) out="$2"; shift ;;
    --bin) bin="$2"; shift ;;
    *) echo "usage: scripts/grow_target.sh --frames N [--from DIR] [--out DIR] [--bin BIN]" >&2; exit 2 ;;
  esac
  shift
done
[[ $frames =~ ^[0-9]+$ ]] || { echo "grow_target: --frames must be a whole number, got '$frames'" >&2; exit 2; }
out=${out:-${from%/}_t$frames}
meta=$from/sim_meta.json
[[ -f $meta && -f $from/ImageSets/train.txt && -f $from/ImageSets/val.txt ]] ||
  { echo "grow_target: $from is not a simulated folder (needs sim_meta.json and ImageSets/{train,val}.txt)" >&2; exit 2; }
[[ -x $bin ]] || { echo "grow_target: $bin missing: the binary that simulated $from" >&2; exit 1; }
have=$(cat "$from/ImageSets/train.txt" "$from/ImageSets/val.txt" | grep -c .)
((frames > have)) || { echo "grow_target: --frames $frames: $from already has $have frames" >&2; exit 2; }

# The simulator's arguments from FROM's metadata.
mapfile -t sim_args < <(python3 - "$meta" <<'PY'
import json, sys
path = sys.argv[1]
m = json.load(open(path))
for key in ("domain", "seed", "rain", "fog_visibility"):
    if key not in m:
        sys.exit(f"grow_target: {path}: no '{key}'")
print("--domain"); print(f"configs/domains/{m['domain']}.json")
print("--seed"); print(m["seed"])
if m["rain"] == "random":
    print("--rain-random")
elif float(m["rain"]) > 0:
    print("--rain-rate"); print(m["rain"])
if float(m["fog_visibility"]) > 0:
    print("--fog-visibility"); print(m["fog_visibility"])
PY
)
env -u LD_LIBRARY_PATH "$bin" --threads 2 simulate "${sim_args[@]}" --frames "$frames" --out "$out" --no-progress

# FROM's frames must be OUT's first frames, file for file.
for id in $(cat "$from/ImageSets/train.txt" "$from/ImageSets/val.txt"); do
  for f in velodyne/$id.bin label_2/$id.txt calib/$id.txt; do
    cmp -s "$from/training/$f" "$out/training/$f" ||
      { echo "grow_target: $out/training/$f differs from $from's: $bin does not simulate $from's frames" >&2; exit 1; }
  done
done
cp "$out/ImageSets/val.txt" "$out/ImageSets/val_all.txt"
cp "$from/ImageSets/val.txt" "$out/ImageSets/val.txt.tmp" && mv "$out/ImageSets/val.txt.tmp" "$out/ImageSets/val.txt"
echo "grow_target: $out: $(grep -c . "$out/ImageSets/train.txt") train frames ($from: $(grep -c . "$from/ImageSets/train.txt"))," \
     "val = $from's $(grep -c . "$out/ImageSets/val.txt") frames (all val frames: $(grep -c . "$out/ImageSets/val_all.txt"))"
