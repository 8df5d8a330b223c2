#!/usr/bin/env python3
"""The pseudo-label memory bank of Stage-II runs, round by round, for one class (pure Python).

usage: scripts/diag/bank_rounds.py [--class Car] [--md FILE] [--json FILE] [--under [PREFIX=]DIR ...]
                                   [NAME=RUN_DIR ...]

RUN_DIR holds a run's metrics.jsonl (or the archive's metrics.jsonl.gz). --under DIR takes every
DIR/<row>/seed<k> whose records hold pseudo-label rounds (Stage-I runs have none), named
PREFIX/<row>/seed<k>: a benchmark's task folder or its archive (results/paper_runs/<task>). Each round record carries
the fresh round's labels and the bank after the merge, both scored against the target's labels
(true positives at the class's IoU): a table per run of both, with the merge's counts, then one
line per run setting the fresh rounds' true positives against round 0's. The question it answers:
would a merge that lets the newer boxes win (instead of the higher score) give the bank more right
boxes? Only where a later round's fresh labels hold more true positives than round 0's.
Where a run has its report.json (and init_report.json, the Stage-I evaluation it started from), the
final AP_3D of the class (moderate) is set beside the last round's fresh true positives as a share of
round 0's, with their Pearson correlation over the runs.
Markdown goes to stdout or --md FILE; --json FILE writes the same figures (files atomically).
"""
import gzip
import json
import os
import sys


def fail(msg):
    sys.exit(f"bank_rounds: {msg}")


def metrics_of(run):
    return next((os.path.join(run, n) for n in ("metrics.jsonl", "metrics.jsonl.gz")
                 if os.path.exists(os.path.join(run, n))), None)


def runs_under(spec):
    prefix, root = spec.split("=", 1) if "=" in spec else ("", spec)
    if not os.path.isdir(root):
        fail(f"--under {spec}: {root} is not a folder")
    found = []
    for row in sorted(os.listdir(root)):
        if not os.path.isdir(os.path.join(root, row)):
            continue
        seeds = [d for d in os.listdir(os.path.join(root, row)) if d.startswith("seed") and d[4:].isdigit()]
        for seed in sorted(seeds, key=lambda d: int(d[4:])):
            run = os.path.join(root, row, seed)
            if metrics_of(run):
                found.append((f"{prefix + '/' if prefix else ''}{row}/{seed}", run, spec))
    if not found:
        fail(f"--under {spec}: no <row>/seed<k> run with pseudo-label rounds in {root}")
    return found


def read_rounds(run, cls):
    path = metrics_of(run)
    if path is None:
        fail(f"{run}: no metrics.jsonl or metrics.jsonl.gz (expected a run's folder)")
    rounds = []
    with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
        for n, line in enumerate(f, 1):
            if '"round"' not in line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as e:
                fail(f"{path}:{n}: not a JSON record ({e.msg})")
            if rec.get("kind") != "round":
                continue
            d = rec.get("details", {})
            try:
                fresh, bank = d["fresh_quality"][cls], d["quality"][cls]
                rounds.append({
                    "round": d["round"], "epoch": rec.get("epoch"),
                    "fresh": {k: fresh[k] for k in ("tp", "positive", "precision", "recall")},
                    "bank": {k: bank[k] for k in ("tp", "positive", "precision", "recall")},
                    "merge": {k: d.get(k, 0) for k in ("matched", "replaced", "added", "removed")}})
            except KeyError as e:
                fail(f"{path}:{n}: round record without {e.args[0]!r} for class {cls} "
                     "(expected details.fresh_quality and details.quality per class)")
    rounds.sort(key=lambda r: r["round"])
    return path, rounds


def final_ap(path, cls):
    """The class's final AP_3D in a run's report.json / init_report.json, None where it has none."""
    if not os.path.exists(path):
        return None
    try:
        return float(json.load(open(path))["final"]["ap"][cls]["3d"])
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as e:
        fail(f"{path}: expected final.ap.{cls}.3d, a number ({type(e).__name__}: {e})")


def pearson(x, y):
    if len(x) < 3:
        return None
    mx, my = sum(x) / len(x), sum(y) / len(y)
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    sxx, syy = sum((a - mx) ** 2 for a in x), sum((b - my) ** 2 for b in y)
    return sxy / (sxx * syy) ** 0.5 if sxx > 0 and syy > 0 else None


