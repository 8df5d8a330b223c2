#!/usr/bin/env bash
# scripts/variant_pilot.sh's summary on hand-made runs (no training): two seeds of Source w/ ROS in
# the "benchmark" and in a variant (another model), whose reports give the finals, the mean +- sd over
# the seeds, the paired differences and the minutes by hand; each final model's predictions of one
# car on disk give its vertical fit through the build's `stal3d eval`. Also the refusals of bad
# arguments.
# Usage: variant_pilot_script.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -euo pipefail
src=$1 build=$2 work=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
bench=$work/bench pilot=$work/pilot data=$work/data
mkdir -p "$bench/bin" "$data/sim_kitti_rain/ImageSets" "$data/sim_kitti_rain/training/label_2"
printf '#!/bin/sh\nexit 1\n' > "$bench/bin/stal3d" && chmod +x "$bench/bin/stal3d"  # --report-only trains nothing
export STAL3D_PAPER_OUT=$bench STAL3D_PAPER_DATA=$data STAL3D_PAPER_ARCHIVE=$work/archive
export STAL3D_PILOT_OUT=$pilot STAL3D_PILOT_RESULTS=$work/results STAL3D_BUILD_DIR=$build
cd "$src"
variant=(--variant z01 --set model=configs/models/second_iou_bench_z01.json)

# One real car (camera y points down: the centre height is -y).
echo 000000 > "$data/sim_kitti_rain/ImageSets/val.txt"
car="0.00 0 -1.57 600.00 170.00 700.00 250.00 1.50 1.60 4.00 0.00"
echo "Car $car 1.60 15.00 0.00" > "$data/sim_kitti_rain/training/label_2/000000.txt"

# A Stage-I run: its report (Car AP_BEV / AP_3D, total seconds) and its final predictions of the car
# at camera y (the footprint exact).
write_run() {  # folder bev 3d seconds y
  mkdir -p "$1/eval/pretrain_final/data"
  printf '{"final": {"name": "pretrain_final", "ap": {"Car": {"bev": %s, "3d": %s}}}, "compute": {"total_s": %s}}\n' \
    "$2" "$3" "$4" > "$1/report.json"
  echo "Car $car $5 15.00 0.00 0.9" > "$1/eval/pretrain_final/data/000000.txt"
}
t=$bench/waymo_to_kitti_rain
write_run "$t/source_ros/seed0" 50 30 600 1.90   # 0.3 m too low: 3-D IoU 1.2 / 1.8, a vertical miss
write_run "$t/source_ros/seed1" 54 36 720 1.60   # exact
p=$pilot/z01
write_run "$p/source_ros/seed0" 52 33 660 1.70   # 0.1 m too low: 1.4 / 1.6 = 0.875, no miss
write_run "$p/source_ros/seed1" 56 35 780 1.45   # 0.15 m too high: 1.35 / 1.65 = 0.818, no miss
echo model=configs/models/second_iou_bench_z01.json > "$p/overrides.txt"

scripts/variant_pilot.sh "${variant[@]}" --rows source_ros --seed-list 0,1 --report-only > "$work/log" 2>&1 ||
  { cat "$work/log"; fail "variant_pilot.sh --report-only"; }
j=$work/results/variant_pilot_z01.json
md=$work/results/variant_pilot_z01.md
[[ -f $j && -f $md ]] || fail "no report: $(cat "$work/log")"
python3 - "$j" <<'PY' || fail "summary"
import json, math, sys
row = json.load(open(sys.argv[1]))["rows"]["source_ros"]
def near(a, b, what):
    if a is None or abs(a - b) > 1e-6:
        sys.exit(f"{what}: {a}, expected {b}")
b, p = row["summary"]["benchmark"], row["summary"]["variant"]
near(b["3d"]["mean"], 33.0, "benchmark AP_3D mean")          # (30 + 36) / 2
near(b["3d"]["sd"], math.sqrt(18.0), "benchmark AP_3D sd")    # sample sd of 30, 36
near(p["3d"]["mean"], 34.0, "pilot AP_3D mean")
near(p["3d"]["sd"], math.sqrt(2.0), "pilot AP_3D sd")
near(p["bev"]["mean"], 54.0, "pilot AP_BEV mean")
near(b["minutes"]["mean"], 11.0, "benchmark minutes")         # (600 + 720) / 2 s
assert row["paired"]["3d"]["diffs"] == [3.0, -1.0], row["paired"]["3d"]
near(b["vertical_miss_share"]["mean"], 0.5, "benchmark vertical misses")  # 1 of 1, 0 of 1
near(p["vertical_miss_share"]["mean"], 0.0, "pilot vertical misses")
assert row["paired"]["vertical_miss_share"]["diffs"] == [-1.0, 0.0], row["paired"]["vertical_miss_share"]
s = row["seeds"]
near(s["0"]["benchmark"]["abs_dz"], 0.3, "benchmark seed 0 centre height")
near(s["1"]["variant"]["abs_dz"], 0.15, "pilot seed 1 centre height")
assert s["0"]["benchmark"]["footprint_07"] == 1 and s["0"]["benchmark"]["vertical_miss"] == 1, s["0"]["benchmark"]
PY
grep -q "^| 0 | benchmark | 50.00 | 30.00 | 100.0 % (1 of 1) | 0.300 | - | 10.0 |$" "$md" ||
  fail "the seed row: $(grep '^| 0 | benchmark' "$md")"
