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
# Finished runs outlive the machine: each one's report, step records (gzip) and curves are copied
# into results/paper_runs/<task>/<row>/seed<k>/ (committed), and a new machine restores them
# instead of training them again. Weights are not kept there (megabytes per run): a Stage-I row is
# trained again only when a Stage-II row still to run needs its weights, and the script checks that
# the run trained again reproduces the archived evaluation (reproduced.txt; training is
# deterministic per seed at one thread on one CPU, but differs between CPUs). Each Stage-II run
# records the Stage-I evaluation it started from (init_run.txt + init_report.json, archived with
# it): the report pairs it with that, and keeps the archived figure as the Stage-I row's.
#
#   scripts/paper_tables.sh                      everything (many hours on 2 cores)
#   scripts/paper_tables.sh --tables 3,5         only what Tables 3 and 5 need (and its Stage I rows)
#   scripts/paper_tables.sh --report-only        only rewrite the report from the runs there are
#   options: --seeds N (3), --jobs J (parallel runs, 2), --threads T (per run, 1),
#            --seed-list 2,0 (these seeds of the main task and Waymo -> KITTI instead of 0..N-1: a
#            way to add a row's runs on the seed whose Stage-I weights this machine has; the
#            other tasks' one seed is seed 0 whatever the list),
#            --tasks waymo_to_kitti,... (only these tasks' runs; default all),
#            --no-fixed-thresholds (leave out the Table 3 rows with ST3D's fixed 0.6 / 0.2
#            thresholds, which run by default right after Table 3's: the issue asks for both rules),
#            --quick (tiny data and schedules into output/paper_quick: a smoke run of the script)
#            --refreeze (take the current build's binaries instead of the frozen ones, below)
#            --rows r1,r2 (only these rows, in the script's order, and the Stage-I rows they start
#            from: a way to run a chosen comparison first; e.g. --rows src_cls_sf_iou__tgt_cls_sf_iou)
#            --list (print the runs the other options select, in the order they would run, and stop)
# Environment: STAL3D_PAPER_OUT (output/paper), STAL3D_PAPER_DATA (data/paper).
#
# Every run of a benchmark uses the same build: at the first start the script copies the stal3d
# binary and its libraries into <out>/bin (with the git revision they were built from) and runs
# those, so rebuilding the tree while the benchmark runs changes nothing in it. The report alone is
# written by the build's binary, which only reads the runs.
set -euo pipefail
[[ ${STAL3D_PRIVATE_COPY:-} == "$0" ]] && lib=$STAL3D_PRIVATE_REPO/scripts/lib || lib=$(dirname "$0")/lib
source "$lib/private_copy.sh"  # runs a private copy of this script (an edit meanwhile is safe)

tables="1,2,3,4,5,6"
tasks=""
seeds=3
seed_list=""
jobs=2
threads=1
fixed=1
report_only=0
quick=0
refreeze=0
rows=""
list=0
while (($#)); do
  case "$1" in
    --tables) tables="$2"; shift ;;
    --tasks) tasks="$2"; shift ;;
    --seeds) seeds="$2"; shift ;;
    --seed-list) seed_list="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --fixed-thresholds) fixed=1 ;;
    --no-fixed-thresholds) fixed=0 ;;
    --report-only) report_only=1 ;;
    --quick) quick=1 ;;
    --refreeze) refreeze=1 ;;
    --rows) rows="$2"; shift ;;
    --list) list=1 ;;
    *) echo "usage: scripts/paper_tables.sh [--tables 1,2,3,4,5,6] [--tasks t1,t2] [--seeds N | --seed-list s1,s2] [--jobs J] [--threads T]" \
            "[--fixed-thresholds] [--rows r1,r2] [--list] [--report-only] [--quick] [--refreeze]" >&2; exit 2 ;;
  esac
  shift
done
[[ $seeds =~ ^[0-9]+$ ]] || { echo "paper_tables: --seeds expects a count of seeds, got '$seeds'" >&2; exit 2; }
if [[ -n $seed_list ]]; then
  [[ $seed_list =~ ^[0-9]+(,[0-9]+)*$ ]] ||
    { echo "paper_tables: --seed-list expects seeds as numbers separated by commas (e.g. 2,0), got '$seed_list'" >&2; exit 2; }
  IFS=, read -r -a seed_arr <<< "$seed_list"
