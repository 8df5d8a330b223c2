# Sourced by the pilot scripts (schedule_pilot.sh, variant_pilot.sh, seed_split_pilot.sh), which train rows of the
# benchmark's main task again with the benchmark's frozen binary, one run folder per row and seed
# (<out>/<row>/seed<k>), and keep each finished run's record in results/.

# pilot_config_of CFG ROW: the row's config under CFG (Table 4's and Table 6's rows sit in subfolders).
pilot_config_of() {
  local d
  for d in "" table4/ table6/; do [[ -f $1/$d$2.json ]] && { echo "$1/$d$2.json"; return; }; done
}

# pilot_init_of ROW: the Stage-I row a row of the main task starts from, as scripts/paper_tables.sh
# starts it; - for a Stage-I row.
pilot_init_of() {
  case "$1" in
    source_ros|source_only|oracle|sn) echo - ;;
    f_al|rg_al) echo source_only ;;
    *) echo source_ros ;;
  esac
}

# pilot_train BIN THREADS CONFIG DIR ARGS...: one run into DIR, going on from its last checkpoint
# if it has one; one process per folder, even when a pilot is started twice.
pilot_train() {
  local bin=$1 threads=$2 config=$3 dir=$4 resume=()
  shift 4
  mkdir -p "$dir"
  [[ -f $dir/ckpt/latest.txt ]] && resume=(--resume)
  flock -n "$dir/.lock" "$bin" --threads "$threads" train --config "$config" --output "$dir" --no-progress \
    "$@" "${resume[@]}" >> "$dir/stdout.txt" 2>&1
}

# pilot_run_all OUT JOBS RUN_ONE "row seed"...: the runs, JOBS at a time, each by `RUN_ONE row seed`;
# one counts as done when OUT/<row>/seed<k>/report.json exists.
pilot_run_all() {
  local out=$1 jobs=$2 run_one=$3 start j r k
  shift 3
  start=$(date +%s)
  for j in "$@"; do
    while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; done
    read -r r k <<< "$j"
    ( if "$run_one" "$r" "$k" && [[ -f $out/$r/seed$k/report.json ]]; then s=ok; else s="FAILED (see $out/$r/seed$k/stdout.txt)"; fi
      echo "   $r/seed$k: $s after $(($(date +%s) - start)) s" ) &
  done
  wait
}

# pilot_record OUT RECORD REVISION ROW SEED: a finished run's report and gzipped step records into
# RECORD/<row>/seed<k>/, with the first line of REVISION (the frozen binary's revision file).
pilot_record() {
  local d="$1/$4/seed$5" rec="$2/$4/seed$5"
  [[ -f $d/report.json ]] || return 0
  mkdir -p "$rec"
  cp "$d/report.json" "$rec/"
  gzip -9 -c "$d/metrics.jsonl" > "$rec/metrics.jsonl.gz"
  head -n 1 "$3" > "$rec/REVISION"
}

# pilot_box_errors EVAL_BIN THREADS GT RUN JSON: the vertical fit of RUN's final model (`stal3d eval`
# of its final predictions on GT's val split, Car) into JSON; nothing when JSON exists or the run
# kept no predictions.
pilot_box_errors() {
  local bin=$1 threads=$2 gt=$3 run=$4 json=$5 e
  [[ -f $run/report.json && ! -f $json ]] || return 0
  e=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["final"]["name"])' "$run/report.json")
  [[ -d $run/eval/$e/data ]] || return 0
  env -u LD_LIBRARY_PATH "$bin" --threads "$threads" eval --gt "$gt" --split val --pred "$run/eval/$e/data" \
    --classes Car --json "$json" > /dev/null
}

# pilot_curves BIN PNG NAME --run name=dir ...: the runs' Car AP_3D at every evaluation into PNG
# (`stal3d compare --curves`); no picture when no run is given or compare fails (NAME says so).
pilot_curves() {
  local bin=$1 png=$2 name=$3
  shift 3
  rm -f "$png"
  (($#)) || return 0
  env -u LD_LIBRARY_PATH "$bin" compare "$@" --curves "$png" --curve-class Car > /dev/null ||
    echo "$name: no curves in $png (stal3d compare failed)" >&2
}
