#!/usr/bin/env bash
# scripts/diag/bank_rounds.py on hand-made round records: the fresh and bank true positives per
# round, the later rounds set against round 0 (counts and the median share, worked out by hand), a
# task folder walked with --under (a Stage-I run without rounds left out, an archived .gz read), and
# its refusals, each naming the file, line or field.
# Usage: bank_rounds_script.sh SOURCE_DIR WORK_DIR
set -euo pipefail
src=$1 work=$2
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
mkdir -p "$work"
tool="$src/scripts/diag/bank_rounds.py"

# One round record: round epoch fresh_tp fresh_pos bank_tp bank_pos replaced
round() {
  printf '{"kind":"round","epoch":%s,"round":%s,"details":{"round":%s,"matched":5,"replaced":%s,"added":3,"removed":1,' \
    "$2" "$1" "$1" "$7"
  printf '"fresh_quality":{"Car":{"tp":%s,"positive":%s,"precision":%s,"recall":0.5}},' "$3" "$4" "$(python3 -c "print($3/$4)")"
  printf '"quality":{"Car":{"tp":%s,"positive":%s,"precision":%s,"recall":0.5}}}}\n' "$5" "$6" "$(python3 -c "print($5/$6)")"
}
task=$work/task
mkdir -p "$task/st/seed0" "$task/st/seed2" "$task/st/seed10" "$task/source_ros/seed0"
# Run st/seed0: round 0 has 10 true positives, round 1's fresh labels 12 (above), round 2's 8.
{ echo '{"kind":"step","step":1}'; round 0 0 10 20 10 20 0; round 1 2 12 24 12 30 4; round 2 4 8 16 12 33 2; } > "$task/st/seed0/metrics.jsonl"
# Run st/seed10, archived (gzip): round 0 20, round 1 15, round 2 20 again (level, not above).
{ round 0 0 20 40 20 40 0; round 1 2 15 30 20 45 1; round 2 4 20 40 20 50 3; } | gzip > "$task/st/seed10/metrics.jsonl.gz"
# Run st/seed2: round 0 10, round 1 5.
{ round 0 0 10 20 10 20 0; round 1 2 5 20 10 25 0; } > "$task/st/seed2/metrics.jsonl"
# Each run's final Car AP_3D (report.json) and its start's (init_report.json).
report() { printf '{"final": {"ap": {"Car": {"3d": %s, "bev": 50}}}}\n' "$2" > "$1"; }
report "$task/st/seed0/report.json" 30; report "$task/st/seed0/init_report.json" 25
report "$task/st/seed2/report.json" 10; report "$task/st/seed2/init_report.json" 25
report "$task/st/seed10/report.json" 40; report "$task/st/seed10/init_report.json" 30
# A Stage-I run: evaluation records only.
echo '{"kind":"eval","epoch":12}' > "$task/source_ros/seed0/metrics.jsonl"