else
  seed_arr=()
  for ((seed = 0; seed < seeds; ++seed)); do seed_arr+=("$seed"); done
fi
want() { [[ ",$tables," == *",$1,"* ]]; }
task_wanted() { [[ -z $tasks || ",$tasks," == *",$1,"* ]]; }

if [[ $quick == 1 ]]; then
  out="${STAL3D_PAPER_OUT:-output/paper_quick}"; data="${STAL3D_PAPER_DATA:-data/paper_quick}"
  src_frames=24; tgt_frames=32; pre_epochs=1; adapt_epochs=2
  quick_set=(--set "pretrain.batch_size=2")
  # Stage II rows only: a --set under adapt gives a Stage-I row an adapt block, which enables Stage II.
  quick_adapt_set=(--set "adapt.pseudo_label.interval=1" --set "adapt.batch_size=2" --set "adapt.accumulate_steps=1")
  report="$out/paper_tables"
  archive="$out/archive"
else
  out="${STAL3D_PAPER_OUT:-output/paper}"; data="${STAL3D_PAPER_DATA:-data/paper}"
  # Frames per domain as simulated; kitti_like keeps half for val, the other presets a fifth.
  src_frames="${STAL3D_PAPER_SOURCE_FRAMES:-500}"; tgt_frames="${STAL3D_PAPER_TARGET_FRAMES:-800}"
  pre_epochs=""; adapt_epochs=""  # the configs' own
  quick_set=() quick_adapt_set=()
  report="results/paper_tables"
  archive="${STAL3D_PAPER_ARCHIVE:-results/paper_runs}"
fi
cfg=configs/experiments/paper
mkdir -p "$out"
source scripts/lib/freeze_binaries.sh
use_frozen_binaries "$out" "$refreeze"
# A benchmark comes from one build: say so when the archive's runs were made by another.
archived_revs=$(cat "$archive"/*/*/seed*/REVISION 2>/dev/null | grep -v '^(' | sort -u | tr '\n' ' ' || true)
if [[ -n $archived_revs && $archived_revs != "$(head -n 1 "$out/bin/REVISION") " ]]; then
  echo "== note: archived runs come from revision(s) ${archived_revs}and this benchmark runs $(head -n 1 "$out/bin/REVISION");" \
       "retrained Stage-I rows are checked against the archive (reproduced.txt), new rows are not"
fi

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

# One folder per domain, shared by every task that uses it (data/paper/sim_<domain>): a domain is
# always the same frames. KITTI-rain is the KITTI-like scenes with random rain (same seed), as the
# paper's KITTI-rain is KITTI with simulated rain.
declare -A domain_seed=([waymo_like]=1 [kitti_like]=2 [kitti_like_rain]=2 [lyft_like]=3 [nuscenes_like]=4)
simulate_domain() {  # domain
  local d=$1 n=$tgt_frames rain=()
  [[ $d == waymo_like ]] && n=$src_frames
  [[ $d == kitti_like_rain ]] && rain=(--rain-random)
  "$bin" --threads 2 simulate --domain "configs/domains/${d%_rain}.json" --frames "$n" --seed "${domain_seed[$d]}" \
    --out "$data/$(folder_of "$d")" --no-progress "${rain[@]}"
}

# The settings a run of task t needs on top of its row config.
task_args() {  # task
  local t=$1 s=${task_src[$1]} g=${task_tgt[$1]}
  local a=(--set "source.set.root=$data/$(folder_of "$s")" --set "target.set.root=$data/$(folder_of "$g")")
  [[ $t != waymo_to_kitti ]] && a=(--overlay "$cfg/tasks/$t.json" "${a[@]}")
  printf '%s\n' "${a[@]}"
}