grep -q "^Paired AP_3D, variant - benchmark: +3.00, -1.00 (mean +1.00).$" "$md" || fail "the paired line: $(grep '^Paired' "$md")"

# A seed the pilot has not run is shown as such, and stays out of the pairs.
scripts/variant_pilot.sh "${variant[@]}" --rows source_ros --seed-list 0,1,2 --report-only > "$work/log" 2>&1 ||
  { cat "$work/log"; fail "a seed not run"; }
grep -q "^| 2 | variant | not run |" "$md" || fail "seed 2 not shown as not run"
python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["rows"]["source_ros"]; assert r["paired"]["3d"]["n"] == 2, r["paired"]' "$j" ||
  fail "seed 2 paired"

grep -q 'with the overrides `model=configs/models/second_iou_bench_z01.json` and nothing else' "$md" ||
  fail "the overrides are not named in the report"
python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["overrides"] == ["model=configs/models/second_iou_bench_z01.json"]' "$j" ||
  fail "the overrides in the JSON"

# Training, with a stand-in for the frozen binary that records its arguments and leaves what a
# finished run leaves: the Stage-I rows run first, the oracle on the target's labelled split, and
# ST from the variant's own Source w/ ROS weights of its seed.
mv "$bench/bin/stal3d" "$bench/bin/stal3d.refuse"
cat > "$bench/bin/stal3d" <<'SH'
#!/bin/sh
out="" prev=""
for a in "$@"; do [ "$prev" = "--output" ] && out=$a; prev=$a; done
printf '%s\n' "$@" > "$out/args.txt"
mkdir -p "$out/ckpt"
: > "$out/ckpt/pretrain_final.pt"
echo '{"kind": "eval"}' > "$out/metrics.jsonl"
echo '{"final": {"name": "final", "ap": {"Car": {"bev": 1, "3d": 2}}}, "compute": {"total_s": 60}}' > "$out/report.json"
SH
chmod +x "$bench/bin/stal3d"
echo "test build" > "$bench/bin/REVISION"
scripts/variant_pilot.sh --variant v2 --set model=configs/models/second_iou_bench_z01.json --set pretrain.epochs=3 \
  --rows st,oracle,source_ros --seed-list 0 --jobs 1 > "$work/log" 2>&1 || { cat "$work/log"; fail "training"; }
v2=$pilot/v2
last_of() { grep "^$2=" "$v2/$1/seed0/args.txt" | tail -n 1; }  # the value the last --set gives
[[ $(last_of source_ros source.set.root) == "source.set.root=$data/sim_waymo" ]] || fail "source_ros's source: $(cat "$v2/source_ros/seed0/args.txt")"
[[ $(last_of oracle source.set.root) == "source.set.root=$data/sim_kitti_rain" ]] || fail "the oracle's source: $(cat "$v2/oracle/seed0/args.txt")"
[[ $(last_of oracle source.dataset) == "source.dataset=configs/datasets/kitti_like.json" ]] || fail "the oracle's dataset"
[[ $(last_of st adapt.init_checkpoint) == "adapt.init_checkpoint=$v2/source_ros/seed0/ckpt/pretrain_final.pt" ]] ||
  fail "ST's start: $(cat "$v2/st/seed0/args.txt")"
for r in source_ros oracle st; do
  [[ $(last_of $r model) == model=configs/models/second_iou_bench_z01.json && $(last_of $r pretrain.epochs) == pretrain.epochs=3 &&
     $(last_of $r seed) == seed=0 ]] || fail "$r's overrides: $(cat "$v2/$r/seed0/args.txt")"
  [[ -f $work/results/variant_pilot/v2/$r/seed0/report.json && -f $work/results/variant_pilot/v2/$r/seed0/metrics.jsonl.gz ]] ||
    fail "$r's record"
done
[[ $(cat "$work/results/variant_pilot/v2/overrides.txt") == $'model=configs/models/second_iou_bench_z01.json\npretrain.epochs=3' ]] ||
  fail "the recorded overrides: $(cat "$work/results/variant_pilot/v2/overrides.txt")"

