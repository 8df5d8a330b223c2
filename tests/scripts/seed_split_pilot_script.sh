#!/usr/bin/env bash
# scripts/seed_split_pilot.sh on hand-made runs (no training): a grid of (seed, data_seed) runs of
# FRS k 0.20 from one start, whose reports and evaluation records give each run's final and curve
# (and, from one car's predictions through the build's `stal3d eval`, two runs' vertical fit),
# the two arms' mean +- sd and range, the benchmark's spread and the repeated pair, all by hand.
# Then training with a stand-in binary (the seeds, the start and the records), and the refusals.
# Usage: seed_split_pilot_script.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -euo pipefail
src=$1 build=$2 work=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
bench=$work/bench pilot=$work/pilot data=$work/data
export STAL3D_PAPER_OUT=$bench STAL3D_PAPER_DATA=$data STAL3D_PAPER_ARCHIVE=$work/archive
export STAL3D_PILOT_OUT=$pilot STAL3D_PILOT_RESULTS=$work/results STAL3D_BUILD_DIR=$build
cd "$src"
t=$bench/waymo_to_kitti_rain
mkdir -p "$t/source_ros/seed0/ckpt"
: > "$t/source_ros/seed0/ckpt/pretrain_final.pt"

# A finished Stage-II run: its report (Car AP_BEV / AP_3D, seconds) and one evaluation record per
# AP_3D given after the third argument, at epochs 2, 4, ...
write_run() {  # folder bev 3d seconds [curve ...]
  local dir=$1 bev=$2 d3=$3 s=$4 e=2
  shift 4
  mkdir -p "$dir"
  printf '{"final": {"name": "final", "ap": {"Car": {"bev": %s, "3d": %s}, "mean": {"bev": %s, "3d": %s}}}, "compute": {"total_s": %s}}\n' \
    "$bev" "$d3" "$bev" "$d3" "$s" > "$dir/report.json"
  : > "$dir/metrics.jsonl"
  echo '{"kind": "eval", "stage": "pretrain", "epoch": 12, "ap/Car_3d_moderate_r40": 99}' >> "$dir/metrics.jsonl"
  for a in "$@"; do
    echo "{\"kind\": \"eval\", \"stage\": \"adapt\", \"epoch\": $e, \"ap/Car_3d_moderate_r40\": $a}" >> "$dir/metrics.jsonl"
    e=$((e + 2))
  done
}
# One real car (camera y points down: the centre height is -y), and a run's final prediction of it at
# camera y (the footprint exact).
mkdir -p "$data/sim_kitti_rain/ImageSets" "$data/sim_kitti_rain/training/label_2"
echo 000000 > "$data/sim_kitti_rain/ImageSets/val.txt"
car="0.00 0 -1.57 600.00 170.00 700.00 250.00 1.50 1.60 4.00 0.00"
echo "Car $car 1.60 15.00 0.00" > "$data/sim_kitti_rain/training/label_2/000000.txt"
predict() {  # folder y
  mkdir -p "$1/eval/final/data"
  echo "Car $car $2 15.00 0.00 0.9" > "$1/eval/final/data/000000.txt"
}
write_run "$t/frs_k020/seed0" 50 30 1500 20 30
write_run "$t/frs_k020/seed1" 52 24 1500
write_run "$t/frs_k020/seed2" 51 36 1500
p=$pilot/frs_k020/start0/frs_k020
write_run "$p/seed0_data0" 50 30 1200 10 20.5
write_run "$p/seed0_data1" 53 34 1260
write_run "$p/seed0_data2" 49 26 1320
write_run "$p/seed1_data0" 50 31 1200
write_run "$p/seed2_data0" 50 29 1200
predict "$p/seed0_data0" 1.90   # 0.3 m too low: 3-D IoU 1.2 / 1.8, a vertical miss
predict "$p/seed0_data1" 1.45   # 0.15 m too high: 1.35 / 1.65 = 0.818, no miss

scripts/seed_split_pilot.sh --pairs 0:0,0:1,0:2,1:0,2:0,3:0 --report-only > "$work/log" 2>&1 ||
  { cat "$work/log"; fail "seed_split_pilot.sh --report-only"; }
j=$work/results/seed_split_pilot_frs_k020.json
md=$work/results/seed_split_pilot_frs_k020.md
[[ -f $j && -f $md ]] || fail "no report: $(cat "$work/log")"
python3 - "$j" <<'PY' || fail "summary"
import json, math, sys
r = json.load(open(sys.argv[1]))
def near(a, b, what):
    if a is None or abs(a - b) > 1e-9:
        sys.exit(f"{what}: {a}, expected {b}")
