#!/usr/bin/env bash
# Where does a Stage-II row's spread over seeds come from (issue 18: the headline's seed sd must be
# at most 2 AP_3D)? A seed k of the benchmark draws three things at once: the Stage-I weights the row
# starts from, the Stage-II weights' draws (the domain classifier's initial weights, RoI sampling)
# and the Stage-II data streams (batch order, augmentations, point shuffles). This pilot holds the
# start fixed (the benchmark's Source w/ ROS weights of one seed) and trains the row again on a grid
# of (seed, data_seed) pairs: the pairs with one seed and several data seeds show the data streams'
# spread, those with one data seed and several seeds the weights' draws'. Set against the
# benchmark's own spread over seeds 0-2 (all three varied), it says how much of that spread is
# which.
#
# The runs use the build's binary frozen into <out>/bin at the first start (the benchmark's own
# binary predates data_seed); the pair (seed S, data_seed S) from seed S's start repeats the
# benchmark's run of seed S, which checks that the two binaries train alike. Writes
# results/seed_split_pilot_<row>.{md,json}; the runs' reports and step records go to
# results/seed_split_pilot/<row>/seed<k>_data<d>/. Resumable: a finished run is kept, a killed one
# goes on from its last checkpoint.
#
# Environment: STAL3D_PAPER_OUT / STAL3D_PAPER_DATA / STAL3D_PAPER_ARCHIVE (the benchmark's, as
# scripts/paper_tables.sh), STAL3D_PILOT_OUT (output/seed_split_pilot), STAL3D_PILOT_RESULTS
# (results). FRS k 0.20 (ST + BS-AL): about 25 minutes per run on one core.
#
#   scripts/seed_split_pilot.sh [--row frs_k020] [--start-seed 0] [--pairs 0:0,0:1,0:2,0:3,1:0,2:0]
#                               [--jobs 2] [--threads 1] [--report-only]
set -euo pipefail
cd "$(dirname "$0")/.."

# All in one function, which bash reads whole before it runs: editing this file while a pilot runs
# changes nothing in it.
main() {

row=frs_k020 start_seed=0 pairs=0:0,0:1,0:2,0:3,1:0,2:0 jobs=2 threads=1 report_only=0
while (($#)); do
  case "$1" in
    --row) row="$2"; shift ;;
    --start-seed) start_seed="$2"; shift ;;
    --pairs) pairs="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --report-only) report_only=1 ;;
    *) echo "usage: scripts/seed_split_pilot.sh [--row ROW] [--start-seed S] [--pairs seed:data,...]" \
            "[--jobs J] [--threads T] [--report-only]" >&2; exit 2 ;;
  esac
  shift
done
[[ $start_seed =~ ^[0-9]+$ ]] || { echo "seed_split_pilot: --start-seed must be a seed (0, 1, ...), got '$start_seed'" >&2; exit 2; }
[[ $pairs =~ ^[0-9]+:[0-9]+(,[0-9]+:[0-9]+)*$ ]] ||
  { echo "seed_split_pilot: --pairs must be seed:data_seed pairs separated by commas (0:0,0:1), got '$pairs'" >&2; exit 2; }
task=waymo_to_kitti_rain
bench="${STAL3D_PAPER_OUT:-output/paper}"
data="${STAL3D_PAPER_DATA:-data/paper}"
cfg=configs/experiments/paper
results="${STAL3D_PILOT_RESULTS:-results}"
out="${STAL3D_PILOT_OUT:-output/seed_split_pilot}/$row/start$start_seed"
record="$results/seed_split_pilot/$row/start$start_seed"
archive="${STAL3D_PAPER_ARCHIVE:-results/paper_runs}"
source scripts/lib/pilot_runs.sh
config=$(pilot_config_of "$cfg" "$row" || true)
[[ -n $config ]] || { echo "seed_split_pilot: no config for row '$row' in $cfg" >&2; exit 2; }
init=$(pilot_init_of "$row")
[[ $init != - ]] || { echo "seed_split_pilot: '$row' is a Stage-I row: it has no start to hold fixed" >&2; exit 2; }
# (Not named "start": pilot_run_all has a local of that name, and run_one, which it calls, would see it.)
start_ckpt="$bench/$task/$init/seed$start_seed/ckpt/pretrain_final.pt"
[[ -f $start_ckpt ]] || { echo "seed_split_pilot: $start_ckpt missing: the benchmark's $init weights of seed $start_seed" >&2; exit 1; }
IFS=, read -r -a pair_arr <<< "$pairs"
# Each pair's run folder name under <out>/<row>/seed...: "<seed>_data<data_seed>".
names=()
for p in "${pair_arr[@]}"; do names+=("${p%%:*}_data${p##*:}"); done

