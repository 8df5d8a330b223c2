#!/usr/bin/env bash
# The paper's tables on the simulated benchmark (issue 18): simulates each task's domains, trains
# every row of Tables 1-6 for every seed (Stage I rows first, then the Stage II rows from their
# seed's Stage-I weights), then writes results/paper_tables.md + .json with `stal3d paper-tables`
# (the paper's figure, ours as mean ± std over the seeds, the paired differences, compute and the
# runs' diagnostics) and the written reading in results/paper_tables_reading.md.
#
# Resumable: a run with report.json is skipped, an interrupted one continues from its last
# checkpoint (--resume), simulated frames already on disk are kept. Run it again after a crash or
# in the next session; the report lists what has not run yet.
#
#   scripts/paper_tables.sh                      everything (many hours on 2 cores)
#   scripts/paper_tables.sh --tables 3,5         only what Tables 3 and 5 need (and its Stage I rows)
#   scripts/paper_tables.sh --report-only        only rewrite the report from the runs there are
#   options: --seeds N (3), --jobs J (parallel runs, 2), --threads T (per run, 1),
#            --tasks waymo_to_kitti,... (only these tasks' runs; default all),
#            --fixed-thresholds (also the Table 3 rows with ST3D's fixed 0.6 / 0.2 thresholds),
#            --quick (tiny data and schedules into output/paper_quick: a smoke run of the script)
# Environment: STAL3D_PAPER_OUT (output/paper), STAL3D_PAPER_DATA (data/paper).
set -euo pipefail
cd "$(dirname "$0")/.."

tables="1,2,3,4,5,6"
tasks=""
seeds=3
jobs=2
threads=1
fixed=0
report_only=0
quick=0
while (($#)); do
  case "$1" in
    --tables) tables="$2"; shift ;;
    --tasks) tasks="$2"; shift ;;
    --seeds) seeds="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --fixed-thresholds) fixed=1 ;;
    --report-only) report_only=1 ;;
    --quick) quick=1 ;;
    *) echo "usage: scripts/paper_tables.sh [--tables 1,2,3,4,5,6] [--tasks t1,t2] [--seeds N] [--jobs J] [--threads T]" \
            "[--fixed-thresholds] [--report-only] [--quick]" >&2; exit 2 ;;
  esac
  shift
done
want() { [[ ",$tables," == *",$1,"* ]]; }
task_wanted() { [[ -z $tasks || ",$tasks," == *",$1,"* ]]; }

scripts/setup.sh
bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
if [[ $quick == 1 ]]; then
  out="${STAL3D_PAPER_OUT:-output/paper_quick}"; data="${STAL3D_PAPER_DATA:-data/paper_quick}"
  src_frames=24; tgt_frames=32; pre_epochs=1; adapt_epochs=2
  quick_set=(--set "adapt.pseudo_label.interval=1" --set "pretrain.batch_size=2" --set "adapt.batch_size=2"
             --set "adapt.accumulate_steps=1")
  report="$out/paper_tables"
else
  out="${STAL3D_PAPER_OUT:-output/paper}"; data="${STAL3D_PAPER_DATA:-data/paper}"
  # Frames per domain as simulated; kitti_like keeps half for val, the other presets a fifth.
  src_frames="${STAL3D_PAPER_SOURCE_FRAMES:-500}"; tgt_frames="${STAL3D_PAPER_TARGET_FRAMES:-800}"
  pre_epochs=""; adapt_epochs=""  # the configs' own
  quick_set=()
  report="results/paper_tables"
fi
cfg=configs/experiments/paper
mkdir -p "$out"