arms = r["arms"]
d = arms["data streams vary (seed fixed)"]
w = arms["weights' draws vary (data seed fixed)"]
b = arms["benchmark: all varied (start, weights, data), seeds 0-2"]
near(d["mean"], 30.0, "data arm mean")      # 30, 34, 26
near(d["sd"], 4.0, "data arm sd")
near(d["range"], 8.0, "data arm range")
assert d["n"] == 3, d
near(w["mean"], 30.0, "weights arm mean")   # 30, 31, 29 (3:0 not run)
near(w["sd"], 1.0, "weights arm sd")
assert w["n"] == 3, w
near(b["mean"], 30.0, "benchmark mean")     # 30, 24, 36
near(b["sd"], 6.0, "benchmark sd")
runs = {(x["seed"], x["data_seed"]): x for x in r["runs"]}
assert runs[(3, 0)] == {"seed": 3, "data_seed": 0, "missing": True}, runs[(3, 0)]
assert runs[(0, 0)]["curve_3d"] == [[2, 10], [4, 20.5]], runs[(0, 0)]["curve_3d"]  # Stage I's evaluation left out
near(runs[(0, 2)]["minutes"], 22.0, "minutes")
assert r["start"] == {"row": "source_ros", "seed": 0}, r["start"]
PY
grep -q "^| 0 | 0 | 50.00 | 30.00 | 10.0, 20.5 | 100.0 % (1 of 1) | -0.300 / 0.300 | 20.0 |$" "$md" ||
  fail "the run row: $(grep '^| 0 | 0 ' "$md")"
grep -q "^| 0 | 1 | 53.00 | 34.00 |  | 0.0 % (0 of 1) | +0.150 / 0.150 | 21.0 |$" "$md" || fail "the second row: $(grep '^| 0 | 1 ' "$md")"
grep -q "^| 3 | 0 | not run |" "$md" || fail "a pair not run: $(grep '^| 3 | 0' "$md")"
grep -q "^| data streams vary (seed fixed) | 30.00 ± 4.00 (n=3) | 8.00 |$" "$md" || fail "the data arm: $(grep '^| data' "$md")"
grep -q "AP_3D 30.00 here, 30.00 there" "$md" || fail "the repeated pair: $(grep 'repeats' "$md")"
# The curves: the pilot's runs and the benchmark's seeds, by name.
[[ -f $work/results/seed_split_pilot_frs_k020.png ]] || fail "no curves picture"
grep -q "^Curves: \`$work/results/seed_split_pilot_frs_k020.png\`" "$md" || fail "the curves line: $(grep Curves "$md")"

# Training, with a stand-in for the frozen build binary that records its arguments and leaves what
# a finished run leaves.
mkdir -p "$pilot/frs_k020/start0/bin"
cat > "$pilot/frs_k020/start0/bin/stal3d" <<'SH'
#!/bin/sh
out="" prev=""
for a in "$@"; do [ "$prev" = "--output" ] && out=$a; prev=$a; done
printf '%s\n' "$@" > "$out/args.txt"
echo '{"kind": "eval"}' > "$out/metrics.jsonl"
echo '{"final": {"name": "final", "ap": {"Car": {"bev": 1, "3d": 2}}}, "compute": {"total_s": 60}}' > "$out/report.json"
SH
chmod +x "$pilot/frs_k020/start0/bin/stal3d"
echo "test build" > "$pilot/frs_k020/start0/bin/REVISION"
scripts/seed_split_pilot.sh --pairs 3:0,0:3 --jobs 1 > "$work/log" 2>&1 || { cat "$work/log"; fail "training"; }
for pair in "3 0" "0 3"; do
  read -r k d <<< "$pair"
  a=$p/seed${k}_data$d/args.txt
  [[ -f $a ]] || fail "pair $k:$d did not train: $(cat "$work/log")"
  last_of() { grep "^$1=" "$a" | tail -n 1; }
  [[ $(last_of seed) == "seed=$k" && $(last_of data_seed) == "data_seed=$d" ]] || fail "pair $k:$d's seeds: $(cat "$a")"
  [[ $(last_of adapt.init_checkpoint) == "adapt.init_checkpoint=$t/source_ros/seed0/ckpt/pretrain_final.pt" ]] ||
    fail "pair $k:$d's start: $(cat "$a")"
  grep -qx "configs/experiments/paper/table4/frs_k020.json" "$a" || fail "pair $k:$d's config: $(cat "$a")"
  rec=$work/results/seed_split_pilot/frs_k020/start0/frs_k020/seed${k}_data$d
  [[ -f $rec/report.json && -f $rec/metrics.jsonl.gz && $(cat "$rec/REVISION") == "test build" ]] || fail "pair $k:$d's record"
done
[[ ! -f $p/seed0_data0/args.txt ]] || fail "a finished run trained again"

# Refusals name what was wrong.
run() { scripts/seed_split_pilot.sh "$@" 2>&1; }
out=$(run --pairs 0-1 --report-only) && fail "bad pairs accepted"
grep -q "pairs must be seed:data_seed pairs" <<< "$out" || fail "bad pairs: $out"
out=$(run --row source_ros --report-only) && fail "a Stage-I row accepted"
grep -q "'source_ros' is a Stage-I row" <<< "$out" || fail "Stage-I row: $out"
out=$(run --row nope --report-only) && fail "an unknown row accepted"
grep -q "no config for row 'nope'" <<< "$out" || fail "unknown row: $out"
out=$(run --start-seed 5 --report-only) && fail "a missing start accepted"
grep -q "source_ros weights of seed 5" <<< "$out" || fail "missing start: $out"
echo "seed_split_pilot script: ok"
