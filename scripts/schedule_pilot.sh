#!/usr/bin/env bash
# Does a longer Stage II make the benchmark's runs stabler (issue 18: the headline's seed sd must be
# at most 2 AP_3D)? Trains rows of the main task (simulated Waymo -> KITTI-rain) again with
# adapt.epochs N (the paper's 30 against the benchmark's 12), each seed from the benchmark's own
# Source w/ ROS weights of that seed and with the benchmark's frozen binary, so a pilot run differs
# from its benchmark run in the schedule alone. Then, for both schedules, every evaluation of every
# run (Car AP_BEV / AP_3D moderate R40 from metrics.jsonl; where the predictions are on disk, the
# matched boxes' centre height error from `stal3d eval`), the final figures' mean +- sd over the
# seeds, the paired final differences, and how much a run's AP_3D moves from one evaluation to the
# next late in the schedule. Writes results/schedule_pilot_ep<N>.{md,json}; the pilot runs' metrics
# go to results/schedule_pilot/ep<N>/<row>/seed<k>/. Resumable: a finished run is kept, a killed
# one goes on from its last checkpoint.
#
# Environment: STAL3D_PAPER_OUT / STAL3D_PAPER_DATA / STAL3D_PAPER_ARCHIVE (the benchmark's, as
# scripts/paper_tables.sh), STAL3D_PILOT_OUT (output/schedule_pilot), STAL3D_PILOT_RESULTS (results).
# Needs the benchmark's runs in output/paper (scripts/paper_tables.sh --tables 3 --tasks
# waymo_to_kitti_rain). ST at 30 epochs: about 25 minutes per seed on one core.
#
#   scripts/schedule_pilot.sh [--rows st] [--epochs 30] [--seed-list 0,1,2] [--jobs 2] [--threads 1]
#                             [--report-only]
set -euo pipefail
cd "$(dirname "$0")/.."

# All in one function, which bash reads whole before it runs: editing this file while a pilot of
# hours runs changes nothing in it.
main() {

rows=st epochs=30 seeds=0,1,2 jobs=2 threads=1 report_only=0
while (($#)); do
  case "$1" in
    --rows) rows="$2"; shift ;;
    --epochs) epochs="$2"; shift ;;
    --seed-list) seeds="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --report-only) report_only=1 ;;
    *) echo "usage: scripts/schedule_pilot.sh [--rows r1,r2] [--epochs N] [--seed-list s1,s2] [--jobs J]" \
            "[--threads T] [--report-only]" >&2; exit 2 ;;
  esac
  shift
done
[[ $epochs =~ ^[1-9][0-9]*$ ]] || { echo "schedule_pilot: --epochs must be a positive integer, got '$epochs'" >&2; exit 2; }
task=waymo_to_kitti_rain
bench="${STAL3D_PAPER_OUT:-output/paper}"
data="${STAL3D_PAPER_DATA:-data/paper}"
cfg=configs/experiments/paper
results="${STAL3D_PILOT_RESULTS:-results}"
out="${STAL3D_PILOT_OUT:-output/schedule_pilot}/ep$epochs"
record="$results/schedule_pilot/ep$epochs"
archive="${STAL3D_PAPER_ARCHIVE:-results/paper_runs}"
frozen="$bench/bin/stal3d"
eval_bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
[[ -x $frozen ]] || { echo "schedule_pilot: $frozen missing: the benchmark's binary (run scripts/paper_tables.sh first)" >&2; exit 1; }
[[ -x $eval_bin ]] || scripts/setup.sh
# No LD_LIBRARY_PATH: each binary finds its own libraries first (RUNPATH $ORIGIN, scripts/lib/freeze_binaries.sh),
# and the evaluations below need the build's, which know the centre height error.
IFS=, read -r -a row_arr <<< "$rows"
IFS=, read -r -a seed_arr <<< "$seeds"
source scripts/lib/pilot_runs.sh
for r in "${row_arr[@]}"; do
  [[ -n $(pilot_config_of "$cfg" "$r") ]] || { echo "schedule_pilot: no config for row '$r' in $cfg" >&2; exit 2; }
done