# Stage-I rows see only their training data, so tasks share them: the source rows (source_only,
# sn, source_ros with the same ROS range) across tasks with the same source domain, the oracle
# across tasks with the same target domain. The first task to need one trains it; the others
# evaluate the same weights on their own target (stal3d train --resume on a copy of its checkpoints
# and step records, which finds Stage I complete and only evaluates).
share_key() {  # task row
  case "$2" in
    source_only | sn) echo "${task_src[$1]}" ;;
    source_ros) echo "${task_src[$1]}:$(ros_of "$1")" ;;
    oracle) echo "${task_tgt[$1]}" ;;
  esac
}
shared_run() {  # task row seed -> a finished run of the same weights under another task, if any
  local key
  key=$(share_key "$1" "$2")
  [[ -z $key ]] && return 0
  for other in "${!task_src[@]}"; do
    [[ $other == "$1" ]] && continue
    local d="$out/$other/$2/seed$3"
    if [[ -f $d/report.json && -f $d/ckpt/pretrain_final.pt && $(share_key "$other" "$2") == "$key" ]]; then
      echo "$d"
      return 0
    fi
  done
}
adopt_stage1() {  # from to
  mkdir -p "$2/ckpt"
  local last
  last=$(head -n 1 "$1/ckpt/latest.txt")
  cp "$1/ckpt/pretrain_final.pt" "$1/ckpt/$last" "$1/ckpt/latest.txt" "$2/ckpt/"
  grep -v '"kind":"eval"' "$1/metrics.jsonl" > "$2/metrics.jsonl" || true
  echo "shares the Stage-I weights of $1" > "$2/shared_from.txt"
}

archive_run() {  # task row seed: copy a finished run into the archive (once; atomically)
  local d="$out/$1/$2/seed$3" a="$archive/$1/$2/seed$3"
  if [[ -f $a/report.json ]]; then
    [[ -s $d/reproduced.txt ]] && cp "$d/reproduced.txt" "$a/"
    # A run archived before it recorded its start (record_init below backfills it).
    if [[ -f $d/init_report.json && ! -f $a/init_report.json && ! -f $d/restored.txt ]]; then
      cp "$d/init_run.txt" "$a/" && cp "$d/init_report.json" "$a/"
    fi
    return 0
  fi
  [[ -f $d/restored.txt ]] && return 0
  rm -rf "$a.tmp"
  mkdir -p "$a.tmp"
  cp "$d/report.json" "$a.tmp/"
  [[ -f $d/metrics.jsonl ]] && gzip -9n -c "$d/metrics.jsonl" > "$a.tmp/metrics.jsonl.gz"
  # Curves of the Stage-II runs (their diagnostics); a Stage-I run's are in its step records.
  # (A Stage-I run may have an empty ps_label folder: the test is for round files.)
  [[ -d $d/plots ]] && compgen -G "$d/ps_label/round_*.json" > /dev/null && cp -r "$d/plots" "$a.tmp/"
  [[ -f $d/shared_from.txt ]] && cp "$d/shared_from.txt" "$a.tmp/"
  [[ -f $d/init_report.json ]] && cp "$d/init_report.json" "$d/init_run.txt" "$a.tmp/"
  cp "$out/bin/REVISION" "$a.tmp/"
  # The same build on another CPU trains differently from the first step on (oneDNN and OpenBLAS
  # pick their kernels by the CPU), so each run also records the machine it ran on.
  { grep -m1 '^model name' /proc/cpuinfo | sed 's/^model name[[:space:]]*:[[:space:]]*//'
    echo "cores $(nproc); avx512_bf16 $(grep -qw avx512_bf16 /proc/cpuinfo && echo yes || echo no)"; } \
    > "$a.tmp/MACHINE" 2>/dev/null || true
  rm -rf "$a"
  mv "$a.tmp" "$a"
}
# Every archived run this machine does not have becomes a finished run folder without weights
# (restored.txt says so). A folder with checkpoints of its own is left alone: it is a run in
# progress here (or the retraining of a restored Stage-I row).
restore_runs() {
  [[ -d $archive ]] || return 0
  local r a d n=0
  while IFS= read -r r; do
    a=${r%/report.json}
    d="$out/${a#"$archive"/}"
    # Left alone too: a Stage-I row being trained again (its report.archived.json, perhaps no checkpoint yet):
    # restoring into it while another start of this script trains it would mix the archived step
    # records into the new ones and mark a folder with weights as restored.
    [[ -f $d/report.json || -f $d/ckpt/latest.txt || -f $d/report.archived.json ]] && continue
    mkdir -p "$d"
    [[ -f $a/metrics.jsonl.gz ]] && gunzip -c "$a/metrics.jsonl.gz" > "$d/metrics.jsonl"
    cp "$a/report.json" "$d/"
    [[ -f $a/init_report.json ]] && cp "$a/init_run.txt" "$a/init_report.json" "$d/"
    echo "restored from $a: the evaluation and step records of a run finished on another machine, no weights" \
      > "$d/restored.txt"
    n=$((n + 1))
  done < <(find "$archive" -name report.json -not -path '*.tmp/*' | sort)
  ((n == 0)) || echo "== restored $n finished runs from $archive"
}
# A Stage-I row trained again for its weights must give the evaluation the archive holds. Only a
# retraining that finished is compared, and the verdict replaces the last one whole: a stopped
# retraining once left an empty reproduced.txt, which the next start copied over the archive's.
check_reproduced() {  # run folder
  [[ -f $1/report.json ]] || return 0
  python3 - "$1/report.archived.json" "$1/report.json" > "$1/reproduced.txt.tmp" <<'PY' || { rm -f "$1/reproduced.txt.tmp"; return 0; }
import json, sys
old, new = (json.load(open(p))["final"]["ap"] for p in sys.argv[1:3])
diff = [f"{c} {k}: archived {old[c][k]!r}, now {new.get(c, {}).get(k)!r}"
        for c in sorted(old) for k in ("bev", "3d") if k in old[c] and new.get(c, {}).get(k) != old[c][k]]
print("trained again: the final evaluation equals the archived one exactly" if not diff
      else "trained again: the final evaluation differs from the archived one (the archived figure stays):\n" + "\n".join(diff))
PY
  mv "$1/reproduced.txt.tmp" "$1/reproduced.txt"
  echo "   $1: $(head -n 1 "$1/reproduced.txt")"
}

