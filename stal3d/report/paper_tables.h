#pragma once
// The paper-table report (`stal3d paper-tables`, scripts/paper_tables.sh): for every table of a
// spec (configs/paper/paper_tables.json: the paper's rows, their run names and the paper's figures;
// a row of ours the paper lacks, such as the adaptation rows' Stage-I start, has no figure and no
// comparison),
// the runs' final AP over seeds (mean +- sample std), the difference to the paper's figure, the
// per-seed paired difference against the row it is compared with in the paper, a verdict, the
// compute, and per-run diagnostics from metrics.jsonl (pseudo-label rounds, the memory bank's
// refresh, domain accuracy, clipping, size error). Runs live at <runs>/<task>/<run>/seed<k>/; a run
// without report.json counts as not run (the report lists what is missing).
//
// Pairing: a Stage-II run records the Stage-I row and evaluation it started from
// (init_run.txt + init_report.json, written by the script) and is paired with that evaluation; two
// Stage-II rows pair only where they started from the same weights (a Stage-I row trained again on
// another CPU gives other weights: FP32 training differs between CPUs). A Stage-I row's own figure
// is its first, archived evaluation (report.archived.json when it was trained again).
//
// Verdict rule, the same for every comparison: with n >= 2 paired seeds, the difference is decisive
// when |mean| exceeds the spread (max - min) of the per-seed differences (for n = 3 about a 90 %
// paired t-test); it "agrees" with the paper when its sign is the paper's, "contradicts" otherwise,
// and is "undecided" when not decisive. Beside it, the paired t verdict: decisive when the two-sided
// 90 % t interval of the mean excludes 0, |mean| > t(0.90, n - 1) sd / sqrt(n). At n = 3 the two
// nearly coincide (the range of three values is at least 1.73 sd, the t bound 1.69 sd); the range
// rule grows stricter as seeds are added (the range grows with n), the t rule does not, so the t
// verdict is the one for n > 3 (and is far stricter at n = 2: 4.46 sd against at least 1.41).

#include <nlohmann/json.hpp>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace stal3d::report {

struct Summary {
  int64_t n = 0;
  double mean = 0, sd = 0, min = 0, max = 0;  // sd: sample (n - 1); 0 for n < 2
};
Summary summarize(const std::vector<double>& values);

enum class Verdict { kAgrees, kContradicts, kUndecided, kNoData };
const char* verdict_name(Verdict v);

struct PairedDiff {
  Summary diff;                  // row - reference over the seeds both have
  std::vector<uint64_t> seeds;   // those seeds
  Verdict verdict = Verdict::kNoData;    // the range rule
  Verdict t_verdict = Verdict::kNoData;  // the paired t rule (90 %, two-sided)
};
// `paper_diff`: the paper's row - reference (its sign is what "agrees" means).
PairedDiff paired_difference(const std::map<uint64_t, double>& row, const std::map<uint64_t, double>& reference,
                             double paper_diff);

// Reads the spec's runs under `runs_root` ("final" or "best" evaluation of each run); errors name
// the spec key or the run file.
nlohmann::json collect_paper_tables(const nlohmann::json& spec, const std::string& runs_root,
                                    const std::string& which = "final");

// The Markdown report: title, setting, `reading` (hand-written, may be empty), the tables, the
// diagnostics and what is missing.
std::string paper_tables_markdown(const nlohmann::json& tables, const std::string& reading);

}  // namespace stal3d::report