# --start-from benchmark: a Stage-II row starts from the benchmark's Stage-I weights of its seed, with
# no Stage-I row of the variant's own; the choice is recorded, and a report reads it back.
mkdir -p "$t/source_ros/seed0/ckpt" && : > "$t/source_ros/seed0/ckpt/pretrain_final.pt"
scripts/variant_pilot.sh --variant v3 --set "target.set.root=$data/other" --start-from benchmark --rows st --seed-list 0,1 \
  --jobs 1 > "$work/log" 2>&1
v3=$pilot/v3
[[ $(grep '^adapt.init_checkpoint=' "$v3/st/seed0/args.txt" | tail -n 1) == "adapt.init_checkpoint=$t/source_ros/seed0/ckpt/pretrain_final.pt" ]] ||
  fail "ST's start from the benchmark: $(cat "$v3/st/seed0/args.txt")"
[[ $(grep '^target.set.root=' "$v3/st/seed0/args.txt" | tail -n 1) == "target.set.root=$data/other" ]] || fail "the variant's target"
[[ ! -d $v3/source_ros ]] || fail "a Stage-I row was trained for --start-from benchmark"
[[ ! -f $v3/st/seed1/report.json ]] || fail "seed 1 trained without its benchmark weights"
grep -q "st/seed1: FAILED" "$work/log" || fail "seed 1's failure is not reported: $(cat "$work/log")"
grep -q "$t/source_ros/seed1/ckpt/pretrain_final.pt missing" "$work/log" ||
  fail "the missing benchmark weights are not named: $(cat "$work/log")"
[[ $(cat "$work/results/variant_pilot/v3/start_from.txt") == benchmark ]] || fail "the recorded start"
out=$(scripts/variant_pilot.sh --variant v3 --set "target.set.root=$data/other" --start-from variant --rows source_ros,st \
      --seed-list 0 2>&1) && fail "a variant resumed with another start"
grep -q "was started with --start-from benchmark" <<< "$out" || fail "another start: $out"
mv "$bench/bin/stal3d.refuse" "$bench/bin/stal3d"

# A variant with a target of its own is judged on that target's val split: the car 0.3 m lower there
# makes the variant's prediction at camera y 1.90 exact, where the benchmark's labels would call it a
# vertical miss. The report names both folders and the start it read back.
mkdir -p "$data/other/ImageSets" "$data/other/training/label_2" "$pilot/v4"
cp "$data/sim_kitti_rain/ImageSets/val.txt" "$data/other/ImageSets/"
echo "Car $car 1.90 15.00 0.00" > "$data/other/training/label_2/000000.txt"
write_run "$pilot/v4/source_ros/seed0" 52 33 660 1.90
write_run "$t/source_ros/seed0" 50 30 600 1.90
# The last round's Car bank: the variant's from its own step records, the benchmark's from the
# archive's gzipped ones (its run folder keeps none).
round() { printf '{"kind": "round", "details": {"quality": {"Car": {"precision": %s, "recall": %s}}}}\n' "$1" "$2"; }
{ round 0.5 0.25; echo '{"kind": "step"}'; round 0.4 0.3; } > "$pilot/v4/source_ros/seed0/metrics.jsonl"
mkdir -p "$work/archive/waymo_to_kitti_rain/source_ros/seed0"
{ round 0.2 0.1; round 0.25 0.125; } | gzip > "$work/archive/waymo_to_kitti_rain/source_ros/seed0/metrics.jsonl.gz"
echo "target.set.root=$data/other" > "$pilot/v4/overrides.txt"
echo benchmark > "$pilot/v4/start_from.txt"
# A Stage-II row gets its curves, variant and benchmark seeds in one PNG; a Stage-I row none.
# (`stal3d compare` reads the mean AP beside the classes, as a real report holds it.)
with_mean() { python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); r["final"]["ap"]["mean"] = r["final"]["ap"]["Car"]; json.dump(r, open(sys.argv[1], "w"))' "$1/report.json"; }
ev() { printf '{"kind": "eval", "step": %s, "epoch": %s, "stage": "adapt", "ap/Car_3d_moderate_r40": %s}\n' "$@"; }
write_run "$pilot/v4/st/seed0" 50 31 600 1.90 && with_mean "$pilot/v4/st/seed0" && { ev 10 2 20; ev 20 4 31; } > "$pilot/v4/st/seed0/metrics.jsonl"
write_run "$t/st/seed0" 50 28 600 1.90 && with_mean "$t/st/seed0" && { ev 10 2 25; ev 20 4 28; } > "$t/st/seed0/metrics.jsonl"
scripts/variant_pilot.sh --variant v4 --rows source_ros,st --seed-list 0 --report-only > "$work/log" 2>&1 ||
  { cat "$work/log"; fail "the report of a variant with its own target"; }
