#!/usr/bin/env bash
# Would another setting make the benchmark's runs stabler (issue 18: the headline's seed sd must be
# at most 2 AP_3D)? The benchmark's AP_3D noise is the boxes' vertical fit: the share of matches
# whose footprint reaches BEV IoU 0.7 and whose 3-D IoU does not follows AP_3D within runs at -0.91
# (results/schedule_pilot_ep30.md). This pilot trains rows of the main task (simulated
# Waymo -> KITTI-rain) again with a variant: config overrides (`--set key=value`, as `stal3d train`
# takes them: another model, a longer Stage I), with the benchmark's frozen binary and configs, so a
# pilot run differs from its benchmark run in those overrides alone. Stage-I rows train from
# scratch; a Stage-II row starts from the variant's own Stage-I weights of its seed (so list those
# rows too), or with `--start-from benchmark` from the benchmark's Stage-I weights of its seed, for a
# variant that leaves Stage I as it is (more target frames, a Stage-II setting). Then, for the
# variant and the benchmark, each seed's final Car AP_BEV / AP_3D (moderate R40), the final
# predictions' vertical fit from the build's `stal3d eval` (vertical misses, centre height error),
# a Stage-II run's last pseudo-label bank (Car precision / recall against the labels), mean +- sd
# over the seeds, the paired variant - benchmark differences, and the minutes each run took. Writes results/variant_pilot_<variant>.{md,json}; the pilot runs' reports
# and metrics go to results/variant_pilot/<variant>/<row>/seed<k>/. Resumable: a finished run is
# kept, a killed one goes on from its last checkpoint; a variant's overrides are kept in
# <out>/<variant>/overrides.txt and a second start with other ones is refused.
#
# Environment: STAL3D_PAPER_OUT / STAL3D_PAPER_DATA / STAL3D_PAPER_ARCHIVE (the benchmark's, as
# scripts/paper_tables.sh), STAL3D_PILOT_OUT (output/variant_pilot), STAL3D_PILOT_RESULTS (results).
# Source w/ ROS with 0.1 m tall voxels (--set model=configs/models/second_iou_bench_z01.json): about
# 12 minutes per seed on one core.
#
# A variant with another target folder (`--set target.set.root=DIR`) is evaluated on DIR's val split.
#
#   scripts/variant_pilot.sh --variant NAME --set key=value [--set ...] [--rows source_ros]
#                            [--seed-list 0,1,2] [--start-from variant|benchmark] [--jobs 2]
#                            [--threads 1] [--report-only]
set -euo pipefail
cd "$(dirname "$0")/.."

# All in one function, which bash reads whole before it runs: editing this file while a pilot runs
# changes nothing in it.
main() {

variant="" sets=() rows=source_ros seeds=0,1,2 start_from=variant start_given=0 jobs=2 threads=1 report_only=0
while (($#)); do
  case "$1" in
    --variant) variant="$2"; shift ;;
    --set) sets+=("$2"); shift ;;
    --rows) rows="$2"; shift ;;
    --seed-list) seeds="$2"; shift ;;
    --start-from) start_from="$2" start_given=1; shift ;;
    --jobs) jobs="$2"; shift ;;
    --threads) threads="$2"; shift ;;
    --report-only) report_only=1 ;;
    *) echo "usage: scripts/variant_pilot.sh --variant NAME --set key=value [--set ...] [--rows r1,r2]" \
            "[--seed-list s1,s2] [--start-from variant|benchmark] [--jobs J] [--threads T] [--report-only]" >&2; exit 2 ;;
  esac
  shift
done
[[ $variant =~ ^[A-Za-z0-9_.-]+$ ]] ||
  { echo "variant_pilot: --variant must be a name of letters, digits, '_', '.' or '-', got '$variant'" >&2; exit 2; }