# task -> source domain, target domain (rain: the KITTI-like target with random rain), ROS range.
# ROS: ST3D's Waymo -> KITTI range [0.70, 0.95] (secondiou_old_anchor_ros.yaml) and its
# nuScenes -> KITTI [0.75, 1.00] (spec 1.14); ST3D has no ROS config for the other tasks, whose
# sources (Waymo, Lyft) are the US-size ones, so they take the Waymo range.
declare -A task_src=([waymo_to_kitti]=waymo_like [waymo_to_lyft]=waymo_like [waymo_to_nuscenes]=waymo_like
                     [nuscenes_to_kitti]=nuscenes_like [lyft_to_kitti]=lyft_like [waymo_to_kitti_rain]=waymo_like
                     [lyft_to_kitti_rain]=lyft_like)
declare -A task_tgt=([waymo_to_kitti]=kitti_like [waymo_to_lyft]=lyft_like [waymo_to_nuscenes]=nuscenes_like
                     [nuscenes_to_kitti]=kitti_like [lyft_to_kitti]=kitti_like [waymo_to_kitti_rain]=kitti_like_rain
                     [lyft_to_kitti_rain]=kitti_like_rain)
declare -A task_ros=([nuscenes_to_kitti]="[0.75,1.0]")
ros_of() { echo "${task_ros[$1]:-[0.7,0.95]}"; }
folder_of() { case "$1" in kitti_like_rain) echo sim_kitti_rain ;; *) echo "sim_${1%_like}" ;; esac; }
dataset_of() { echo "configs/datasets/${1%_rain}.json"; }

simulate() {  # task
  local t=$1 s=${task_src[$1]} g=${task_tgt[$1]}
  "$bin" --threads 2 simulate --domain "configs/domains/$s.json" --frames "$src_frames" --seed 1 \
    --out "$data/$t/$(folder_of "$s")" --no-progress
  local rain=()
  [[ $g == kitti_like_rain ]] && rain=(--rain-random)
  "$bin" --threads 2 simulate --domain "configs/domains/${g%_rain}.json" --frames "$tgt_frames" --seed 2 \
    --out "$data/$t/$(folder_of "$g")" --no-progress "${rain[@]}"
}

# The settings a run of task t needs on top of its row config.
task_args() {  # task
  local t=$1 s=${task_src[$1]} g=${task_tgt[$1]}
  local a=(--set "source.set.root=$data/$t/$(folder_of "$s")" --set "target.set.root=$data/$t/$(folder_of "$g")")
  [[ $t != waymo_to_kitti ]] && a=(--overlay "$cfg/tasks/$t.json" "${a[@]}")
  printf '%s\n' "${a[@]}"
}