run_one() {  # row "<seed>_data<data>"
  local k=${2%%_data*} d=${2##*_data} dir="$out/$1/seed$2"
  [[ -f $dir/report.json ]] && return 0
  pilot_train "$bin" "$threads" "$config" "$dir" --overlay "$cfg/tasks/$task.json" \
    --set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti_rain" \
    --set "seed=$k" --set "data_seed=$d" --set "adapt.init_checkpoint=$start_ckpt"
}

if ((!report_only)); then
  mkdir -p "$out"
  source scripts/lib/freeze_binaries.sh
  use_frozen_binaries "$out"
  todo=()
  for k in "${names[@]}"; do
    [[ -f $out/$row/seed$k/report.json ]] || todo+=("$row $k")
  done
  echo "== $row from $init seed $start_seed: ${#todo[@]} run(s) to do, $jobs at a time, $threads thread(s) each"
  ((${#todo[@]})) && pilot_run_all "$out" "$jobs" run_one "${todo[@]}"
  for k in "${names[@]}"; do pilot_record "$out" "$record" "$out/bin/REVISION" "$row" "$k"; done
fi

eval_bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
[[ -x $eval_bin ]] || scripts/setup.sh
mkdir -p "$results" "$out/box_errors"
# Each run's vertical fit, from its final predictions on disk (the benchmark's restored runs kept none).
for k in "${names[@]}"; do
  pilot_box_errors "$eval_bin" "$threads" "$data/sim_kitti_rain" "$out/$row/seed$k" "$out/box_errors/seed$k.json"
done
# The runs' Car AP_3D at every evaluation, the benchmark's seeds beside them (`stal3d compare --curves`).
curves=()
for k in "${names[@]}"; do
  [[ -f $out/$row/seed$k/metrics.jsonl ]] && curves+=(--run "seed${k}=$out/$row/seed$k")
done
for k in 0 1 2; do
  # The start's own seed is the pair (S, S) again, drawn already.
  [[ $k == "$start_seed" && -f $out/$row/seed${k}_data$k/metrics.jsonl ]] && continue
  [[ -f $bench/$task/$row/seed$k/metrics.jsonl ]] && curves+=(--run "benchmark seed$k=$bench/$task/$row/seed$k")
done
pilot_curves "$eval_bin" "$results/seed_split_pilot_$row.png" seed_split_pilot "${curves[@]}"
python3 - "$row" "$init" "$start_seed" "$pairs" "$bench/$task" "$archive/$task" "$out" "$record" \
  "$results/seed_split_pilot_$row" "$out/box_errors" <<'PY'
import gzip, json, os, statistics, sys
row, init, start_seed, pairs, bench, archive, pilot, record, stem, boxes = sys.argv[1:]
start_seed = int(start_seed)
pairs = [tuple(int(x) for x in p.split(":")) for p in pairs.split(",")]

def open_records(places):
    for p in places:
        if os.path.exists(os.path.join(p, "report.json")):
            rep = json.load(open(os.path.join(p, "report.json")))
            m = os.path.join(p, "metrics.jsonl")
            lines = open(m) if os.path.exists(m) else \
                gzip.open(os.path.join(p, "metrics.jsonl.gz"), "rt") if os.path.exists(os.path.join(p, "metrics.jsonl.gz")) else []
            evals = []
            for line in lines:
                r = json.loads(line)
                if r.get("kind") == "eval" and r.get("stage") == "adapt":
                    evals.append((r["epoch"], r["ap/Car_3d_moderate_r40"]))
            car = rep["final"]["ap"]["Car"]
            return {"bev": car["bev"], "3d": car["3d"], "minutes": rep.get("compute", {}).get("total_s", 0) / 60,
                    "curve_3d": evals}
    return None

def pilot_run(k, d):
    name = f"seed{k}_data{d}"
    got = open_records([os.path.join(pilot, row, name), os.path.join(record, row, name)])
    bx = os.path.join(boxes, f"{name}.json")
    if got and os.path.exists(bx):
        b = json.load(open(bx))["boxes"]["Car"]
        got.update({key: b.get(key) for key in ("vertical_miss_share", "vertical_miss", "footprint_07", "abs_dz", "dz")})
    return got

def bench_run(k):
    return open_records([os.path.join(bench, row, f"seed{k}"), os.path.join(archive, row, f"seed{k}")])

def summary(v):
    return {"n": len(v), "mean": statistics.mean(v) if v else None, "sd": statistics.stdev(v) if len(v) > 1 else None,
            "range": (max(v) - min(v)) if v else None, "values": v}

def ms(s):
    if not s["n"]:
        return "-"
    return f"{s['mean']:.2f}" + ("" if s["sd"] is None else f" ± {s['sd']:.2f}") + f" (n={s['n']})"

runs = {(k, d): pilot_run(k, d) for k, d in pairs}
bench_runs = {k: bench_run(k) for k in (0, 1, 2)}
# The arms: one seed, several data seeds (the data streams vary); one data seed, several seeds (the
# weights' draws vary). Each arm is the largest such set of the grid that holds the start's own pair.
data_arm = [(k, d) for k, d in pairs if k == start_seed and runs[(k, d)]]
weight_arm = [(k, d) for k, d in pairs if d == start_seed and runs[(k, d)]]
arms = {
    "data streams vary (seed fixed)": summary([runs[p]["3d"] for p in data_arm]),
    "weights' draws vary (data seed fixed)": summary([runs[p]["3d"] for p in weight_arm]),
    "benchmark: all varied (start, weights, data), seeds 0-2": summary([b["3d"] for b in bench_runs.values() if b]),
}
same = runs.get((start_seed, start_seed))
repeat = bench_runs.get(start_seed) if start_seed in bench_runs else bench_run(start_seed)

md = [f"# Where Stage II's spread over seeds comes from: {row} (issue 18)", "",
      f"Written by `scripts/seed_split_pilot.sh --row {row} --start-seed {start_seed} --pairs "
      f"{','.join(f'{k}:{d}' for k, d in pairs)}`. Simulated Waymo -> KITTI-rain, Car moderate R40 on the 412 val "
      f"frames, the final model of each run. Every run starts from the benchmark's {init} weights of seed "
      f"{start_seed}; `seed` draws the Stage-II weights' draws (the domain classifier's initial weights, the IoU "
      "stage's RoI sampling), `data_seed` the data streams (batch order, augmentations, point shuffles). The runs use "
      "the build's binary frozen at the pilot's start (REVISION in the records); the benchmark's runs its own.", "",
      "| seed | data_seed | AP_BEV | AP_3D | AP_3D after Stage-II epochs 2, 4, ... | vertical misses | "
      "centre height error, mean / mean abs (m) | minutes |", "|---|---|---|---|---|---|---|---|"]
for (k, d), r in runs.items():
    if r is None:
        md.append(f"| {k} | {d} | not run | | | | | |")
        continue
    curve = ", ".join(f"{a:.1f}" for _, a in r["curve_3d"])
    vm = "-" if r.get("vertical_miss_share") is None else \
        f"{100 * r['vertical_miss_share']:.1f} % ({r['vertical_miss']} of {r['footprint_07']})"
    dz = "-" if r.get("abs_dz") is None else f"{r['dz']:+.3f} / {r['abs_dz']:.3f}"
    md.append(f"| {k} | {d} | {r['bev']:.2f} | {r['3d']:.2f} | {curve} | {vm} | {dz} | {r['minutes']:.1f} |")
md += ["", "| what varies | AP_3D mean ± sd | range |", "|---|---|---|"]
for name, s in arms.items():
    rng = "-" if s["range"] is None else f"{s['range']:.2f}"
    md.append(f"| {name} | {ms(s)} | {rng} |")
if same and repeat:
    md += ["", f"The pair ({start_seed}, {start_seed}) repeats the benchmark's run of seed {start_seed}: AP_3D "
               f"{same['3d']:.2f} here, {repeat['3d']:.2f} there (AP_BEV {same['bev']:.2f} and {repeat['bev']:.2f})."]
if os.path.exists(stem + ".png"):
    md += ["", f"Curves: `{stem}.png` (Car AP_3D at each evaluation, the benchmark's seeds beside the pilot's runs)."]
md.append("")
result = {"task": "waymo_to_kitti_rain", "class": "Car", "row": row, "start": {"row": init, "seed": start_seed},
          "runs": [{"seed": k, "data_seed": d, **(runs[(k, d)] or {"missing": True})} for k, d in pairs],
          "arms": arms, "benchmark": {str(k): v for k, v in bench_runs.items()}}
for ext, text in (("json", json.dumps(result, indent=2)), ("md", "\n".join(md) + "\n")):
    with open(f"{stem}.{ext}.tmp", "w") as f:
        f.write(text)
    os.replace(f"{stem}.{ext}.tmp", f"{stem}.{ext}")
print(f"wrote {stem}.md and {stem}.json")
PY
}
# On one line: bash reads the file on from where it stopped once main returns, and an edit made
# meanwhile would put that place in the middle of another line.
main "$@"; exit
