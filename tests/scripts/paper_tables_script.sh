#!/usr/bin/env bash
# scripts/paper_tables.sh end to end in its --quick mode, on one Stage-I row (Source w/ ROS) and
# the Stage-II row trained from it (ST), twice: on "this machine", then on "another machine" that
# has only the archive, whose Source w/ ROS figure its retraining does not reproduce (the archived
# figure is edited, as another CPU's training would give other weights). Checks the record of the
# weights each Stage-II run started from, the reproduction check, the archive and restore, the
# report's pairing, the backfill of a record for runs finished before it was written, and a Stage-I
# row shared by two tasks trained once, and --list's order (a run two tables read listed once).
# Usage: paper_tables_script.sh SOURCE_DIR BUILD_DIR WORK_DIR
set -euo pipefail
src=$1 build=$2 work=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
rm -rf "$work"
mkdir -p "$work/out/bin"
export STAL3D_PAPER_OUT=$work/out STAL3D_PAPER_DATA=$work/data
# The script's frozen binaries, from this build (so it sets up nothing and builds nothing).
cp "$build/stal3d/stal3d" "$build"/lib/libstal3d_*.so.* "$build"/ops/libstal3d_ops.so.* "$work/out/bin/"
echo "test build" > "$work/out/bin/REVISION"
cd "$src"
run() { scripts/paper_tables.sh --quick --tables 3 --rows st --seeds 1 --jobs 1 "$@" > "$work/log" 2>&1 || { cat "$work/log"; fail "paper_tables.sh $*"; }; }
t=$work/out/waymo_to_kitti_rain a=$work/out/archive/waymo_to_kitti_rain
json() { python3 -c "import json, sys; j = json.load(open(sys.argv[1])); print($2)" "$1"; }

# 1. This machine: ST records the Source w/ ROS report it started from, and the archive keeps it.
run
[[ $(cat "$t/st/seed0/init_run.txt") == source_ros ]] || fail "init_run.txt: $(cat "$t/st/seed0/init_run.txt")"
cmp -s "$t/st/seed0/init_report.json" "$t/source_ros/seed0/report.json" || fail "init_report.json is not the Stage-I report"
cmp -s "$a/st/seed0/init_report.json" "$t/st/seed0/init_report.json" || fail "the archive lacks the init record"
[[ ! -f $a/source_ros/seed0/init_report.json ]] || fail "a Stage-I run recorded a start"

# 2. Another machine: only the archive; its Source w/ ROS figure is 5 AP above what training gives
# here, and ST is still to run, so Source w/ ROS is trained again for its weights.
python3 - "$a/source_ros/seed0/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
for k in ("bev", "3d"): r["final"]["ap"]["Car"][k] += 5.0
json.dump(r, open(sys.argv[1], "w"))
PY
rm -rf "$a/st" "$t"
run
grep -q "differs from the archived one" "$t/source_ros/seed0/reproduced.txt" || fail "reproduced.txt: $(cat "$t/source_ros/seed0/reproduced.txt")"
cmp -s "$t/st/seed0/init_report.json" "$t/source_ros/seed0/report.json" || fail "ST did not record the weights trained here"
report=$work/out/paper_tables.json
row="[r for t in j['tables'] if t['id'] == 'table3' for r in t['rows'] if r['run'] == '%s'][0]"
ros_mean=$(json "$report" "$(printf "$row" source_ros)['3d']['mean']")
archived=$(json "$a/source_ros/seed0/report.json" "j['final']['ap']['Car']['3d']")
[[ $ros_mean == "$archived" ]] || fail "Source w/ ROS row: $ros_mean, the archived figure is $archived"
diff=$(json "$report" "$(printf "$row" st)['vs']['3d']['diff']['mean']")
want=$(python3 -c "import json; f = lambda p: json.load(open(p))['final']['ap']['Car']['3d']; print(f('$t/st/seed0/report.json') - f('$t/st/seed0/init_report.json'))")
python3 -c "import sys; sys.exit(abs($diff - ($want)) > 1e-9)" || fail "ST - Source w/ ROS: $diff, expected $want (against the weights it started from)"
grep -q "ST seed 0 is paired with the Source w/ ROS weights it started from" "$work/out/paper_tables.md" || fail "no pairing note"

# 3. A run finished before its start was recorded gets the record from its Stage-I folder, here
# and in the archive.
rm "$t/st/seed0/init_run.txt" "$t/st/seed0/init_report.json" "$a/st/seed0/init_run.txt" "$a/st/seed0/init_report.json"
run --report-only
cmp -s "$t/st/seed0/init_report.json" "$t/source_ros/seed0/report.json" || fail "no backfilled record"
[[ -f $a/st/seed0/init_report.json && -f $a/st/seed0/init_run.txt ]] || fail "the archive did not get the backfilled record"

# 4. A retraining that stops before its end (here: a binary whose training fails) writes no
# verdict, and the archive's stays as it was, also through the next start (which archives what
# the run folders hold and restores the archive's runs into folders that lack them).
verdict=$(cat "$a/source_ros/seed0/reproduced.txt")
[[ -n $verdict ]] || fail "no archived verdict to keep"
rm -rf "$t/source_ros/seed0" "$t/st" "$a/st"
mv "$work/out/bin/stal3d" "$work/out/bin/stal3d.real"
printf '#!/usr/bin/env bash\n[[ " $* " == *" train "* ]] && exit 3\nexec "$(dirname "$0")/stal3d.real" "$@"\n' \
  > "$work/out/bin/stal3d"