# ---------------------------------------------------------------------------------------------
# The job list, "task row config init seed [variant]" each, in priority order: the main task's
# seeds, then Waymo -> KITTI's, then the other tasks; per seed the Stage-I rows, then the Stage-II
# rows (which wait for their Stage-I weights).
#
# The main task carries Tables 3-6 with every row: simulated Waymo -> KITTI-rain. Simulated
# Waymo -> KITTI is too easy to decide anything (its Oracle beats Source-only by 3.9 AP_3D with the
# bench model, 8.5 with the lite one; a benchmark needs >= 15), the rain target is not
# (results/paper_tables.md).
main=waymo_to_kitti_rain
joblist=()
add() { task_wanted "$1" && joblist+=("$*") || true; }
full_rows() {  # task seed: every row of Tables 1-6 on this task
  local t=$1 seed=$2
  add "$t" source_ros source_ros.json - "$seed"
  add "$t" source_only source_only.json - "$seed"
  add "$t" oracle oracle.json - "$seed"  # early: the closed gap and the size check need it
  if want 3 || want 5; then add "$t" st st.json source_ros "$seed"; fi
  if want 3 || want 4 || want 6; then add "$t" st_bsal st_bsal.json source_ros "$seed"; fi
  if want 1 || want 2 || want 3 || want 6; then add "$t" stal3d stal3d.json source_ros "$seed"; fi
  if want 5; then
    add "$t" st_source_label st_source_label.json source_ros "$seed"
    add "$t" f_al f_al.json source_only "$seed"
    add "$t" rg_al rg_al.json source_only "$seed"
  fi
  if want 1 || want 2; then
    add "$t" sn sn.json - "$seed"
    add "$t" st3d st3d.json source_ros "$seed"
    add "$t" st3d_pp st3d_pp.json source_ros "$seed"
  fi
  if want 4; then
    for f in "$cfg"/table4/*.json; do add "$t" "$(basename "$f" .json)" "table4/$(basename "$f")" source_ros "$seed"; done
  fi
  if want 6; then
    for f in "$cfg"/table6/*.json; do add "$t" "$(basename "$f" .json)" "table6/$(basename "$f")" source_ros "$seed"; done
  fi
  if [[ $fixed == 1 ]]; then
    for r in st st_bsal stal3d; do add "$t" "${r}_fixed" "$r.json" source_ros "$seed" fixed; done
  fi
}
table1_rows() {  # task seed: Table 1's rows (Source only, SN, ST3D, ST3D++, STAL3D, Oracle)
  local t=$1 seed=$2
  add "$t" source_ros source_ros.json - "$seed"
  add "$t" source_only source_only.json - "$seed"
  add "$t" oracle oracle.json - "$seed"
  add "$t" sn sn.json - "$seed"
  add "$t" st3d st3d.json source_ros "$seed"
  add "$t" st3d_pp st3d_pp.json source_ros "$seed"
  add "$t" stal3d stal3d.json source_ros "$seed"
}
short_rows() {  # task: Source-only / ST3D++ / STAL3D / Oracle (+ the ROS weights), seed 0
  add "$1" source_ros source_ros.json - 0
  add "$1" source_only source_only.json - 0
  add "$1" oracle oracle.json - 0
  add "$1" st3d_pp st3d_pp.json source_ros 0
  add "$1" stal3d stal3d.json source_ros 0
}
for ((seed = 0; seed < seeds; ++seed)); do full_rows "$main" "$seed"; done
if want 1; then
  for ((seed = 0; seed < seeds; ++seed)); do table1_rows waymo_to_kitti "$seed"; done
  for t in waymo_to_lyft waymo_to_nuscenes nuscenes_to_kitti lyft_to_kitti; do short_rows "$t"; done
fi
if want 2; then short_rows lyft_to_kitti_rain; fi

# ---------------------------------------------------------------------------------------------
run_one() {  # task row config init seed [fixed]
  local t=$1 row=$2 config=$3 init=$4 seed=$5 variant=${6:-}
  local dir="$out/$t/$row/seed$seed"
  [[ -f "$dir/report.json" ]] && return 0
  mapfile -t args < <(task_args "$t")
  args+=(--set "seed=$seed" "${quick_set[@]}")
  [[ -n $pre_epochs ]] && args+=(--set "pretrain.epochs=$pre_epochs")
  [[ -n $adapt_epochs ]] && args+=(--set "adapt.epochs=$adapt_epochs")
  if [[ $row == source_ros ]]; then
    args+=(--set "source.set.augmentations[0].scale=$(ros_of "$t")")
  fi
  if [[ $row == oracle ]]; then
    # The oracle trains on the target's labelled train split, with as many optimizer steps as the
    # source rows (more epochs over its smaller split).
    local g=${task_tgt[$t]} s=${task_src[$t]}
    local n_src n_tgt epochs
    n_src=$(wc -l < "$data/$t/$(folder_of "$s")/ImageSets/train.txt")
    n_tgt=$(wc -l < "$data/$t/$(folder_of "$g")/ImageSets/train.txt")
    epochs=${pre_epochs:-$(grep -o '"epochs": *[0-9]*' "$cfg/base/paper_task.json" | head -1 | grep -o '[0-9]*$')}
    args+=(--set "source.dataset=$(dataset_of "$g")" --set "source.set.root=$data/$t/$(folder_of "$g")"
           --set "pretrain.epochs=$(((epochs * n_src + n_tgt - 1) / n_tgt))")
  fi
  [[ $init != - ]] && args+=(--set "adapt.init_checkpoint=$out/$t/$init/seed$seed/ckpt/pretrain_final.pt")
  if [[ $variant == fixed ]]; then
    args+=(--set "adapt.pseudo_label.threshold_rule=fixed" --set "name=${row}")
  fi
  local resume=()
  [[ -f "$dir/ckpt/latest.txt" ]] && resume=(--resume)
  mkdir -p "$dir"
  "$bin" --threads "$threads" train --config "$cfg/$config" --output "$dir" --no-progress "${args[@]}" \
    "${resume[@]}" > "$dir/stdout.txt" 2>&1
}

# Runs the jobs, $jobs at a time, in order; a job whose Stage-I weights are not there yet waits for
# running jobs to finish (and is skipped when none is left to make them). A progress line per
# finished run with the rate and ETA.
run_jobs() {
  local todo=()
  for j in "$@"; do
    read -r t row config init seed _ <<< "$j"
    [[ -f "$out/$t/$row/seed$seed/report.json" ]] || todo+=("$j")
  done
  local total=${#todo[@]} finished=0 start
  start=$(date +%s)
  echo "== $total runs to do ($(( $# - total )) finished earlier), $jobs at a time, $threads thread(s) each"
  ((total == 0)) && return 0
  progress() {
    finished=$((finished + 1))
    local el=$(( $(date +%s) - start ))
    local eta=$(( el * (total - finished) / finished ))
    awk -v f="$finished" -v n="$total" -v e="$el" -v eta="$eta" \
      'BEGIN { printf "   [%d/%d] %.1f runs/h, elapsed %dm, ETA %dm\n", f, n, f * 3600 / (e + 1), e / 60, eta / 60 }'
  }
  for j in "${todo[@]}"; do
    read -r t row config init seed _ <<< "$j"
    while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; progress; done
    if [[ $init != - ]]; then
      local weights="$out/$t/$init/seed$seed/ckpt/pretrain_final.pt"
      while [[ ! -f $weights ]] && (($(jobs -rp | wc -l) > 0)); do wait -n || true; progress; done
      if [[ ! -f $weights ]]; then
        echo "   skip $t/$row/seed$seed: $init/seed$seed has no Stage-I weights"
        finished=$((finished + 1))
        continue
      fi
    fi
    (
      s=$(date +%s)
      if run_one $j; then r=ok; else r="FAILED (see $out/$t/$row/seed$seed/stdout.txt)"; fi
      echo "   $t/$row/seed$seed: $r in $(( $(date +%s) - s )) s"
      [[ $r == ok ]]
    ) &
  done
  while (($(jobs -rp | wc -l) > 0)); do wait -n || true; progress; done
  local ok=0
  for j in "${todo[@]}"; do
    read -r t row config init seed _ <<< "$j"
    [[ -f "$out/$t/$row/seed$seed/report.json" ]] && ok=$((ok + 1))
  done
  echo "== $ok of $total runs finished, $(( $(date +%s) - start )) s"
}

if [[ $report_only == 0 ]]; then
  tasks_needed=()
  for j in "${joblist[@]}"; do read -r t _ <<< "$j"; tasks_needed+=("$t"); done
  for t in $(printf '%s\n' "${tasks_needed[@]}" | sort -u); do
    echo "== simulating $t into $data/$t (frames already there are kept)"
    simulate "$t"
  done
  run_jobs "${joblist[@]}"
fi

reading=()
[[ -f results/paper_tables_reading.md && $quick == 0 ]] && reading=(--reading results/paper_tables_reading.md)
"$bin" paper-tables --spec configs/paper/paper_tables.json --runs "$out" --out "$report" "${reading[@]}" > /dev/null
echo "report: $report.md / $report.json"
