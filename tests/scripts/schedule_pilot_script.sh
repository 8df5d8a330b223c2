#!/usr/bin/env bash
# scripts/schedule_pilot.sh's summary on hand-made runs (no training): two seeds of ST in a
# 12-epoch "benchmark" and a 6-epoch "pilot", whose eval records give each final figure, the mean
# +- sd over the seeds, the paired differences and the late swing by hand; one pilot evaluation's
# predictions on disk give the centre height error through the build's `stal3d eval`. Also the
# refusals of bad arguments.
# Usage: schedule_pilot_script.sh SOURCE_DIR BUILD_DIR WORK_DIR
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

# metrics.jsonl of a run: "epoch:AP_3D" pairs, the last one the final evaluation (AP_BEV = AP_3D + 30).
write_run() {  # folder pairs...
  local dir=$1; shift
  mkdir -p "$dir"
  python3 - "$dir/metrics.jsonl" "$@" <<'PY'
import json, sys
pairs = [tuple(map(float, p.split(":"))) for p in sys.argv[2:]]
with open(sys.argv[1], "w") as f:
    f.write(json.dumps({"kind": "step", "step": 1, "epoch": 1, "loss/total": 1.0}) + "\n")
    for i, (e, ap) in enumerate(pairs):
        name = "final" if i == len(pairs) - 1 else f"adapt_epoch_{int(e)}"
        f.write(json.dumps({"kind": "eval", "stage": "adapt", "name": name, "epoch": int(e), "step": 10 * int(e),
                            "ap/Car_3d_moderate_r40": ap, "ap/Car_bev_moderate_r40": ap + 30}) + "\n")
PY
}
t=$bench/waymo_to_kitti_rain
write_run "$t/st/seed0" 2:10 4:14 6:12 8:16 10:20 12:18
write_run "$t/st/seed1" 2:20 4:18 6:22 8:26 10:24 12:30
mkdir -p "$t/source_ros/seed0"  # seed 0's start; seed 1 has none on disk
echo '{"final": {"ap": {"Car": {"bev": 50.5, "3d": 25.25}}}}' > "$t/source_ros/seed0/report.json"
write_run "$pilot/ep6/st/seed0" 2:15 4:21 6:24
write_run "$pilot/ep6/st/seed1" 2:25 4:33 6:28

# One real car, and the pilot's seed 0 predictions of it 0.3 m too high at epoch 2 and 0.1 m too
# low in the end (camera y points down); the footprint is exact.
echo 000000 > "$data/sim_kitti_rain/ImageSets/val.txt"
car="0.00 0 -1.57 600.00 170.00 700.00 250.00 1.50 1.60 4.00 0.00"
echo "Car $car 1.60 15.00 0.00" > "$data/sim_kitti_rain/training/label_2/000000.txt"
# Seed 0's epoch-4 predictions exact, seed 1's final ones 0.2 m too high.
for e in seed0/eval/adapt_epoch_2:1.30 seed0/eval/adapt_epoch_4:1.60 seed0/eval/final:1.70 seed1/eval/final:1.40; do
  mkdir -p "$pilot/ep6/st/${e%%:*}/data"
  echo "Car $car ${e##*:} 15.00 0.00 0.9" > "$pilot/ep6/st/${e%%:*}/data/000000.txt"
done

scripts/schedule_pilot.sh --rows st --epochs 6 --seed-list 0,1 --report-only > "$work/log" 2>&1 ||
  { cat "$work/log"; fail "schedule_pilot.sh --report-only"; }
j=$work/results/schedule_pilot_ep6.json
[[ -f $j && -f $work/results/schedule_pilot_ep6.md ]] || fail "no report: $(cat "$work/log")"
python3 - "$j" <<'PY' || fail "summary"
import json, math, sys
st = json.load(open(sys.argv[1]))["rows"]["st"]
def near(a, b, what):
    if abs(a - b) > 1e-9:
        sys.exit(f"{what}: {a}, expected {b}")