# ---------------------------------------------------------------------------------------------
# The job list, "task row config init seed [variant]" each, in priority order: the main task's rows
# in groups (Table 3's with both threshold rules, seed by seed, then Table 5's, Tables 1-2's, 4's,
# 6's), every seed of a group before
# the next group; then Waymo -> KITTI's Table 1 rows; then the other tasks. A Stage-II row waits for
# its seed's Stage-I weights.
#
# The main task carries Tables 2-6 with every row: simulated Waymo -> KITTI-rain. Simulated
# Waymo -> KITTI is too easy to decide anything (its Oracle beats Source-only by 3.9 AP_3D with the
# bench model, 8.5 with the lite one; a benchmark needs >= 15), the rain target is not
# (results/paper_tables.md).
main=waymo_to_kitti_rain
joblist=()
add() {  # a job is listed once, by the first group that needs it
  task_wanted "$1" || return 0
  local j
  for j in "${joblist[@]}"; do [[ $j == "$*" ]] && return 0; done
  joblist+=("$*")
}
group() {  # name task seed: one priority group of rows
  local g=$1 t=$2 seed=$3
  case "$g" in
    table3)
      add "$t" source_ros source_ros.json - "$seed"
      add "$t" source_only source_only.json - "$seed"
      add "$t" oracle oracle.json - "$seed"  # the closed gap and the size check need it
      if want 3 || want 5; then add "$t" st st.json source_ros "$seed"; fi
      # ST + BS-AL is Table 4's FRS k 0.20 run (st_bsal.json under its own name): Tables 3, 4 and 6
      # read one run, so every row of them starts from the same Stage-I weights (add lists it once).
      if want 3 || want 6; then add "$t" frs_k020 table4/frs_k020.json source_ros "$seed"; fi
      if want 1 || want 2 || want 3 || want 6; then add "$t" stal3d stal3d.json source_ros "$seed"; fi ;;
    table5)
      if want 5; then
        add "$t" st_source_label st_source_label.json source_ros "$seed"
        add "$t" f_al f_al.json source_only "$seed"
        add "$t" rg_al rg_al.json source_only "$seed"
      fi ;;
    table12)
      if want 1 || want 2; then
        add "$t" sn sn.json - "$seed"
        add "$t" st3d st3d.json source_ros "$seed"
        add "$t" st3d_pp st3d_pp.json source_ros "$seed"
      fi ;;
    table4)
      # The baseline first: every weighting pairs with it, so a run cut short still has it.
      if want 4; then
        add "$t" plain_al table4/plain_al.json source_ros "$seed"
        for f in "$cfg"/table4/*.json; do
          [[ $(basename "$f") == plain_al.json ]] || add "$t" "$(basename "$f" .json)" "table4/$(basename "$f")" source_ros "$seed"
        done
      fi ;;
    table6)
      if want 6; then
        for f in "$cfg"/table6/*.json; do add "$t" "$(basename "$f" .json)" "table6/$(basename "$f")" source_ros "$seed"; done
      fi ;;
    fixed)
      if [[ $fixed == 1 ]] && want 3; then
        for r in st st_bsal stal3d; do add "$t" "${r}_fixed" "$r.json" source_ros "$seed" fixed; done
      fi ;;
  esac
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
# The fixed-threshold rows come with each seed of Table 3's: the first ST run (seed 0) showed the
# quantile rule's labels at 10-20 % precision on the rain target (results/paper_tables_reading.md),
# so the comparison of the two rules is needed early.
for seed in "${seed_arr[@]}"; do group table3 "$main" "$seed"; group fixed "$main" "$seed"; done
for g in table5 table12 table4 table6; do
  for seed in "${seed_arr[@]}"; do group "$g" "$main" "$seed"; done
done
if want 1; then
  for seed in "${seed_arr[@]}"; do table1_rows waymo_to_kitti "$seed"; done
  for t in waymo_to_lyft waymo_to_nuscenes nuscenes_to_kitti lyft_to_kitti; do short_rows "$t"; done
fi
if want 2; then short_rows lyft_to_kitti_rain; fi
if [[ -n $rows ]]; then  # keep the chosen rows and the Stage-I runs they start from
  kept=() inits=" "
  for j in "${joblist[@]}"; do
    read -r t row _ init seed _ <<< "$j"
    if [[ ",$rows," == *",$row,"* ]]; then
      kept+=("$j")
      [[ $init != - ]] && inits+="$t/$init/$seed "
    fi
  done
  ((${#kept[@]} > 0)) || { echo "paper_tables: --rows $rows matches no row of the chosen tables, tasks and seeds" >&2; exit 2; }
  for j in "${joblist[@]}"; do
    read -r t row _ init seed _ <<< "$j"
    [[ $inits == *" $t/$row/$seed "* && ",$rows," != *",$row,"* ]] && kept=("$j" "${kept[@]}")
  done
  joblist=("${kept[@]}")
fi
# --list: the runs this start would do, in order ("task row config init seed [variant]"), finished
# ones included; nothing is simulated, trained or reported.
if [[ $list == 1 ]]; then
  for j in "${joblist[@]}"; do
    read -r t row _ _ seed _ <<< "$j"
    [[ -f $out/$t/$row/seed$seed/report.json ]] && echo "$j (finished)" || echo "$j"
  done
  exit 0
fi

# ---------------------------------------------------------------------------------------------
# A Stage-II run records the Stage-I row and the evaluation of the weights it starts from, so that
# the report pairs it with them (a Stage-I row trained again on another CPU has other weights than
# its archived figure). Written once, when the run starts; the name first, the report last (the
# report reads both or neither).
record_init() {  # run folder, Stage-I row, Stage-I run folder
  [[ -f $1/init_report.json ]] && return 0
  echo "$2" > "$1/init_run.txt"
  cp "$3/report.json" "$1/init_report.json.tmp"
  mv "$1/init_report.json.tmp" "$1/init_report.json"
}

run_one() {  # task row config init seed [fixed]
  local t=$1 row=$2 config=$3 init=$4 seed=$5 variant=${6:-}
  local dir="$out/$t/$row/seed$seed"
  if [[ $variant == retrain ]]; then  # a restored Stage-I row whose weights a Stage-II row needs
    [[ -f $dir/report.json ]] && mv "$dir/report.json" "$dir/report.archived.json"
    rm -f "$dir/metrics.jsonl" "$dir/restored.txt"
  fi
  [[ -f "$dir/report.json" ]] && return 0
  mapfile -t args < <(task_args "$t")
  args+=(--set "seed=$seed" "${quick_set[@]}")
  [[ -n $pre_epochs ]] && args+=(--set "pretrain.epochs=$pre_epochs")
  [[ -n $adapt_epochs && $init != - ]] && args+=(--set "adapt.epochs=$adapt_epochs" "${quick_adapt_set[@]}")  # Stage II rows only
  if [[ $row == source_ros ]]; then
    args+=(--set "source.set.augmentations[0].scale=$(ros_of "$t")")
  fi
  if [[ $row == oracle ]]; then
    # The oracle trains on the target's labelled train split for the Stage-I epochs (the splits are
    # about the size of the sources': 388 KITTI-like frames against 385 Waymo-like ones).
    local g=${task_tgt[$t]}
    args+=(--set "source.dataset=$(dataset_of "$g")" --set "source.set.root=$data/$(folder_of "$g")")
  fi
  [[ $init != - ]] && args+=(--set "adapt.init_checkpoint=$out/$t/$init/seed$seed/ckpt/pretrain_final.pt")
  mkdir -p "$dir"
  [[ $init != - ]] && record_init "$dir" "$init" "$out/$t/$init/seed$seed"
  if [[ $variant == fixed ]]; then
    args+=(--set "adapt.pseudo_label.threshold_rule=fixed" --set "name=${row}")
  fi
  if [[ ! -f "$dir/ckpt/latest.txt" ]]; then
    local from
    from=$(shared_run "$t" "$row" "$seed")
    [[ -n $from ]] && adopt_stage1 "$from" "$dir"
  fi
  local resume=()
  [[ -f "$dir/ckpt/latest.txt" ]] && resume=(--resume)
  # One process per run folder, even when the script is started twice.
  flock -n "$dir/.lock" "$bin" --threads "$threads" train --config "$cfg/$config" --output "$dir" --no-progress \
    "${args[@]}" "${resume[@]}" >> "$dir/stdout.txt" 2>&1
  [[ -f $dir/report.archived.json ]] && check_reproduced "$dir"
  return 0
}

# Runs the jobs, $jobs at a time: whenever a slot is free, the first job in the list whose Stage-I
# weights are there (or that needs none) starts; jobs whose weights can no longer appear are
# skipped. A progress line per finished run with the rate and ETA.
run_jobs() {
  local pending=() retrain=()
  for j in "$@"; do
    read -r t row config init seed _ <<< "$j"
    [[ -f "$out/$t/$row/seed$seed/report.json" ]] || pending+=("$j")
  done
  # Restored Stage-I rows that a pending row starts from are trained again first.
  for j in "${pending[@]}"; do
    read -r t row config init seed _ <<< "$j"
    local d="$out/$t/$init/seed$seed"
    [[ $init != - && -f $d/report.json && ! -f $d/ckpt/pretrain_final.pt ]] || continue
    local k
    for k in "$@"; do
      read -r kt krow kconfig kinit kseed _ <<< "$k"
      if [[ $kt == "$t" && $krow == "$init" && $kseed == "$seed" ]]; then
        [[ " ${retrain[*]} " == *" $kt/$krow/$kseed "* ]] && break
        retrain+=("$kt/$krow/$kseed")
        pending=("$kt $krow $kconfig $kinit $kseed retrain" "${pending[@]}")
        break
      fi
    done
  done
  local total=${#pending[@]} finished=0 start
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
  local -A launched=()  # run folder -> the pid of the job training it here
  busy() {  # run folder: being trained now, by this scheduler or by another start of the script
    local d=$1
    if [[ -n ${launched[$d]:-} ]]; then kill -0 "${launched[$d]}" 2> /dev/null; return; fi
    [[ -f $d/.lock ]] && ! flock -n "$d/.lock" true
  }
  ready() {  # job: its Stage-I weights are there (or it needs none)
    local t row config init seed
    read -r t row config init seed _ <<< "$1"
    [[ $init == - || -f "$out/$t/$init/seed$seed/ckpt/pretrain_final.pt" ]] || return 1
    # A Stage-I row that another task shares waits while that task trains it, then only evaluates
    # its weights (shared_run), instead of training the same weights a second time beside it.
    local key other
    key=$(share_key "$t" "$row")
    [[ -z $key ]] && return 0
    for other in "${!task_src[@]}"; do
      [[ $other != "$t" && $(share_key "$other" "$row") == "$key" ]] || continue
      busy "$out/$other/$row/seed$seed" && return 1
    done
    return 0
  }
  while ((${#pending[@]} > 0)); do
    while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; progress; done
    local pick=-1 i
    for i in "${!pending[@]}"; do
      if ready "${pending[$i]}"; then pick=$i; break; fi
    done
    if ((pick < 0)); then
      if (($(jobs -rp | wc -l) > 0)); then wait -n || true; progress; continue; fi
      for j in "${pending[@]}"; do
        read -r t row config init seed _ <<< "$j"
        echo "   skip $t/$row/seed$seed: $init/seed$seed has no Stage-I weights"
        finished=$((finished + 1))
      done
      break
    fi
    local j=${pending[$pick]}
    unset 'pending[pick]'
    pending=("${pending[@]}")
    read -r t row config init seed _ <<< "$j"
    (
      s=$(date +%s)
      if run_one $j && [[ -f $out/$t/$row/seed$seed/report.json ]]; then r=ok; else r="FAILED (see $out/$t/$row/seed$seed/stdout.txt)"; fi
      [[ $r == ok ]] && archive_run "$t" "$row" "$seed"
      echo "   $t/$row/seed$seed: $r in $(( $(date +%s) - s )) s"
      [[ $r == ok ]]
    ) &
    launched["$out/$t/$row/seed$seed"]=$!
  done
  while (($(jobs -rp | wc -l) > 0)); do wait -n || true; progress; done
  local ok=0
  for j in "$@"; do
    read -r t row config init seed _ <<< "$j"
    [[ -f "$out/$t/$row/seed$seed/report.json" ]] && ok=$((ok + 1))
  done
  echo "== $ok of $# runs finished, $(( $(date +%s) - start )) s"
}

# Stage-II runs finished here before the script recorded their start: their Stage-I weights are
# still the ones in the Stage-I folder (a folder with weights is never trained again).
for j in "${joblist[@]}"; do
  read -r t row _ init seed _ <<< "$j"
  d="$out/$t/$row/seed$seed" i="$out/$t/$init/seed$seed"
  if [[ $init != - && -f $d/report.json && ! -f $d/restored.txt && -f $i/ckpt/pretrain_final.pt ]]; then
    record_init "$d" "$init" "$i"
  fi
done
# Runs finished here before they were archived go in first, then the archive fills the gaps.
while IFS= read -r r; do
  rel=${r#"$out"/}
  IFS=/ read -r t row seed_dir _ <<< "$rel"
  archive_run "$t" "$row" "${seed_dir#seed}"
done < <(find "$out" -mindepth 4 -maxdepth 4 -name report.json -path '*/seed*/report.json' -not -path "$archive/*" | sort)
restore_runs