run_one() {  # row seed
  local r=$1 k=$2 dir="$out/$1/seed$2"
  [[ -f $dir/report.json ]] && return 0
  local init="$bench/$task/source_ros/seed$k/ckpt/pretrain_final.pt"
  [[ -f $init ]] || { echo "schedule_pilot: $init missing (scripts/paper_tables.sh --tables 3 --tasks $task --seed-list $k)" >&2; return 1; }
  pilot_train "$frozen" "$threads" "$(pilot_config_of "$cfg" "$r")" "$dir" \
    --overlay "$cfg/tasks/$task.json" --set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti_rain" \
    --set "seed=$k" --set "adapt.epochs=$epochs" --set "adapt.init_checkpoint=$init"
}

if ((!report_only)); then
  todo=()
  for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
    [[ -f $out/$r/seed$k/report.json ]] || todo+=("$r $k")
  done; done
  echo "== $((${#todo[@]})) pilot run(s) to do, $jobs at a time, $threads thread(s) each, adapt.epochs $epochs"
  ((${#todo[@]})) && pilot_run_all "$out" "$jobs" run_one "${todo[@]}"
  for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
    pilot_record "$out" "$record" "$bench/bin/REVISION" "$r" "$k"
  done; done
fi

# The centre height error of every evaluation whose predictions are on disk (both schedules).
boxes="$out/box_errors"
mkdir -p "$boxes" "$results"
for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
  for run in "$out/$r/seed$k" "$bench/$task/$r/seed$k"; do
    for e in "$run"/eval/*/; do
      [[ -d $e/data ]] || continue
      tag=$(tr / _ <<< "${run}_$(basename "$e")")
      [[ -f $boxes/$tag.json ]] && continue
      "$eval_bin" --threads "$threads" eval --gt "$data/sim_kitti_rain" --split val --pred "$e/data" --classes Car \
        --json "$boxes/$tag.json" > /dev/null
    done
  done
done; done

python3 - "$epochs" "$bench/$task" "$out" "$boxes" "$archive/$task" "$results/schedule_pilot_ep$epochs" \
  "$rows" "$seeds" <<'PY'
import gzip, json, math, os, statistics, sys
epochs, bench, pilot, boxes, archive, stem, rows, seeds = sys.argv[1:]
rows, seeds = rows.split(","), [int(s) for s in seeds.split(",")]

def records(run_dir, archived):
    for path in (os.path.join(run_dir, "metrics.jsonl"), os.path.join(archived, "metrics.jsonl.gz")):
        if os.path.exists(path):
            opener = gzip.open if path.endswith(".gz") else open
            with opener(path, "rt") as f:
                return [json.loads(l) for l in f if l.strip()]
    return None

def vertical_fit(run_dir, name):
    tag = run_dir.replace("/", "_") + "_" + name
    p = os.path.join(boxes, tag + ".json")
    if not os.path.exists(p):
        return None
    b = json.load(open(p)).get("boxes", {}).get("Car", {})
    return b.get("abs_dz"), b.get("vertical_miss_share")

def trajectory(run_dir, archived):
    recs = records(run_dir, archived)
    if recs is None:
        return None
    evals = [r for r in recs if r.get("kind") == "eval" and r.get("stage") == "adapt"]
    if not evals:
        return None
    out = []
    for r in evals:
        c = vertical_fit(run_dir, r["name"])
        out.append({"epoch": r["epoch"], "name": r["name"], "bev": r["ap/Car_bev_moderate_r40"],
                    "3d": r["ap/Car_3d_moderate_r40"], "abs_dz": None if c is None else c[0],
                    "vertical_miss_share": None if c is None else c[1]})
    return out

def summary(v):
    return {"n": len(v), "mean": statistics.mean(v) if v else None,
            "sd": statistics.stdev(v) if len(v) > 1 else None}

def late_swing(t):
    # |AP_3D change| between consecutive evaluations in the last third of the schedule.
    last = t[-1]["epoch"]
    late = [e for e in t if e["epoch"] >= last * 2 / 3]
    d = [abs(b["3d"] - a["3d"]) for a, b in zip(late, late[1:])]
    return statistics.mean(d) if d else None

result = {"task": "waymo_to_kitti_rain", "class": "Car", "epochs": {"benchmark": 12, "pilot": int(epochs)}, "rows": {}}
md = [f"# A {epochs}-epoch Stage II against the benchmark's 12 (issue 18: a stabler Stage II?)", "",
      f"Written by `scripts/schedule_pilot.sh --rows {','.join(rows)} --epochs {epochs} --seed-list "
      f"{','.join(map(str, seeds))}`. Simulated Waymo -> KITTI-rain, Car moderate R40 on the 412 val frames. "
      "Each pilot run starts from the benchmark's Source w/ ROS weights of its seed and runs the benchmark's "
      "frozen binary: it differs from the benchmark's run of the same row and seed in adapt.epochs alone "
      "(the one-cycle schedule and the pseudo-label rounds every 2 epochs stretch with it).", ""]
for row in rows:
    per = {"benchmark": {}, "pilot": {}}
    for k in seeds:
        per["benchmark"][k] = trajectory(os.path.join(bench, row, f"seed{k}"), os.path.join(archive, row, f"seed{k}"))
        per["pilot"][k] = trajectory(os.path.join(pilot, row, f"seed{k}"), os.path.join(pilot, row, f"seed{k}"))
    entry = {"seeds": {}, "final": {}, "paired_final_3d": None, "start": {}}
    for k in seeds:
        rep = os.path.join(bench, "source_ros", f"seed{k}", "report.json")
        if os.path.exists(rep):
            ap = json.load(open(rep))["final"]["ap"]["Car"]
            entry["start"][str(k)] = {"bev": ap["bev"], "3d": ap["3d"]}
    if entry["start"]:
        md += [f"## {row}", "", "Start (Source w/ ROS, the weights both schedules begin from), AP_BEV / AP_3D: " +
               ", ".join(f"seed {k} {v['bev']:.2f} / {v['3d']:.2f}" for k, v in entry["start"].items()) + ".", ""]
    else:
        md += [f"## {row}", ""]
    md += ["| seed | schedule | AP_3D at each evaluation (epoch: AP) | final AP_BEV / AP_3D | "
           "mean late swing of AP_3D | centre height mean abs error, first -> final (m) | "
           "vertical misses, first -> final |", "|---|---|---|---|---|---|---|"]
    for k in seeds:
        for sched in ("benchmark", "pilot"):
            t = per[sched][k]
            if t is None:
                md.append(f"| {k} | {sched} | not run | | | | |")
                continue
            f = t[-1]
            dz = [e["abs_dz"] for e in t if e["abs_dz"] is not None]
            vm = [e["vertical_miss_share"] for e in t if e["vertical_miss_share"] is not None]
            sw = late_swing(t)
            entry["seeds"].setdefault(str(k), {})[sched] = {"evals": t, "late_swing_3d": sw}
            traj = " ".join(f"{e['epoch']}: {e['3d']:.1f}" for e in t)
            md.append(f"| {k} | {sched} ({t[-1]['epoch']} ep) | {traj} | {f['bev']:.2f} / {f['3d']:.2f} | "
                      f"{'-' if sw is None else f'{sw:.2f}'} | "
                      f"{'-' if not dz else f'{dz[0]:.3f} -> {dz[-1]:.3f}'} | "
                      f"{'-' if not vm else f'{vm[0]:.0%} -> {vm[-1]:.0%}'} |")
    for sched in ("benchmark", "pilot"):
        v3 = [per[sched][k][-1]["3d"] for k in seeds if per[sched][k]]
        vb = [per[sched][k][-1]["bev"] for k in seeds if per[sched][k]]
        sw = [s for s in (entry["seeds"][str(k)][sched]["late_swing_3d"] for k in seeds if per[sched][k]) if s is not None]
        entry["final"][sched] = {"3d": summary(v3), "bev": summary(vb),
                                 "late_swing_3d": statistics.mean(sw) if sw else None}
    paired = [per["pilot"][k][-1]["3d"] - per["benchmark"][k][-1]["3d"] for k in seeds if per["pilot"][k] and per["benchmark"][k]]
    entry["paired_final_3d"] = {"diffs": paired, **summary(paired)}
    md += ["", "| schedule | final AP_BEV mean ± sd | final AP_3D mean ± sd | mean late swing of AP_3D |", "|---|---|---|---|"]
    for sched in ("benchmark", "pilot"):
        F = entry["final"][sched]
        def ms(s):
            if not s["n"]:
                return "-"
            return f"{s['mean']:.2f}" + ("" if s["sd"] is None else f" ± {s['sd']:.2f}") + f" (n={s['n']})"
        swing = "-" if F["late_swing_3d"] is None else f"{F['late_swing_3d']:.2f}"
        md.append(f"| {sched} | {ms(F['bev'])} | {ms(F['3d'])} | {swing} |")
    if paired:
        md += ["", f"Paired final AP_3D, pilot - benchmark: {', '.join(f'{d:+.2f}' for d in paired)}"
               f" (mean {statistics.mean(paired):+.2f})."]
    md.append("")
    result["rows"][row] = entry
# Over every evaluation whose predictions are on disk: does AP_3D follow the centre height error?
points = [(e["abs_dz"], e["3d"], e["bev"]) for row in result["rows"].values() for sd in row["seeds"].values()
          for sched in sd.values() for e in sched["evals"] if e["abs_dz"] is not None]
def pearson(a, b):
    ma, mb = statistics.mean(a), statistics.mean(b)
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    saa, sbb = sum((x - ma) ** 2 for x in a), sum((y - mb) ** 2 for y in b)
    return sab / math.sqrt(saa * sbb) if saa > 0 and sbb > 0 else None
# Within a run too: each run's evaluations as deviations from that run's own means, pooled (runs
# with fewer than 3 such evaluations left out), so a row's level does not make the correlation.
def within_runs(key):
    out = []
    for row in result["rows"].values():
        for sd in row["seeds"].values():
            for sched in sd.values():
                pts = [(e[key], e["3d"]) for e in sched["evals"] if e[key] is not None]
                if len(pts) >= 3:
                    mx, my = statistics.mean(p[0] for p in pts), statistics.mean(p[1] for p in pts)
                    out += [(x - mx, y - my) for x, y in pts]
    return out
within, within_vm = within_runs("abs_dz"), within_runs("vertical_miss_share")
result["centre_height_vs_ap"] = {"n": len(points), "n_within_runs": len(within)}
fmt = lambda r: "-" if r is None else f"{r:+.2f}"
if len(points) >= 3:
    r3 = pearson([p[0] for p in points], [p[1] for p in points])
    rb = pearson([p[0] for p in points], [p[2] for p in points])
    rw = pearson([p[0] for p in within], [p[1] for p in within]) if len(within) >= 3 else None
    rv = pearson([p[0] for p in within_vm], [p[1] for p in within_vm]) if len(within_vm) >= 3 else None
    result["centre_height_vs_ap"].update({"r_3d": r3, "r_bev": rb, "r_3d_within_runs": rw,
                                          "vertical_miss_share_r_3d_within_runs": rv})
    md += [f"Over the {len(points)} evaluations with predictions on disk, the correlation of the centre height's "
           f"mean |error| with AP_3D is {fmt(r3)}, with AP_BEV {fmt(rb)}; within runs (each run's evaluations "
           f"about its own means, {len(within)} of them) with AP_3D {fmt(rw)}. The share of vertical misses "
           f"(matches whose footprint reaches BEV IoU 0.7 and whose 3-D IoU does not, which only the height can "
           f"cause) correlates with AP_3D within runs by {fmt(rv)}.", ""]
md += ["Late swing: the mean |change| of AP_3D between consecutive evaluations (2 epochs apart) in the last "
       "third of the schedule: how far the figure a run ends on could have been from the one two epochs "
       "earlier. Centre height error: `stal3d eval` on the predictions of the evaluation (matched at BEV IoU "
       "0.5), where they are on disk; an archived run keeps none.", ""]
tmp = stem + ".json.tmp"
with open(tmp, "w") as f:
    json.dump(result, f, indent=2)
os.replace(tmp, stem + ".json")
with open(stem + ".md.tmp", "w") as f:
    f.write("\n".join(md) + "\n")
os.replace(stem + ".md.tmp", stem + ".md")
print(f"wrote {stem}.md and {stem}.json")
PY
}
# On one line: bash reads the file on from where it stopped once main returns, and an edit made
# meanwhile would put that place in the middle of another line.
main "$@"; exit
