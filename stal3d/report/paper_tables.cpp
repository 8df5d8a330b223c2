#include "stal3d/report/paper_tables.h"

#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <set>

#include "stal3d/io/json_reader.h"
#include "stal3d/report/student_t.h"
#include "stal3d/trainers/logging/metrics_log.h"

namespace stal3d::report {
namespace fs = std::filesystem;

Summary summarize(const std::vector<double>& v) {
  Summary s;
  s.n = static_cast<int64_t>(v.size());
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  s.min = *std::min_element(v.begin(), v.end());
  s.max = *std::max_element(v.begin(), v.end());
  if (v.size() >= 2) {
    double ss = 0;
    for (double x : v) ss += (x - s.mean) * (x - s.mean);
    s.sd = std::sqrt(ss / static_cast<double>(v.size() - 1));
  }
  return s;
}

const char* verdict_name(Verdict v) {
  switch (v) {
    case Verdict::kAgrees: return "agrees";
    case Verdict::kContradicts: return "contradicts";
    case Verdict::kUndecided: return "undecided";
    case Verdict::kNoData: return "n < 2";
  }
  return "?";
}

PairedDiff paired_difference(const std::map<uint64_t, double>& row, const std::map<uint64_t, double>& reference,
                             double paper_diff) {
  PairedDiff p;
  std::vector<double> d;
  for (const auto& [seed, value] : row) {
    const auto ref = reference.find(seed);
    if (ref == reference.end()) continue;
    p.seeds.push_back(seed);
    d.push_back(value - ref->second);
  }
  p.diff = summarize(d);
  if (p.diff.n < 2) return p;
  const Verdict sign = (p.diff.mean > 0) == (paper_diff > 0) ? Verdict::kAgrees : Verdict::kContradicts;
  const double n = static_cast<double>(p.diff.n);
  p.verdict = std::abs(p.diff.mean) > p.diff.max - p.diff.min ? sign : Verdict::kUndecided;
  p.t_verdict = std::abs(p.diff.mean) > student_t_critical(0.90, p.diff.n - 1) * p.diff.sd / std::sqrt(n)
                    ? sign
                    : Verdict::kUndecided;
  return p;
}

namespace {

nlohmann::json summary_json(const Summary& s) {
  return {{"n", s.n}, {"mean", s.mean}, {"sd", s.sd}, {"min", s.min}, {"max", s.max}};
}

// What metrics.jsonl says about a Stage II run (empty for a Stage I run).
nlohmann::json run_diagnostics(const std::string& dir, const std::string& cls) {
  nlohmann::json d = nlohmann::json::object();
  const std::string path = dir + "/metrics.jsonl";
  if (!fs::exists(path)) return d;
  nlohmann::json rounds = nlohmann::json::array();
  std::vector<double> clip;
  nlohmann::json last_epoch;
  for (const nlohmann::json& r : trainers::read_metrics(path)) {
    const std::string kind = r.value("kind", "");
    if (kind == "round") {
      const nlohmann::json& det = r.contains("details") ? r["details"] : nlohmann::json::object();
      nlohmann::json one = {{"round", r.value("round", -1)},
                            {"fresh_positive", r.value("pseudo/fresh_positive", 0)},
                            {"positive", r.value("pseudo/positive", 0)},
                            {"added", det.value("added", 0)},
                            {"replaced", det.value("replaced", 0)},
                            {"kept_positive", r.value("pseudo/kept_positive", 0)}};
      for (const char* k : {"bank_precision", "bank_recall", "fresh_precision", "fresh_recall"}) {
        const std::string key = std::string(trainers::kQualityPrefix) + k;
        if (r.contains(key) && r[key].is_number()) one[k] = r[key];
      }
      if (r.contains("thresholds")) one["thresholds"] = r["thresholds"];
      rounds.push_back(one);
    } else if (kind == "epoch" && r.value("stage", "") == "adapt") {
      clip.push_back(r.value(std::string(trainers::kDiagPrefix) + "clip_fraction", 0.0));
      last_epoch = r;
    } else if (kind == "eval") {
      if (r.contains("boxes") && r["boxes"].contains(cls)) d["size_error"] = r["boxes"][cls];
    }
  }
  if (!rounds.empty()) {
    d["rounds"] = rounds;
    const nlohmann::json& last = rounds.back();
    const double pos = std::max(1.0, last["positive"].get<double>());
    // Share of the bank that the last round wrote (new boxes + higher-scoring replacements).
    d["last_round_refresh"] = (last["added"].get<double>() + last["replaced"].get<double>()) / pos;
  }
  if (!clip.empty()) d["clip_fraction"] = summarize(clip).mean;
  if (last_epoch.is_object()) {
    for (const char* k : {"src/domain_acc", "tgt/domain_acc", "src/adv", "tgt/adv", "src/rg_disparity",
                          "tgt/rg_disparity"}) {
      const std::string key = std::string(trainers::kDiagPrefix) + k;
      if (last_epoch.contains(key)) d[std::string("last_epoch_") + k] = last_epoch[key];
    }
  }
  return d;
}

struct Figure {
  double bev = 0, d3 = 0;
  bool operator==(const Figure& o) const { return bev == o.bev && d3 == o.d3; }
  double metric(int m) const { return m == 0 ? bev : d3; }
};

// The figure a run folder stands for. A Stage-I row trained again on another machine (for the
// weights a Stage-II row needs) keeps its first, archived evaluation as the row's figure
// (report.archived.json); its new one is what the Stage-II rows trained here started from.
std::string figure_file(const std::string& run) {
  const std::string archived = run + "/report.archived.json";
  return fs::exists(archived) ? archived : run + "/report.json";
}

Figure read_figure(const nlohmann::json& r, const std::string& path, const std::string& cls, const std::string& which) {
  TORCH_CHECK(r.contains(which) && r[which].is_object() && r[which].contains("ap") && r[which]["ap"].contains(cls),
              path, ": no '", which, "' evaluation with class ", cls);
  return {r[which]["ap"][cls]["bev"].get<double>(), r[which]["ap"][cls]["3d"].get<double>()};
}

struct SeedRun {
  uint64_t seed = 0;
  Figure figure;
  bool stage2 = false;   // its evaluations are Stage II's ("stage": "adapt")
  std::string init_run;  // the Stage-I row it started from, when the run recorded it
  Figure init;           // that row's evaluation of the weights it started from
  nlohmann::json compute, diagnostics;
};

std::vector<SeedRun> load_seeds(const std::string& dir, const std::vector<uint64_t>& seeds, const std::string& cls,
                                const std::string& which, nlohmann::json& missing) {
  std::vector<SeedRun> out;
  for (uint64_t seed : seeds) {
    const std::string run = dir + "/seed" + std::to_string(seed);
    if (!fs::exists(run + "/report.json")) {
      missing.push_back(run);
      continue;
    }
    const std::string path = figure_file(run);
    const nlohmann::json r = io::load_json_file(path);
    SeedRun s;
    s.seed = seed;
    s.figure = read_figure(r, path, cls, which);
    s.stage2 = r[which].value("stage", "") == "adapt";
    // scripts/paper_tables.sh writes both when a Stage-II run starts: the row and its report then.
    const std::string init_report = run + "/init_report.json", init_name = run + "/init_run.txt";
    TORCH_CHECK(fs::exists(init_report) == fs::exists(init_name), run,
                ": expected init_report.json and init_run.txt together (the Stage-I weights a run started from)");
    if (fs::exists(init_report)) {
      std::ifstream in(init_name);
      std::getline(in, s.init_run);
      TORCH_CHECK(!s.init_run.empty(), init_name, ": expected the name of a Stage-I row on its first line");
      s.init = read_figure(io::load_json_file(init_report), init_report, cls, which);
    }
    s.compute = r.value("compute", nlohmann::json::object());
    s.diagnostics = run_diagnostics(run, cls);
    out.push_back(std::move(s));
  }
  return out;
}

// The values a paired difference compares for one seed, or why that seed cannot be paired. A
// Stage-II row is compared with its own Stage-I row through the evaluation of the weights it
// started from. Two Stage-II rows are a pair only when they started from the same weights: rows
// trained on different CPUs from a Stage-I row trained again do not (FP32 training differs
// between CPUs). A run that did not record its start (the archive's first runs) started from the
// Stage-I row's figure: every run then was trained on one machine.
struct SeedPair {
  bool paired = true;
  Figure row, ref;
};
using Stage1Lookup = std::function<std::optional<Figure>(const std::string& run, uint64_t seed)>;

SeedPair pair_seed(const SeedRun& r, const std::string& ref_run, const SeedRun& ref, const Stage1Lookup& stage1) {
  SeedPair p{true, r.figure, ref.figure};
  if (r.stage2 && !r.init_run.empty() && r.init_run == ref_run) {
    p.ref = r.init;
    return p;
  }
  if (!r.stage2 || !ref.stage2) return p;
  // Rows started from different Stage-I rows are independent: their seeds pair by number only.
  if (!r.init_run.empty() && !ref.init_run.empty() && r.init_run != ref.init_run) return p;
  const std::string init_run = !r.init_run.empty() ? r.init_run : ref.init_run;
  if (init_run.empty()) return p;
  auto start = [&](const SeedRun& s) -> std::optional<Figure> {
    return !s.init_run.empty() ? std::optional<Figure>(s.init) : stage1(init_run, s.seed);
  };
  const std::optional<Figure> a = start(r), b = start(ref);
  p.paired = a && b && *a == *b;
  return p;
}

}  // namespace

nlohmann::json collect_paper_tables(const nlohmann::json& spec, const std::string& runs_root, const std::string& which) {
  TORCH_CHECK(which == "final" || which == "best", "paper tables: which must be final or best, got ", which);
  io::JsonObject root(spec, "paper tables spec:");
  nlohmann::json out = {{"title", root.require<std::string>("title")},
                        {"class", root.require<std::string>("class")},
                        {"which", which},
                        {"runs", runs_root},
                        {"setting", root.get<std::vector<std::string>>("setting", {})},
                        {"verdict_rule", "decisive when |mean paired difference| > its spread (max - min) over >= 2 "
                                         "seeds; agrees / contradicts = same / opposite sign as the paper's"},
                        {"verdict_rule_t90", "decisive when the two-sided 90 % paired t interval of the mean "
                                             "difference excludes 0, |mean| > t(0.90, n - 1) sd / sqrt(n); the "
                                             "rule for n > 3 seeds, where the range rule grows stricter with n"},
                        {"tables", nlohmann::json::array()},
                        {"missing", nlohmann::json::array()}};
  const std::string cls = out["class"];
  std::map<std::string, std::vector<uint64_t>> task_seeds;
  std::map<std::string, std::string> task_titles;
  for (io::JsonObject t : std::vector<io::JsonObject>{root.object("tasks")}) {
    for (const auto& item : spec.at("tasks").items()) {
      io::JsonObject task(item.value(), t.path() + ".tasks." + item.key());
      task_titles[item.key()] = task.require<std::string>("title");
      const std::vector<int64_t> s = task.require<std::vector<int64_t>>("seeds");
      TORCH_CHECK(!s.empty(), task.path(), ".seeds: expected at least one seed");
      for (int64_t v : s) {
        TORCH_CHECK(v >= 0, task.path(), ".seeds: expected seeds >= 0, got ", v);
        task_seeds[item.key()].push_back(static_cast<uint64_t>(v));
      }
      task.finish();
    }
  }
  std::set<std::string> missing;
  std::map<std::string, nlohmann::json> diagnostics;  // "<task>/<run>" -> per seed
  std::string task;  // the table being read, for the Stage-I lookup
  const Stage1Lookup stage1 = [&](const std::string& run, uint64_t seed) -> std::optional<Figure> {
    const std::string dir = runs_root + "/" + task + "/" + run + "/seed" + std::to_string(seed);
    if (!fs::exists(dir + "/report.json")) return std::nullopt;
    const std::string path = figure_file(dir);
    return read_figure(io::load_json_file(path), path, cls, which);
  };
  for (io::JsonObject& t : root.objects("tables")) {
    nlohmann::json table = {{"id", t.require<std::string>("id")},
                            {"title", t.require<std::string>("title")},
                            {"task", t.require<std::string>("task")},
                            {"note", t.get<std::string>("note", "")},
                            {"rows", nlohmann::json::array()}};
    task = table["task"].get<std::string>();
    TORCH_CHECK(task_seeds.count(task), t.path(), ".task: '", task, "' is not one of the spec's tasks");
    struct Row {
      std::string label, run, vs;
      std::vector<double> paper;
      std::vector<SeedRun> seeds;
    };
    std::vector<Row> rows;
    for (io::JsonObject& r : t.objects("rows")) {
      Row row;
      row.label = r.require<std::string>("label");
      row.run = r.require<std::string>("run");
      // A row the paper does not have (the adaptation rows' Stage-I start, say) has no "paper" and
      // takes part in no comparison: a verdict is the sign of the paper's difference.
      if (r.has("paper")) {
        row.paper = r.require<std::vector<double>>("paper");
        TORCH_CHECK(row.paper.size() == 2, r.path(), ".paper: expected [AP_BEV, AP_3D], got ", row.paper.size(),
                    " values");
      }
      row.vs = r.get<std::string>("vs", "");
      TORCH_CHECK(row.vs.empty() || !row.paper.empty(), r.path(),
                  ".vs: a row without a paper figure cannot be compared (a verdict needs the paper's difference)");
      r.finish();
      nlohmann::json miss = nlohmann::json::array();
      row.seeds = load_seeds(runs_root + "/" + task + "/" + row.run, task_seeds[task], cls, which, miss);
      for (const auto& m : miss) missing.insert(m.get<std::string>());
      rows.push_back(std::move(row));
    }
    nlohmann::json gap_spec = nlohmann::json();
    if (t.has("closed_gap")) {
      io::JsonObject g = t.object("closed_gap");
      gap_spec = {{"source_only", g.require<std::string>("source_only")}, {"oracle", g.require<std::string>("oracle")}};
      g.finish();
    }
    t.finish();
    auto find = [&](const std::string& run, const std::string& where) -> const Row& {
      for (const Row& r : rows)
        if (r.run == run) return r;
      TORCH_CHECK(false, where, ": '", run, "' is not a run of table ", table["id"].get<std::string>());
      return rows.front();
    };
    auto means = [](const Row& r) {
      std::vector<double> b, d;
      for (const SeedRun& s : r.seeds) b.push_back(s.figure.bev), d.push_back(s.figure.d3);
      return std::make_pair(summarize(b), summarize(d));
    };
    for (const Row& r : rows) {
      const auto [bev, d3] = means(r);
      const bool has_paper = !r.paper.empty();
      nlohmann::json j = {{"label", r.label},
                          {"run", r.run},
                          {"paper", has_paper ? nlohmann::json{{"bev", r.paper[0]}, {"3d", r.paper[1]}} : nlohmann::json()},
                          {"bev", summary_json(bev)},
                          {"3d", summary_json(d3)},
                          {"seeds", nlohmann::json::array()}};
      std::vector<double> compute_s;
      for (const SeedRun& s : r.seeds) {
        nlohmann::json one = {{"seed", s.seed}, {"bev", s.figure.bev}, {"3d", s.figure.d3}, {"compute", s.compute}};
        if (!s.init_run.empty())
          one["init"] = {{"run", s.init_run}, {"bev", s.init.bev}, {"3d", s.init.d3}};
        j["seeds"].push_back(one);
        compute_s.push_back(s.compute.value("total_s", 0.0));
        diagnostics[task + "/" + r.run]["seed" + std::to_string(s.seed)] = s.diagnostics;
      }
      j["compute_s"] = summary_json(summarize(compute_s));
      if (d3.n > 0 && has_paper) j["minus_paper"] = {{"bev", bev.mean - r.paper[0]}, {"3d", d3.mean - r.paper[1]}};
      if (!r.vs.empty()) {
        const Row& ref = find(r.vs, table["id"].get<std::string>() + " row " + r.label);
        TORCH_CHECK(!ref.paper.empty(), table["id"].get<std::string>(), " row ", r.label, ": its vs '", r.vs,
                    "' has no paper figure, so it cannot be compared with");
        nlohmann::json vs = {{"run", r.vs}, {"label", ref.label}};
        std::map<uint64_t, double> a[2], b[2];
        std::vector<uint64_t> unpaired;
        for (const SeedRun& s : r.seeds) {
          const auto other = std::find_if(ref.seeds.begin(), ref.seeds.end(),
                                          [&](const SeedRun& o) { return o.seed == s.seed; });
          if (other == ref.seeds.end()) continue;
          const SeedPair sp = pair_seed(s, r.vs, *other, stage1);
          if (!sp.paired) {
            unpaired.push_back(s.seed);
            continue;
          }
          for (int m = 0; m < 2; ++m) a[m][s.seed] = sp.row.metric(m), b[m][s.seed] = sp.ref.metric(m);
        }
        for (int m = 0; m < 2; ++m) {
          const double paper_diff = r.paper[m] - ref.paper[m];
          const PairedDiff p = paired_difference(a[m], b[m], paper_diff);
          vs[m == 0 ? "bev" : "3d"] = {{"paper_diff", paper_diff}, {"diff", summary_json(p.diff)},
                                        {"seeds", p.seeds}, {"verdict", verdict_name(p.verdict)},
                                        {"verdict_t90", verdict_name(p.t_verdict)}};
        }
        // Seeds both rows ran but from different Stage-I weights (see pair_seed).
        vs["unpaired_seeds"] = unpaired;
        j["vs"] = vs;
      }
      table["rows"].push_back(j);
    }
    if (!gap_spec.is_null()) {
      const Row& src = find(gap_spec["source_only"], table["id"].get<std::string>() + " closed_gap.source_only");
      const Row& ora = find(gap_spec["oracle"], table["id"].get<std::string>() + " closed_gap.oracle");
      const auto [sb, s3] = means(src);
      const auto [ob, o3] = means(ora);
      table["closed_gap_of"] = gap_spec;
      for (nlohmann::json& j : table["rows"]) {
        if (j["3d"]["n"].get<int64_t>() == 0 || s3.n == 0 || o3.n == 0) continue;
        const double b = j["bev"]["mean"], d = j["3d"]["mean"];
        // No gap to close (oracle = source only) gives null, not a division by zero.
        auto gap = [](double v, double lo, double hi) {
          return hi != lo ? nlohmann::json((v - lo) / (hi - lo) * 100.0) : nlohmann::json();
        };
        j["closed_gap"] = {{"bev", gap(b, sb.mean, ob.mean)}, {"3d", gap(d, s3.mean, o3.mean)}};
      }
      table["oracle_minus_source_only_3d"] = (s3.n && o3.n) ? nlohmann::json(o3.mean - s3.mean) : nlohmann::json();
    }
    out["tables"].push_back(table);
  }
  root.finish();
  for (const auto& m : missing) out["missing"].push_back(m);
  out["diagnostics"] = diagnostics;
  out["task_titles"] = task_titles;
  return out;
}

namespace {

std::string pm(const nlohmann::json& s) {
  const int64_t n = s["n"];
  if (n == 0) return "-";
  if (n == 1) return fmt::format("{:.2f}", s["mean"].get<double>());
  return fmt::format("{:.2f} ± {:.2f}", s["mean"].get<double>(), s["sd"].get<double>());
}

std::string num(const nlohmann::json& j, const char* key, const char* f = "{:.2f}") {
  return j.contains(key) && j[key].is_number() ? fmt::format(fmt::runtime(f), j[key].get<double>()) : "-";
}

// Where a paired difference is not the rows' figures side by side: a seed paired with the Stage-I
// evaluation it started from (a Stage-I row trained again on another CPU), a seed left unpaired.
std::string pairing_notes(const nlohmann::json& table) {
  std::string notes;
  auto row_seed = [&](const std::string& run, uint64_t seed) -> const nlohmann::json* {
    for (const auto& r : table["rows"])
      if (r["run"] == run)
        for (const auto& s : r["seeds"])
          if (s["seed"].get<uint64_t>() == seed) return &s;
    return nullptr;
  };
  for (const auto& r : table["rows"]) {
    if (!r.contains("vs")) continue;
    const std::string ref = r["vs"]["run"];
    for (const auto& s : r["seeds"]) {
      if (!s.contains("init") || s["init"]["run"] != ref) continue;
      const nlohmann::json* fig = row_seed(ref, s["seed"].get<uint64_t>());
      if (fig && (*fig)["3d"] == s["init"]["3d"] && (*fig)["bev"] == s["init"]["bev"]) continue;
      notes += fmt::format("- {} seed {} is paired with the {} weights it started from ({:.2f} / {:.2f}), not with "
                           "that row's figure{}: the Stage-I row was trained again on another CPU.\n",
                           r["label"].get<std::string>(), s["seed"].get<uint64_t>(), r["vs"]["label"].get<std::string>(),
                           s["init"]["bev"].get<double>(), s["init"]["3d"].get<double>(),
                           fig ? fmt::format(" ({:.2f} / {:.2f})", (*fig)["bev"].get<double>(), (*fig)["3d"].get<double>())
                               : std::string());
    }
    if (!r["vs"]["unpaired_seeds"].empty())
      notes += fmt::format("- {} vs {}: seed(s) {} left out of the paired difference: the two rows started from "
                           "different Stage-I weights.\n",
                           r["label"].get<std::string>(), r["vs"]["label"].get<std::string>(),
                           r["vs"]["unpaired_seeds"].dump());
  }
  return notes.empty() ? notes : "\n" + notes;
}

}  // namespace

std::string paper_tables_markdown(const nlohmann::json& t, const std::string& reading) {
  std::string md = "# " + t["title"].get<std::string>() + "\n\n";
  md += "Generated by `stal3d paper-tables` (`scripts/paper_tables.sh`). " + t["class"].get<std::string>() +
        " AP_BEV / AP_3D, moderate, R40, IoU 0.7, " + t["which"].get<std::string>() +
        " model of each run, mean ± sample std over the seeds (n).\n\n";
  if (!t["setting"].empty()) {
    md += "## Setting\n\n";
    for (const auto& line : t["setting"]) md += "- " + line.get<std::string>() + "\n";
    md += "\n";
  }
  md += "Verdict rule: " + t["verdict_rule"].get<std::string>() + ".";
  if (t.contains("verdict_rule_t90"))
    md += " Paired t verdict, shown as \"(t: ...)\" where it differs: " + t["verdict_rule_t90"].get<std::string>() + ".";
  md += "\n\n";
  if (!reading.empty()) md += reading + (reading.back() == '\n' ? "\n" : "\n\n");
  for (const auto& table : t["tables"]) {
    md += "## " + table["title"].get<std::string>() + "\n\n";
    if (!table["note"].get<std::string>().empty()) md += table["note"].get<std::string>() + "\n\n";
    const bool gap = table.contains("closed_gap_of");
    md += "| row | paper BEV / 3D | ours AP_BEV | ours AP_3D | n | 3D - paper | vs | paired Δ AP_3D [min, max] | paper Δ | "
          "verdict (3D) | paired Δ AP_BEV | verdict (BEV) |";
    md += gap ? " closed gap 3D |" : "";
    md += " compute / seed |\n|---|---|---|---|---|---|---|---|---|---|---|---|";
    md += gap ? "---|" : "";
    md += "---|\n";
    for (const auto& r : table["rows"]) {
      const std::string paper = r["paper"].is_null() ? std::string("-")
                                                      : fmt::format("{:.2f} / {:.2f}", r["paper"]["bev"].get<double>(),
                                                                    r["paper"]["3d"].get<double>());
      md += fmt::format("| {} | {} | {} | {} | {} | {} |", r["label"].get<std::string>(), paper, pm(r["bev"]), pm(r["3d"]),
                        r["3d"]["n"].get<int64_t>(),
                        r.contains("minus_paper") ? fmt::format("{:+.2f}", r["minus_paper"]["3d"].get<double>()) : "-");
      if (r.contains("vs")) {
        const auto& v3 = r["vs"]["3d"];
        const auto& vb = r["vs"]["bev"];
        auto diff = [](const nlohmann::json& v) {
          const auto& d = v["diff"];
          if (d["n"].get<int64_t>() == 0) return std::string("-");
          return fmt::format("{:+.2f} ± {:.2f} [{:+.2f}, {:+.2f}]", d["mean"].get<double>(), d["sd"].get<double>(),
                             d["min"].get<double>(), d["max"].get<double>());
        };
        // The t verdict only where it differs from the range rule's, so most cells read as before.
        auto verdict = [](const nlohmann::json& v) {
          const std::string range = v["verdict"], t = v.value("verdict_t90", range);
          return t == range ? range : range + " (t: " + t + ")";
        };
        md += fmt::format(" {} | {} | {:+.2f} | {} | {} | {} |", r["vs"]["label"].get<std::string>(), diff(v3),
                          v3["paper_diff"].get<double>(), verdict(v3), diff(vb), verdict(vb));
      } else {
        md += " | | | | | |";
      }
      if (gap)
        md += r.contains("closed_gap") && r["closed_gap"]["3d"].is_number()
                  ? fmt::format(" {:+.1f} % |", r["closed_gap"]["3d"].get<double>())
                  : " - |";
      md += r["compute_s"]["n"].get<int64_t>() > 0
                ? fmt::format(" {:.1f} min |", r["compute_s"]["mean"].get<double>() / 60.0)
                : " - |";
      md += "\n";
    }
    if (table.contains("oracle_minus_source_only_3d") && table["oracle_minus_source_only_3d"].is_number())
      md += fmt::format("\nOracle - Source-only: {:+.2f} AP_3D.\n", table["oracle_minus_source_only_3d"].get<double>());
    md += pairing_notes(table);
    md += "\n";
  }
  md += "## Diagnostics of the runs (per seed, last round / last epoch / final evaluation)\n\n";
  md += "| run | seed | rounds | fresh positives (first → last) | last round refresh | bank precision / recall | "
        "domain acc src / tgt | clip share | " + t["class"].get<std::string>() + " size error dl / dw / dh (m) |\n";
  md += "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [run, seeds] : t["diagnostics"].items()) {
    for (const auto& [seed, d] : seeds.items()) {
      std::string rounds = "-", fresh = "-", refresh = "-", pr = "-";
      if (d.contains("rounds")) {
        const auto& r = d["rounds"];
        rounds = std::to_string(r.size());
        fresh = fmt::format("{} → {}", r.front()["fresh_positive"].get<int64_t>(), r.back()["fresh_positive"].get<int64_t>());
        refresh = fmt::format("{:.0f} %", d["last_round_refresh"].get<double>() * 100);
        pr = num(r.back(), "bank_precision") + " / " + num(r.back(), "bank_recall");
      }
      const std::string acc = num(d, "last_epoch_src/domain_acc") + " / " + num(d, "last_epoch_tgt/domain_acc");
      std::string size = "-";
      if (d.contains("size_error"))
        size = num(d["size_error"], "dl") + " / " + num(d["size_error"], "dw") + " / " + num(d["size_error"], "dh");
      md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n", run, seed, rounds, fresh, refresh, pr, acc,
                        num(d, "clip_fraction"), size);
    }
  }
  if (!t["missing"].empty()) {
    md += "\n## Not run yet\n\n";
    for (const auto& m : t["missing"]) md += "- `" + m.get<std::string>() + "`\n";
  }
  return md;
}

}  // namespace stal3d::report