if [[ $report_only == 0 ]]; then
  tasks_needed=()
  for j in "${joblist[@]}"; do read -r t _ <<< "$j"; tasks_needed+=("$t"); done
  domains=()
  for t in $(printf '%s\n' "${tasks_needed[@]}" | sort -u); do domains+=("${task_src[$t]}" "${task_tgt[$t]}"); done
  for d in $(printf '%s\n' "${domains[@]}" | sort -u); do
    echo "== simulating $d into $data/$(folder_of "$d") (frames already there are kept)"
    simulate_domain "$d"
  done
  run_jobs "${joblist[@]}"
fi

reading=()
[[ -f results/paper_tables_reading.md && $quick == 0 ]] && reading=(--reading results/paper_tables_reading.md)
# The report comes from the build, not from the frozen copy: it only reads the runs, and what a newer
# report says (the paired t verdict) must not wait for a refreeze, which would change the binary
# that trains. Without LD_LIBRARY_PATH, which points at the frozen libraries.
report_bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
[[ -x $report_bin ]] || report_bin=$bin
env -u LD_LIBRARY_PATH "$report_bin" paper-tables --spec configs/paper/paper_tables.json --runs "$out" --out "$report" \
  "${reading[@]}" > /dev/null
echo "report: $report.md / $report.json"