[[ $start_from == variant || $start_from == benchmark ]] ||
  { echo "variant_pilot: --start-from must be 'variant' or 'benchmark', got '$start_from'" >&2; exit 2; }
for kv in "${sets[@]}"; do
  [[ $kv == ?*=?* ]] || { echo "variant_pilot: --set '$kv': expected key=value" >&2; exit 2; }
  [[ $kv != seed=* && $kv != adapt.init_checkpoint=* ]] ||
    { echo "variant_pilot: --set '$kv': the pilot sets the seed and the start itself" >&2; exit 2; }
done
task=waymo_to_kitti_rain
bench="${STAL3D_PAPER_OUT:-output/paper}"
data="${STAL3D_PAPER_DATA:-data/paper}"
cfg=configs/experiments/paper
results="${STAL3D_PILOT_RESULTS:-results}"
out="${STAL3D_PILOT_OUT:-output/variant_pilot}/$variant"
record="$results/variant_pilot/$variant"
archive="${STAL3D_PAPER_ARCHIVE:-results/paper_runs}"
frozen="$bench/bin/stal3d"
# A report of a variant's runs reads how they were started.
if ((!start_given)) && [[ -f $out/start_from.txt ]]; then start_from=$(cat "$out/start_from.txt"); fi
eval_bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
[[ -x $frozen ]] || { echo "variant_pilot: $frozen missing: the benchmark's binary (run scripts/paper_tables.sh first)" >&2; exit 1; }
[[ -x $eval_bin ]] || scripts/setup.sh
IFS=, read -r -a row_arr <<< "$rows"
IFS=, read -r -a seed_arr <<< "$seeds"
source scripts/lib/pilot_runs.sh
for r in "${row_arr[@]}"; do
  [[ -n $(pilot_config_of "$cfg" "$r") ]] || { echo "variant_pilot: no config for row '$r' in $cfg" >&2; exit 2; }
  i=$(pilot_init_of "$r")
  [[ $i == - || $start_from == benchmark || ",$rows," == *",$i,"* ]] ||
    { echo "variant_pilot: row '$r' starts from the pilot's own '$i' weights: add $i to --rows" >&2; exit 2; }
done

