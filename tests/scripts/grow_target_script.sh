#!/usr/bin/env bash
# scripts/grow_target.sh with the real simulator: a 10-frame rain target grown to 16 frames keeps its
# frames and its val split, its train split gains the new train frames, and the simulator's own split
# of all 16 is kept as val_all; a rerun changes nothing; a folder whose frames the simulator does not
# repeat, and bad arguments, are refused with the reason.
# Usage: grow_target_script.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -euo pipefail
src=$1 build=$2 work=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work" && mkdir -p "$work"
bin=$build/stal3d/stal3d
cd "$src"
from=$work/small
"$bin" --threads 2 simulate --domain configs/domains/kitti_like.json --frames 10 --seed 5 --rain-random --out "$from" \
  --no-progress > /dev/null
cp -r "$from" "$work/small_before"

scripts/grow_target.sh --frames 16 --from "$from" --bin "$bin" > "$work/log" 2>&1 || { cat "$work/log"; fail "growing"; }
big=${from}_t16
[[ -d $big ]] || fail "no $big: $(cat "$work/log")"
diff -r "$from" "$work/small_before" > /dev/null || fail "the source folder was changed"
cmp -s "$big/ImageSets/val.txt" "$from/ImageSets/val.txt" || fail "val is not the source's val"
python3 - "$from" "$big" <<'PY' || fail "the splits"
import sys
def ids(root, name):
    return [l.strip() for l in open(f"{root}/ImageSets/{name}.txt") if l.strip()]
small, big = sys.argv[1:]
train, val, val_all = ids(big, "train"), ids(big, "val"), ids(big, "val_all")
assert set(ids(small, "train")) <= set(train), "the source's train frames are not all in train"
assert set(val) <= set(val_all), "val_all lacks a val frame"
assert not set(train) & set(val_all), "a frame in train and in val_all"
assert sorted(train + val_all) == [f"{i:06d}" for i in range(16)], (train, val_all)
assert len(train) > len(ids(small, "train")), "no new train frame"
PY
grep -q "grow_target: $big: $(grep -c . "$big/ImageSets/train.txt") train frames ($from: $(grep -c . "$from/ImageSets/train.txt"))" "$work/log" ||
  fail "the summary line: $(cat "$work/log")"

# A rerun simulates nothing and leaves the splits as they were.
cp -r "$big/ImageSets" "$work/sets_before"
scripts/grow_target.sh --frames 16 --from "$from" --bin "$bin" > "$work/log" 2>&1 || { cat "$work/log"; fail "the rerun"; }
diff -r "$big/ImageSets" "$work/sets_before" > /dev/null || fail "the rerun changed the splits"

# Frames the simulator does not repeat: refused, naming the file.
printf 'x' >> "$from/training/label_2/000003.txt"
out=$(scripts/grow_target.sh --frames 16 --from "$from" --bin "$bin" 2>&1) && fail "a changed source frame accepted"
grep -q "training/label_2/000003.txt differs from $from's" <<< "$out" || fail "the changed frame: $out"
cp "$work/small_before/training/label_2/000003.txt" "$from/training/label_2/"

out=$(scripts/grow_target.sh --frames 8 --from "$from" --bin "$bin" 2>&1) && fail "fewer frames accepted"
grep -q "already has 10 frames" <<< "$out" || fail "fewer frames: $out"
out=$(scripts/grow_target.sh --frames many --from "$from" --bin "$bin" 2>&1) && fail "a non-number accepted"
grep -q "must be a whole number, got 'many'" <<< "$out" || fail "non-number: $out"
out=$(scripts/grow_target.sh --frames 16 --from "$work" --bin "$bin" 2>&1) && fail "a folder without sim_meta.json accepted"
grep -q "is not a simulated folder" <<< "$out" || fail "not simulated: $out"
echo "grow_target script: ok"