def median_of(values):
    v = sorted(values)
    return (v[(len(v) - 1) // 2] + v[len(v) // 2]) / 2 if v else None


def by_row(runs):
    """The runs grouped by their name without its last part (row/seed3 -> row), in order of appearance."""
    groups = {}
    for name, entry in runs.items():
        groups.setdefault(name.rsplit("/", 1)[0] if "/" in name else name, []).append(entry["summary"])
    out = {}
    for row, ss in groups.items():
        later = [t / s["round0_tp"] for s in ss for t in s["later_fresh_tp"] if s["round0_tp"]]
        last = [s["last_fresh_tp_share"] for s in ss if s["last_fresh_tp_share"] is not None]
        finals = [s["final_ap3d"] for s in ss if s["final_ap3d"] is not None]
        out[row] = {"runs": len(ss), "later_rounds": sum(len(s["later_fresh_tp"]) for s in ss),
                    "later_rounds_above_round0": sum(s["later_rounds_above_round0"] for s in ss),
                    "later_share_median": median_of(later),
                    "last_share_mean": sum(last) / len(last) if last else None,
                    "final_ap3d_mean": sum(finals) / len(finals) if finals else None}
    return out


def summary(rounds):
    tp0 = rounds[0]["fresh"]["tp"]
    later = [r["fresh"]["tp"] for r in rounds[1:]]
    return {"round0_tp": tp0, "later_fresh_tp": later, "later_fresh_tp_max": max(later) if later else None,
            "later_fresh_tp_mean_share": sum(later) / len(later) / tp0 if later and tp0 else None,
            "last_fresh_tp_share": later[-1] / tp0 if later and tp0 else None,
            "later_rounds_above_round0": sum(t > tp0 for t in later),
            "last_bank_tp": rounds[-1]["bank"]["tp"], "last_bank_positive": rounds[-1]["bank"]["positive"],
            "last_bank_precision": rounds[-1]["bank"]["precision"]}


def main(argv):
    opts, runs = {"--class": "Car", "--md": None, "--json": None}, []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--class", "--md", "--json", "--under"):
            if i + 1 >= len(argv):
                fail(f"{a} needs a value")
            if a == "--under":
                runs += runs_under(argv[i + 1])
            else:
                opts[a] = argv[i + 1]
            i += 2
            continue
        if "=" not in a or a.startswith("="):
            fail(f"'{a}': expected NAME=RUN_DIR")
        runs.append((*a.split("=", 1), None))
        i += 1
    if not runs:
        fail("no run given (usage: bank_rounds.py [--class Car] [--md FILE] [--json FILE] [--under DIR] NAME=RUN_DIR ...)")
    cls = opts["--class"]

    result = {"class": cls, "runs": {}}
    md = [f"# The pseudo-label bank round by round ({cls})", "",
          "Written by `scripts/diag/bank_rounds.py " + " ".join(argv) + "`.",
          "Fresh: the round's own labels; bank: after the merge. tp / positives / precision against the target's "
          "labels.", ""]
    # A folder walked with --under may hold Stage-I runs (no rounds): those are left out; a run named
    # on its own must have rounds, and so must at least one run of each --under folder.
    kept_under = {}
    for name, run, spec in runs:
        path, rounds = read_rounds(run, cls)
        if spec is not None:
            kept_under[spec] = kept_under.get(spec, 0) + bool(rounds)
        if not rounds:
            if spec is None:
                fail(f"{path}: no pseudo-label round recorded (a Stage-I run?)")
            continue
        s = summary(rounds)
        s["final_ap3d"] = final_ap(os.path.join(run, "report.json"), cls)
        s["start_ap3d"] = final_ap(os.path.join(run, "init_report.json"), cls)
        result["runs"][name] = {"metrics": path, "rounds": rounds, "summary": s}
        md += [f"## {name}", "", "| round | epoch | fresh tp / positives | fresh precision | bank tp / positives | "
               "bank precision | bank recall | matched | replaced | added | removed |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rounds:
            f, b, m = r["fresh"], r["bank"], r["merge"]
            md.append(f"| {r['round']} | {r['epoch']} | {f['tp']} / {f['positive']} | {f['precision']:.3f} | "
                      f"{b['tp']} / {b['positive']} | {b['precision']:.3f} | {b['recall']:.3f} | {m['matched']} | "
                      f"{m['replaced']} | {m['added']} | {m['removed']} |")
        md.append("")
    for spec, kept in kept_under.items():
        if not kept:
            fail(f"--under {spec}: no <row>/seed<k> run with pseudo-label rounds (Stage-I runs only)")
    md += ["## Fresh true positives against round 0's", "",
           "| run | round 0 tp | later rounds' fresh tp | rounds above round 0 | last round's share of round 0 | "
           "last bank tp / positives (precision) | start AP_3D | final AP_3D |",
           "|---|---|---|---|---|---|---|---|"]
    above = later_rounds = later_above = 0
    shares = []
    for name, entry in result["runs"].items():
        s = entry["summary"]
        above += s["later_rounds_above_round0"] > 0
        later_rounds += len(s["later_fresh_tp"])
        later_above += s["later_rounds_above_round0"]
        shares += [t / s["round0_tp"] for t in s["later_fresh_tp"] if s["round0_tp"]]
        num = lambda v, f: "-" if v is None else f.format(v)
        md.append(f"| {name} | {s['round0_tp']} | {', '.join(map(str, s['later_fresh_tp'])) or '-'} | "
                  f"{s['later_rounds_above_round0']} of {len(s['later_fresh_tp'])} | "
                  f"{num(s['last_fresh_tp_share'], '{:.2f}')} | {s['last_bank_tp']} / "
                  f"{s['last_bank_positive']} ({s['last_bank_precision']:.3f}) | {num(s['start_ap3d'], '{:.2f}')} | "
                  f"{num(s['final_ap3d'], '{:.2f}')} |")
    median = median_of(shares)
    result["overall"] = {"runs": len(result["runs"]), "runs_with_a_later_round_above_round0": above,
                         "later_rounds": later_rounds, "later_rounds_above_round0": later_above,
                         "later_fresh_tp_share_of_round0_median": median}
    md += ["", f"Runs with a later fresh round holding more true positives than round 0: {above} of {len(result['runs'])}; "
           f"later rounds above round 0: {later_above} of {later_rounds}"
           + ("" if median is None else f"; a later round's fresh true positives, as a share of round 0's: "
              f"median {100 * median:.0f} %") + "."]
    ends = [e["summary"] for e in result["runs"].values()
            if e["summary"]["last_fresh_tp_share"] is not None and e["summary"]["final_ap3d"] is not None]
    gains = [e for e in ends if e["start_ap3d"] is not None]
    result["overall"].update({
        "runs_with_final": len(ends),
        "pearson_last_share_final_ap3d": pearson([e["last_fresh_tp_share"] for e in ends], [e["final_ap3d"] for e in ends]),
        "runs_with_start": len(gains),
        "pearson_last_share_gain_over_start": pearson([e["last_fresh_tp_share"] for e in gains],
                                                      [e["final_ap3d"] - e["start_ap3d"] for e in gains]),
        "runs_above_start": sum(e["final_ap3d"] > e["start_ap3d"] for e in gains)})
    o = result["overall"]
    if o["pearson_last_share_final_ap3d"] is not None:
        md.append(f"The last round's fresh true positives as a share of round 0's against the final {cls} AP_3D: "
                  f"Pearson r {o['pearson_last_share_final_ap3d']:.2f} over {len(ends)} runs.")
    if o["pearson_last_share_gain_over_start"] is not None:
        md.append(f"Against the final AP_3D minus the start's: r {o['pearson_last_share_gain_over_start']:.2f} over "
                  f"{len(gains)} runs, of which {o['runs_above_start']} end above their start.")
    rows = by_row(result["runs"])
    result["rows"] = rows
    pct = lambda v: "-" if v is None else f"{100 * v:.0f} %"
    md += ["", "## By row (the runs' names without their last part)", "",
           "| row | runs | later rounds above round 0 | a later round's share of round 0, median | "
           "the last round's share, mean | final AP_3D, mean |", "|---|---|---|---|---|---|"]
    for row, g in rows.items():
        md.append(f"| {row} | {g['runs']} | {g['later_rounds_above_round0']} of {g['later_rounds']} | "
                  f"{pct(g['later_share_median'])} | {pct(g['last_share_mean'])} | "
                  f"{'-' if g['final_ap3d_mean'] is None else format(g['final_ap3d_mean'], '.2f')} |")
    write(opts["--md"], "\n".join(md) + "\n")
    if opts["--json"]:
        write(opts["--json"], json.dumps(result, indent=2) + "\n")


def write(path, text):
    if path is None:
        sys.stdout.write(text)
        return
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


if __name__ == "__main__":
    main(sys.argv[1:])