run_one() {  # row seed
  local r=$1 k=$2 dir="$out/$1/seed$2" init
  [[ -f $dir/report.json ]] && return 0
  init=$(pilot_init_of "$r")
  local args=(--set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti_rain" --set "seed=$k")
  # The oracle trains on the target's labelled train split (as scripts/paper_tables.sh runs it).
  [[ $r == oracle ]] && args+=(--set "source.dataset=configs/datasets/kitti_like.json" --set "source.set.root=$data/sim_kitti_rain")
  for kv in "${sets[@]}"; do args+=(--set "$kv"); done
  if [[ $init != - ]]; then
    local w="$out/$init/seed$k/ckpt/pretrain_final.pt"
    [[ $start_from == benchmark ]] && w="$bench/$task/$init/seed$k/ckpt/pretrain_final.pt"
    [[ -f $w ]] || { echo "variant_pilot: $w missing (its Stage-I run failed or was not kept)" >&2; return 1; }
    args+=(--set "adapt.init_checkpoint=$w")
  fi
  pilot_train "$frozen" "$threads" "$(pilot_config_of "$cfg" "$r")" "$dir" --overlay "$cfg/tasks/$task.json" "${args[@]}"
}

# The overrides that make the variant, one per line: a resumed pilot must not mix two variants.
overrides=$(printf '%s\n' "${sets[@]}")
if ((!report_only)); then
  ((${#sets[@]})) || { echo "variant_pilot: no --set given: the variant would be the benchmark itself" >&2; exit 2; }
  mkdir -p "$out"
  if [[ -f $out/overrides.txt ]]; then
    [[ $(cat "$out/overrides.txt") == "$overrides" ]] ||
      { echo "variant_pilot: $out was started with other overrides ($(paste -sd ' ' "$out/overrides.txt")):" \
             "give the variant another name" >&2; exit 2; }
  else
    printf '%s\n' "$overrides" > "$out/overrides.txt"
  fi
  if [[ -f $out/start_from.txt && $(cat "$out/start_from.txt") != "$start_from" ]]; then
    echo "variant_pilot: $out was started with --start-from $(cat "$out/start_from.txt"): give the variant another name" >&2; exit 2
  fi
  echo "$start_from" > "$out/start_from.txt"
  first=() second=()
  for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
    [[ -f $out/$r/seed$k/report.json ]] && continue
    if [[ $(pilot_init_of "$r") == - ]]; then first+=("$r $k"); else second+=("$r $k"); fi
  done; done
  echo "== variant $variant: $((${#first[@]} + ${#second[@]})) pilot run(s) to do, $jobs at a time, $threads thread(s) each"
  ((${#first[@]})) && pilot_run_all "$out" "$jobs" run_one "${first[@]}"
  ((${#second[@]})) && pilot_run_all "$out" "$jobs" run_one "${second[@]}"
  for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
    pilot_record "$out" "$record" "$bench/bin/REVISION" "$r" "$k"
  done; done
  if [[ -d $record ]]; then cp "$out/overrides.txt" "$out/start_from.txt" "$record/"; fi
fi

# The overrides the variant's runs were made with (a report alone reads them back), and the val split
# each side is judged on: the benchmark's target, and the variant's own where it names one.
recorded=("${sets[@]}")
[[ -f $out/overrides.txt ]] && { overrides=$(cat "$out/overrides.txt"); mapfile -t recorded < "$out/overrides.txt"; }
bench_gt="$data/sim_kitti_rain" variant_gt="$data/sim_kitti_rain"
for kv in "${recorded[@]}"; do [[ $kv == target.set.root=* ]] && variant_gt=${kv#target.set.root=}; done

# The vertical fit of each final model, pilot and benchmark, from its predictions on disk.
boxes="$out/box_errors"
mkdir -p "$boxes" "$results"
for r in "${row_arr[@]}"; do for k in "${seed_arr[@]}"; do
  for side in variant benchmark; do
    if [[ $side == variant ]]; then run="$out/$r/seed$k" gt=$variant_gt; else run="$bench/$task/$r/seed$k" gt=$bench_gt; fi
    pilot_box_errors "$eval_bin" "$threads" "$gt" "$run" "$boxes/${side}_${r}_seed$k.json"
  done
done; done

# Each Stage-II row's Car AP_3D at every evaluation, variant and benchmark seeds together
# (`stal3d compare --curves`): results/variant_pilot_<variant>_<row>.png.
for r in "${row_arr[@]}"; do
  [[ $(pilot_init_of "$r") != - ]] || continue
  curves=()
  for k in "${seed_arr[@]}"; do
    [[ -f $out/$r/seed$k/metrics.jsonl ]] && curves+=(--run "variant seed$k=$out/$r/seed$k")
    [[ -f $bench/$task/$r/seed$k/metrics.jsonl ]] && curves+=(--run "benchmark seed$k=$bench/$task/$r/seed$k")
  done
  pilot_curves "$eval_bin" "$results/variant_pilot_${variant}_$r.png" variant_pilot "${curves[@]}"
done

python3 - "$variant" "$overrides" "$bench/$task" "$out" "$boxes" "$archive/$task" "$results/variant_pilot_$variant" \
  "$rows" "$seeds" "$start_from" "$bench_gt" "$variant_gt" <<'PY'
import gzip, json, os, statistics, sys
variant, overrides, bench, pilot, boxes, archive, stem, rows, seeds, start_from, bench_gt, variant_gt = sys.argv[1:]
overrides = [o for o in overrides.split("\n") if o]
rows, seeds = rows.split(","), [int(s) for s in seeds.split(",")]

def final(side, row, k):
    run = os.path.join(pilot if side == "variant" else bench, row, f"seed{k}")
    places = [run] + ([os.path.join(archive, row, f"seed{k}")] if side == "benchmark" else [])
    rep = next((os.path.join(p, "report.json") for p in places if os.path.exists(os.path.join(p, "report.json"))), None)
    if rep is None:
        return None
    r = json.load(open(rep))
    car = r["final"]["ap"]["Car"]
    out = {"bev": car["bev"], "3d": car["3d"], "minutes": r.get("compute", {}).get("total_s", 0) / 60,
           "vertical_miss_share": None, "abs_dz": None, "footprint_07": None, "vertical_miss": None,
           "bank_precision": None, "bank_recall": None}
    # The last pseudo-label round's Car bank against the target's labels (Stage-II runs keep it).
    steps = next((p for p in (os.path.join(q, n) for q in places for n in ("metrics.jsonl", "metrics.jsonl.gz"))
                  if os.path.exists(p)), None)
    if steps:
        with (gzip.open(steps, "rt") if steps.endswith(".gz") else open(steps)) as f:
            rounds = [json.loads(l) for l in f if '"round"' in l]
        rounds = [x for x in rounds if x.get("kind") == "round"]
        if rounds:
            q = rounds[-1]["details"]["quality"]["Car"]
            out["bank_precision"], out["bank_recall"] = q["precision"], q["recall"]
    bx = os.path.join(boxes, f"{side}_{row}_seed{k}.json")
    if os.path.exists(bx):
        b = json.load(open(bx))["boxes"]["Car"]
        for key in ("vertical_miss_share", "abs_dz", "footprint_07", "vertical_miss"):
            out[key] = b.get(key)
    return out

def summary(v):
    v = [x for x in v if x is not None]
    return {"n": len(v), "mean": statistics.mean(v) if v else None, "sd": statistics.stdev(v) if len(v) > 1 else None}

def ms(s, pct=False, digits=2):
    if not s["n"]:
        return "-"
    f = (lambda x: f"{100 * x:.1f} %") if pct else (lambda x: f"{x:.{digits}f}")
    return f(s["mean"]) + ("" if s["sd"] is None else f" ± {f(s['sd'])}") + f" (n={s['n']})"

result = {"task": "waymo_to_kitti_rain", "class": "Car", "variant": variant, "overrides": overrides, "rows": {}}
sets = " ".join(f"--set {o}" for o in overrides)
def val_frames(root):
    path = os.path.join(root, "ImageSets", "val.txt")
    return sum(1 for line in open(path) if line.strip()) if os.path.exists(path) else None

def same_val(a, b):
    paths = [os.path.join(r, "ImageSets", "val.txt") for r in (a, b)]
    return all(os.path.exists(p) for p in paths) and open(paths[0]).read() == open(paths[1]).read()

result["start_from"] = start_from
result["val"] = {"benchmark": {"root": bench_gt, "frames": val_frames(bench_gt)},
                 "variant": {"root": variant_gt, "frames": val_frames(variant_gt)}}
if variant_gt == bench_gt:
    val = f"on the target's {val_frames(bench_gt)} val frames"
elif same_val(bench_gt, variant_gt):
    val = (f"on the {val_frames(bench_gt)} val frames of each side's target, the same frame ids in both "
           f"(`{bench_gt}`, `{variant_gt}`)")
else:
    val = (f"on each side's own val split: the benchmark's {val_frames(bench_gt)} frames of `{bench_gt}`, the "
           f"variant's {val_frames(variant_gt)} of `{variant_gt}`")
start = ("from the benchmark's Stage-I weights of the same seed, so each pair shares its start" if start_from == "benchmark"
         else "from the variant's own Stage-I weights of the same seed")
md = [f"# The benchmark's rows in a variant: {variant} (issue 18: stabler runs?)", "",
      f"Written by `scripts/variant_pilot.sh --variant {variant} {sets} --rows {','.join(rows)} --seed-list "
      f"{','.join(map(str, seeds))}" + (" --start-from benchmark" if start_from == "benchmark" else "") +
      f"`. Simulated Waymo -> KITTI-rain, Car moderate R40 {val}, "
      "the final model of each run. A pilot run uses the benchmark's frozen binary and configs with the overrides "
      f"{', '.join(f'`{o}`' for o in overrides) or '(none recorded)'} and nothing else changed; its Stage-II rows "
      f"start {start}. Vertical misses: the matches whose footprint "
      "reaches BEV IoU 0.7 and whose 3-D IoU stays below 0.7, which only the height or the centre height can cause "
      "(`stal3d eval`); centre height: mean |error| of the matches at BEV IoU 0.5.", ""]
for row in rows:
    per = {side: {k: final(side, row, k) for k in seeds} for side in ("benchmark", "variant")}
    md += [f"## {row}", "", "| seed | run | AP_BEV | AP_3D | vertical misses | centre height mean abs error (m) | "
           "last bank Car precision / recall | minutes |", "|---|---|---|---|---|---|---|---|"]
    entry = {"seeds": {str(k): {side: per[side][k] for side in per} for k in seeds}, "summary": {}, "paired": {}}
    for k in seeds:
        for side in ("benchmark", "variant"):
            f = per[side][k]
            if f is None:
                md.append(f"| {k} | {side} | not run | | | | | |")
                continue
            vm = "-" if f["vertical_miss_share"] is None else \
                f"{100 * f['vertical_miss_share']:.1f} % ({f['vertical_miss']} of {f['footprint_07']})"
            dz = "-" if f["abs_dz"] is None else f"{f['abs_dz']:.3f}"
            bank = "-" if f["bank_precision"] is None else f"{f['bank_precision']:.3f} / {f['bank_recall']:.3f}"
            md.append(f"| {k} | {side} | {f['bev']:.2f} | {f['3d']:.2f} | {vm} | {dz} | {bank} | {f['minutes']:.1f} |")
    md += ["", "| run | AP_BEV mean ± sd | AP_3D mean ± sd | vertical misses mean ± sd | centre height mean ± sd (m) | "
           "last bank Car precision mean ± sd | minutes per seed |", "|---|---|---|---|---|---|---|"]
    for side in ("benchmark", "variant"):
        got = [per[side][k] for k in seeds if per[side][k]]
        s = {key: summary([g[key] for g in got])
             for key in ("bev", "3d", "vertical_miss_share", "abs_dz", "bank_precision", "bank_recall", "minutes")}
        entry["summary"][side] = s
        md.append(f"| {side} | {ms(s['bev'])} | {ms(s['3d'])} | {ms(s['vertical_miss_share'], pct=True)} | "
                  f"{ms(s['abs_dz'], digits=3)} | {ms(s['bank_precision'], digits=3)} | {ms(s['minutes'], digits=1)} |")
    both = [k for k in seeds if per["variant"][k] and per["benchmark"][k]]
    for key in ("3d", "bev", "vertical_miss_share", "bank_precision"):
        d = [per["variant"][k][key] - per["benchmark"][k][key] for k in both
             if per["variant"][k][key] is not None and per["benchmark"][k][key] is not None]
        entry["paired"][key] = {"diffs": d, **summary(d)}
    p3 = entry["paired"]["3d"]["diffs"]
    if p3:
        md += ["", f"Paired AP_3D, variant - benchmark: {', '.join(f'{d:+.2f}' for d in p3)} (mean {statistics.mean(p3):+.2f})."]
    if os.path.exists(f"{stem}_{row}.png"):
        md += ["", f"Car AP_3D at every evaluation, each seed's variant and benchmark runs: `{os.path.basename(stem)}_{row}.png`."]
    md.append("")
    result["rows"][row] = entry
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