python3 - "$work/results/variant_pilot_v4.json" "$data" <<'PY' || fail "the variant's own target"
import json, sys
r = json.load(open(sys.argv[1]))
s = r["rows"]["source_ros"]["seeds"]["0"]
assert s["variant"]["vertical_miss"] == 0 and s["variant"]["footprint_07"] == 1, s["variant"]
assert s["variant"]["abs_dz"] < 1e-6, s["variant"]
assert s["benchmark"]["vertical_miss"] == 1, s["benchmark"]   # the same prediction on the benchmark's own labels
assert r["start_from"] == "benchmark", r["start_from"]
assert (s["variant"]["bank_precision"], s["variant"]["bank_recall"]) == (0.4, 0.3), s["variant"]
assert (s["benchmark"]["bank_precision"], s["benchmark"]["bank_recall"]) == (0.25, 0.125), s["benchmark"]
assert r["rows"]["source_ros"]["paired"]["bank_precision"]["diffs"] == [0.4 - 0.25], r["rows"]["source_ros"]["paired"]
assert r["val"]["variant"] == {"root": sys.argv[2] + "/other", "frames": 1}, r["val"]
PY
grep -qF "the same frame ids in both (\`$data/sim_kitti_rain\`, \`$data/other\`)" "$work/results/variant_pilot_v4.md" ||
  fail "the val splits are not named: $(sed -n 3p "$work/results/variant_pilot_v4.md")"
grep -q "start from the benchmark's Stage-I weights of the same seed" "$work/results/variant_pilot_v4.md" || fail "the start is not named"
grep -q "^| 0 | variant | 52.00 | 33.00 | 0.0 % (0 of 1) | 0.000 | 0.400 / 0.300 | 11.0 |$" "$work/results/variant_pilot_v4.md" ||
  fail "the variant's row: $(grep '^| 0 | variant' "$work/results/variant_pilot_v4.md")"
grep -qF -- "--start-from benchmark\`" "$work/results/variant_pilot_v4.md" || fail "the command lacks --start-from"
[[ $(head -c 4 "$work/results/variant_pilot_v4_st.png" | od -An -tx1 | tr -d ' \n') == 89504e47 ]] || fail "no PNG of ST's curves"
[[ ! -e $work/results/variant_pilot_v4_source_ros.png ]] || fail "curves of a Stage-I row"
grep -qF 'variant_pilot_v4_st.png' "$work/results/variant_pilot_v4.md" || fail "the curves are not named in the report"

# Refusals name what was wrong.
run() { scripts/variant_pilot.sh "$@" 2>&1; }
out=$(run --set model=x --report-only) && fail "ran without --variant"
grep -q "variant must be a name" <<< "$out" || fail "no --variant: $out"
out=$(run --variant z01 --set model=x --start-from scratch --report-only) && fail "an unknown start accepted"
grep -q "start-from must be 'variant' or 'benchmark', got 'scratch'" <<< "$out" || fail "unknown start: $out"
out=$(run --variant z01 --set model --report-only) && fail "a --set without a value accepted"
grep -q "set 'model': expected key=value" <<< "$out" || fail "bad --set: $out"
out=$(run --variant z01 --set seed=4 --report-only) && fail "a seed override accepted"
grep -q "sets the seed and the start itself" <<< "$out" || fail "seed override: $out"
out=$(run --variant z01 --rows source_ros --seed-list 0) && fail "a variant without overrides trained"
grep -q "no --set given" <<< "$out" || fail "no overrides: $out"
out=$(run --variant z01 --set pretrain.epochs=24 --rows source_ros --seed-list 0) && fail "a variant resumed with other overrides"
grep -q "was started with other overrides (model=configs/models/second_iou_bench_z01.json): give the variant another name" <<< "$out" ||
  fail "other overrides: $out"
out=$(run "${variant[@]}" --rows nope --report-only) && fail "an unknown row accepted"
grep -q "no config for row 'nope'" <<< "$out" || fail "unknown row: $out"
out=$(run "${variant[@]}" --rows st --report-only) && fail "ST without its start accepted"
grep -q "row 'st' starts from the pilot's own 'source_ros' weights" <<< "$out" || fail "ST without its start: $out"
rm "$bench/bin/stal3d"
out=$(run "${variant[@]}" --report-only) && fail "ran without the benchmark's binary"
grep -q "the benchmark's binary" <<< "$out" || fail "no binary: $out"
echo "variant_pilot script: ok"