chmod +x "$work/out/bin/stal3d"
scripts/paper_tables.sh --quick --tables 3 --rows st --seeds 1 --jobs 1 > "$work/log" 2>&1 || true
grep -q "source_ros/seed0: FAILED" "$work/log" || { cat "$work/log"; fail "the failing retraining did not run"; }
[[ $(cat "$a/source_ros/seed0/reproduced.txt") == "$verdict" ]] || fail "a stopped retraining changed the archive's verdict"
[[ ! -f $t/source_ros/seed0/reproduced.txt ]] || fail "a stopped retraining wrote a verdict"
# --seed-list takes the runs of the listed seeds only (here: seed 1, which fails the same way).
scripts/paper_tables.sh --quick --tables 3 --rows st --seed-list 1 --jobs 1 > "$work/log" 2>&1 || true
grep -q "waymo_to_kitti_rain/source_ros/seed1: FAILED" "$work/log" || { cat "$work/log"; fail "--seed-list 1 did not run seed 1"; }
! grep -q "seed0:" "$work/log" || { cat "$work/log"; fail "--seed-list 1 ran a seed-0 run"; }
for bad in 1,x ,1 -1; do
  if scripts/paper_tables.sh --quick --seed-list "$bad" > "$work/log" 2>&1; then fail "--seed-list $bad was accepted"; fi
  grep -q -- "--seed-list expects seeds as numbers separated by commas" "$work/log" || { cat "$work/log"; fail "--seed-list $bad: no clear error"; }
done
rm -rf "$t/source_ros/seed1" "$t/st/seed1"
mv "$work/out/bin/stal3d.real" "$work/out/bin/stal3d"
run --report-only
[[ $(cat "$a/source_ros/seed0/reproduced.txt") == "$verdict" ]] || fail "the next start changed the archive's verdict"
# A folder being trained again is not restored over (another start of the script may be training it).
[[ ! -f $t/source_ros/seed0/restored.txt && ! -f $t/source_ros/seed0/report.json ]] ||
  fail "the next start restored the archived run into a folder being trained again"

# 5. Two tasks sharing a Stage-I row (the Waymo-like Source-only of Waymo -> Lyft and of Waymo ->
# nuScenes), two jobs at a time: one task trains it while the other waits, then evaluates the same
# weights on its own target.
scripts/paper_tables.sh --quick --tables 1 --tasks waymo_to_lyft,waymo_to_nuscenes --rows source_only --jobs 2 \
  > "$work/log" 2>&1 || { cat "$work/log"; fail "the shared Source-only rows"; }
shared=0
for f in "$work"/out/waymo_to_{lyft,nuscenes}/source_only/seed0/shared_from.txt; do [[ -f $f ]] && shared=$((shared + 1)); done
[[ $shared == 1 ]] || { cat "$work/log"; fail "$shared of the two tasks' Source-only runs shared the other's weights, expected 1"; }
[[ -f $work/out/waymo_to_lyft/source_only/seed0/report.json && -f $work/out/waymo_to_nuscenes/source_only/seed0/report.json ]] ||
  fail "a shared Source-only row has no evaluation"
# A Stage-I row trains no Stage II, in --quick too (whose small-batch settings are Stage II's).
! grep -q '^adapt ' "$work"/out/waymo_to_{lyft,nuscenes}/source_only/seed0/stdout.txt || fail "a Source-only row ran Stage II"
# 6. --list: Table 4's baseline runs before the weightings that pair with it, each after the
# Stage-I weights it starts from; and nothing ran for the listing.
scripts/paper_tables.sh --quick --tables 4 --seed-list 0 --list > "$work/list" 2>&1 || { cat "$work/list"; fail "--list"; }
stage2=$(awk '$4 != "-" {print $2}' "$work/list")
[[ $(head -n 1 <<< "$stage2") == plain_al ]] || { cat "$work/list"; fail "--list: Table 4's first Stage-II row is not plain_al"; }
[[ $(wc -l <<< "$stage2") == $(ls "$src"/configs/experiments/paper/table4/*.json | wc -l) ]] ||
  { cat "$work/list"; fail "--list: not every Table 4 config listed once"; }
[[ $(awk '$2 == "source_ros" {print NR; exit}' "$work/list") -lt $(awk '$2 == "plain_al" {print NR}' "$work/list") ]] ||
  fail "--list: plain_al before its Stage-I weights"
[[ ! -d $work/out/waymo_to_kitti_rain/plain_al ]] || fail "--list ran something"
# Tables 3, 4 and 6 read one ST + BS-AL run (frs_k020): it is listed once, with Table 3's rows.
scripts/paper_tables.sh --quick --tables 3,4,6 --seed-list 0 --list > "$work/list" 2>&1 || { cat "$work/list"; fail "--list"; }
[[ $(awk '$2 == "frs_k020"' "$work/list" | wc -l) == 1 ]] || { cat "$work/list"; fail "--list: frs_k020 not listed exactly once"; }
[[ $(awk '$2 == "frs_k020" {print NR}' "$work/list") -lt $(awk '$2 == "plain_al" {print NR}' "$work/list") ]] ||
  { cat "$work/list"; fail "--list: Table 3's ST + BS-AL not with Table 3's rows"; }
! awk '{print $2}' "$work/list" | grep -qx st_bsal || { cat "$work/list"; fail "--list: st_bsal still runs"; }
rm -rf "$work"
echo "paper_tables.sh: init records, retraining, archive, pairing and shared Stage-I rows as expected"