b, p = st["final"]["benchmark"], st["final"]["pilot"]
near(b["3d"]["mean"], 24.0, "benchmark mean")                 # (18 + 30) / 2
near(b["3d"]["sd"], math.sqrt(72.0), "benchmark sd")          # sample sd of 18, 30
near(b["bev"]["mean"], 54.0, "benchmark BEV mean")
near(p["3d"]["mean"], 26.0, "pilot mean")                     # (24 + 28) / 2
near(st["paired_final_3d"]["mean"], 2.0, "paired mean")       # +6 and -2
assert st["paired_final_3d"]["diffs"] == [6.0, -2.0], st["paired_final_3d"]["diffs"]
# Late swing: |changes| between evaluations from two thirds of the schedule on. Benchmark seed 0:
# epochs 8, 10, 12: |20 - 16|, |18 - 20| -> 3; seed 1: |24 - 26|, |30 - 24| -> 4; mean 3.5.
near(st["seeds"]["0"]["benchmark"]["late_swing_3d"], 3.0, "seed 0 swing")
near(b["late_swing_3d"], 3.5, "benchmark swing")
near(p["late_swing_3d"], 4.0, "pilot swing")                  # epochs 4, 6: |24 - 21| = 3, |28 - 33| = 5
ev = st["seeds"]["0"]["pilot"]["evals"]
near(ev[0]["abs_dz"], 0.3, "centre height at epoch 2")
near(ev[-1]["abs_dz"], 0.1, "centre height at the end")
near(ev[1]["abs_dz"], 0.0, "centre height at epoch 4")
assert st["seeds"]["1"]["pilot"]["evals"][0]["abs_dz"] is None, "an evaluation without predictions has no error"
# All four (|dz|, AP_3D): (0.3, 15), (0.0, 21), (0.1, 24), (0.2, 28): Sxy = -0.7, Sxx = 0.05, Syy = 90,
# r = -0.7 / sqrt(4.5) = -0.32998. Within runs only seed 0's pilot has three: (0.3, 15), (0.0, 21),
# (0.1, 24) about (2/15, 20): Sxy = -1.1, Sxx = 42 / 900, Syy = 42, r = -1.1 / 1.4 = -0.78571.
c = json.load(open(sys.argv[1]))["centre_height_vs_ap"]
assert c["n"] == 4 and c["n_within_runs"] == 3, c
if abs(c["r_3d"] + 0.32998) > 1e-4 or abs(c["r_3d_within_runs"] + 0.78571) > 1e-4:
    sys.exit(f"correlations {c}")
near(c["r_bev"], c["r_3d"], "r_bev (AP_BEV = AP_3D + 30)")
# Vertical misses: the exact footprint 0.3 m off misses 3-D IoU 0.7 (1.2 / 1.8), 0.1 m off does not
# (1.4 / 1.6): seed 0's shares 1, 0, 0 against AP_3D 15, 21, 24: Sxy = -5, Sxx = 2/3, Syy = 42,
# r = -5 / sqrt(28) = -0.94491.
assert [e["vertical_miss_share"] for e in ev] == [1.0, 0.0, 0.0], [e["vertical_miss_share"] for e in ev]
if abs(c["vertical_miss_share_r_3d_within_runs"] + 0.94491) > 1e-4:
    sys.exit(f"vertical miss correlation {c}")
PY
grep -q "| 0 | pilot (6 ep) | 2: 15.0 4: 21.0 6: 24.0 | 54.00 / 24.00 | 3.00 | 0.300 -> 0.100 | 100% -> 0% |" \
  "$work/results/schedule_pilot_ep6.md" || fail "the trajectory row: $(grep '| 0 | pilot' "$work/results/schedule_pilot_ep6.md")"

grep -q "^Start (Source w/ ROS, the weights both schedules begin from), AP_BEV / AP_3D: seed 0 50.50 / 25.25\.$" \
  "$work/results/schedule_pilot_ep6.md" || fail "the start line: $(grep '^Start' "$work/results/schedule_pilot_ep6.md")"

# Refusals name what was wrong.
out=$(scripts/schedule_pilot.sh --epochs 0 --report-only 2>&1) && fail "--epochs 0 accepted"
grep -q "epochs must be a positive integer, got '0'" <<< "$out" || fail "--epochs 0: $out"
out=$(scripts/schedule_pilot.sh --rows nope --report-only 2>&1) && fail "an unknown row accepted"
grep -q "no config for row 'nope'" <<< "$out" || fail "unknown row: $out"
rm "$bench/bin/stal3d"
out=$(scripts/schedule_pilot.sh --report-only 2>&1) && fail "ran without the benchmark's binary"
grep -q "the benchmark's binary" <<< "$out" || fail "no binary: $out"
echo "schedule_pilot script: ok"