python3 "$tool" --under bench="$task" --md "$work/out.md" --json "$work/out.json"
python3 - "$work/out.json" <<'PY' || fail "JSON figures"
import json, sys
r = json.load(open(sys.argv[1]))
assert list(r["runs"]) == ["bench/st/seed0", "bench/st/seed2", "bench/st/seed10"], list(r["runs"])  # by seed, no Stage I
a, b = r["runs"]["bench/st/seed0"]["summary"], r["runs"]["bench/st/seed10"]["summary"]
assert a["round0_tp"] == 10 and a["later_fresh_tp"] == [12, 8] and a["later_rounds_above_round0"] == 1, a
assert abs(a["later_fresh_tp_mean_share"] - 1.0) < 1e-9 and a["last_bank_tp"] == 12 and a["last_bank_positive"] == 33, a
assert abs(a["last_fresh_tp_share"] - 0.8) < 1e-9 and a["final_ap3d"] == 30 and a["start_ap3d"] == 25, a
assert b["round0_tp"] == 20 and b["later_fresh_tp"] == [15, 20] and b["later_rounds_above_round0"] == 0, b
o = r["overall"]
# shares 1.2, 0.8 (seed 0), 0.5 (seed 2), 0.75, 1.0 (seed 10): median 0.8
assert o["runs"] == 3 and o["runs_with_a_later_round_above_round0"] == 1, o
assert o["later_rounds"] == 5 and o["later_rounds_above_round0"] == 1, o
assert abs(o["later_fresh_tp_share_of_round0_median"] - 0.8) < 1e-9, o
# last shares 0.8, 0.5, 1.0 against finals 30, 10, 40: r = 7.6667 / sqrt(0.12667 * 466.67) = 0.9972;
# against the gains 5, -15, 10: r = 6.5 / sqrt(0.12667 * 350) = 0.9762; two runs end above their start
assert abs(o["pearson_last_share_final_ap3d"] - 0.9972) < 1e-3, o
assert abs(o["pearson_last_share_gain_over_start"] - 0.9762) < 1e-3 and o["runs_above_start"] == 2, o
assert r["runs"]["bench/st/seed0"]["rounds"][1]["merge"]["replaced"] == 4
g = r["rows"]["bench/st"]
assert list(r["rows"]) == ["bench/st"] and g["runs"] == 3 and g["later_rounds"] == 5, r["rows"]
assert abs(g["later_share_median"] - 0.8) < 1e-9 and abs(g["last_share_mean"] - 2.3 / 3) < 1e-9, g
assert abs(g["final_ap3d_mean"] - 80 / 3) < 1e-9, g
PY
grep -qF "| 1 | 2 | 12 / 24 | 0.500 | 12 / 30 | 0.400 | 0.500 | 5 | 4 | 3 | 1 |" "$work/out.md" || fail "round table row"
grep -qF "| bench/st/seed0 | 10 | 12, 8 | 1 of 2 | 0.80 | 12 / 33 (0.364) | 25.00 | 30.00 |" "$work/out.md" || fail "summary row"
grep -qF "Pearson r 1.00 over 3 runs" "$work/out.md" || fail "correlation with the final"
grep -qF "r 0.98 over 3 runs, of which 2 end above their start" "$work/out.md" || fail "correlation with the gain"
grep -qF "1 of 3; later rounds above round 0: 1 of 5;" "$work/out.md" || fail "overall line"
grep -qF "median 80 %" "$work/out.md" || fail "median share"
# By row: the three runs of bench/st; last shares 0.8, 0.5 and 1.0 (mean 77 %), finals 30, 10, 40.
grep -qF "| bench/st | 3 | 1 of 5 | 80 % | 77 % | 26.67 |" "$work/out.md" || fail "by-row line"
[[ ! -e $work/out.md.tmp && ! -e $work/out.json.tmp ]] || fail "temporary files left"
# A named run, on stdout.
python3 "$tool" one="$task/st/seed10" | grep -qF "| one | 20 | 15, 20 | 0 of 2 | 1.00 | 20 / 50 (0.400) | 30.00 | 40.00 |" ||
  fail "NAME=RUN_DIR on stdout"

refused() {  # expected-message args...
  local want=$1 err
  shift
  if err=$(python3 "$tool" "$@" 2>&1 >/dev/null); then fail "accepted: $*"; fi
  [[ $err == *"$want"* ]] || fail "for '$*' expected '$want', got: $err"
}
refused "no metrics.jsonl" x="$work/nowhere"
refused "no pseudo-label round recorded" x="$task/source_ros/seed0"
refused "is not a folder" --under "$work/nowhere"
refused "no <row>/seed<k> run with pseudo-label rounds" --under "$task/source_ros"
refused "expected NAME=RUN_DIR" "$task/st/seed0"
refused "no run given" --class Car
mkdir -p "$work/bad"
{ round 0 0 10 20 10 20 0; echo '{"kind":"round", oops'; } > "$work/bad/metrics.jsonl"
refused "bad/metrics.jsonl:2: not a JSON record" x="$work/bad"
round 0 0 10 20 10 20 0 > "$work/bad/metrics.jsonl"
refused "without 'Pedestrian'" --class Pedestrian x="$work/bad"
# A run without reports shows no AP; one whose report lacks the class is refused, naming the field.
python3 "$tool" x="$work/bad" | grep -qF "| x | 10 | - | 0 of 0 | - | 10 / 20 (0.500) | - | - |" || fail "a run without reports"
echo '{"final": {"ap": {"Pedestrian": {"3d": 1}}}}' > "$work/bad/report.json"
refused "bad/report.json: expected final.ap.Car.3d" x="$work/bad"
echo "bank_rounds: OK"
