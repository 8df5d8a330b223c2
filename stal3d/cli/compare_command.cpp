// `stal3d compare`: the AP table of several runs (their report.json) in the paper's format:
// AP_BEV / AP_3D, moderate, R40 per class and the mean, with the closed gap against a source-only
// and an oracle run. Written as Markdown and JSON; the final model of each run by default, or the
// best evaluation (selected with target labels, as the ST3D code bases select; the table says so).
// A --run folder may also be an evaluation folder of `stal3d eval --config --checkpoint --out`.
// --curves draws each run's AP at every evaluation of its metrics.jsonl, against the optimizer step:
// whether two runs part early and stay apart, or cross until the last evaluation, the final table
// cannot tell.

#include <c10/util/Exception.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/io/json_reader.h"
#include "stal3d/eval/closed_gap.h"
#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/viz/line_plot.h"

namespace stal3d::cli {
namespace {

struct CompareOptions {
  std::vector<std::string> runs;  // name=dir
  std::string source_only, oracle;
  std::string which = "final";
  std::string gap_class = "mean";  // the AP the closed gap is computed on: a class name or the mean
  std::string out;
  std::string title = "AP_BEV / AP_3D (moderate, R40) on the target val split";
  std::string curves;                              // PNG of the AP at every evaluation
  std::string curve_class, curve_metric = "3d";    // class: default the gap class
};

struct Run {
  std::string name, dir;
  nlohmann::json ap;  // {"Car": {"bev", "3d"}, ..., "mean": {...}}
};

// The run's AP of one class ("mean" too) and metric at each evaluation record of its metrics.jsonl,
// against the optimizer step the record was made at.
viz::PlotSeries ap_curve(const Run& run, const std::string& cls, const std::string& metric) {
  const std::string path = run.dir + "/metrics.jsonl";
  TORCH_CHECK(std::filesystem::exists(path), "--curves: run ", run.name, ": ", path,
              " missing (an evaluation folder has no curve)");
  const std::string key = "ap/" + cls + "_" + metric + "_moderate_r40";
  viz::PlotSeries s{run.name, {}, {}};
  for (const nlohmann::json& r : trainers::read_metrics(path)) {
    if (r.value("kind", "") != "eval" || !r.contains(key)) continue;
    s.x.push_back(r.value("step", 0.0));
    s.y.push_back(r[key].get<double>());
  }
  TORCH_CHECK(!s.x.empty(), "--curves: run ", run.name, ": ", path, " has no evaluation with ", key);
  return s;
}

void run_compare(const CompareOptions& o) {
  TORCH_CHECK(!o.runs.empty(), "compare: give at least one --run name=dir");
  TORCH_CHECK(o.which == "final" || o.which == "best", "--which: expected final or best, got ", o.which);
  std::vector<Run> runs;
  for (const std::string& r : o.runs) {
    const size_t eq = r.find('=');
    TORCH_CHECK(eq != std::string::npos && eq > 0, "--run ", r, ": expected name=run_folder");
    Run run{r.substr(0, eq), r.substr(eq + 1), {}};
    const std::string path = run.dir + "/report.json";
    const std::string summary = run.dir + "/summary.json";
    if (!std::filesystem::exists(path) && std::filesystem::exists(summary)) {
      // An evaluation folder of `stal3d eval --config --checkpoint --out` (a model-zoo checkpoint,
      // say): its one evaluation is both the final and the best.
      run.ap = io::load_json_file(summary);
      TORCH_CHECK(run.ap.is_object() && run.ap.contains("mean"), summary, ": expected the AP summary of stal3d eval");
      runs.push_back(run);
      continue;
    }
    TORCH_CHECK(std::filesystem::exists(path), "--run ", r, ": ", run.dir,
                " holds neither a run's report.json nor an evaluation's summary.json");
    const nlohmann::json report = io::load_json_file(path);
    TORCH_CHECK(report.contains(o.which) && report[o.which].is_object() && report[o.which].contains("ap"), path,
                ": no '", o.which, "' evaluation (did the run finish?)");
    run.ap = report[o.which]["ap"];
    runs.push_back(run);
  }
  auto find = [&](const std::string& name) -> const Run* {
    for (const Run& r : runs)
      if (r.name == name) return &r;
    TORCH_CHECK(name.empty(), "compare: '", name, "' is not one of the --run names");
    return nullptr;
  };
  const Run* src = find(o.source_only);
  const Run* ora = find(o.oracle);
  std::vector<std::string> classes;
  for (const auto& [k, v] : runs.front().ap.items())
    if (k != "mean") classes.push_back(k);
  // The table reads each class of the first run, and the mean, from every run: a run that lacks one
  // is named here rather than failing inside the JSON library.
  for (const Run& r : runs)
    for (const std::string& c : [&] { auto all = classes; all.push_back("mean"); return all; }()) {
      const bool ok = r.ap.contains(c) && r.ap[c].is_object() && r.ap[c].contains("bev") && r.ap[c]["bev"].is_number() &&
                      r.ap[c].contains("3d") && r.ap[c]["3d"].is_number();
      TORCH_CHECK(ok, "--run ", r.name, "=", r.dir, ": its AP has no numeric '", c,
                  "' bev / 3d figures (every run needs the classes of the first run and their mean)");
    }

  TORCH_CHECK(o.gap_class == "mean" || runs.front().ap.contains(o.gap_class), "--gap-class ", o.gap_class,
              ": not a class of the runs (expected mean or one of their classes)");
  const bool says_best = o.title.find("best evaluation") != std::string::npos;
  std::string md = "### " + o.title +
                   (o.which == "best" && !says_best ? " (best evaluation, selected with target labels)" : "") +
                   "\n\n| method |";
  for (const auto& c : classes) md += " " + c + " |";
  md += " mean |";
  const bool gap = src && ora;
  if (gap) md += " closed gap (BEV / 3D) |";
  md += "\n|---|";
  for (size_t i = 0; i < classes.size() + 1 + (gap ? 1 : 0); ++i) md += "---|";
  md += "\n";
  nlohmann::json out = {{"which", o.which}, {"metric", "AP_BEV / AP_3D, moderate, R40"}, {"rows", nlohmann::json::array()}};
  for (const Run& r : runs) {
    md += "| " + r.name + " |";
    nlohmann::json row = {{"name", r.name}, {"run", r.dir}, {"ap", r.ap}};
    for (const auto& c : classes)
      md += fmt::format(" {:.2f} / {:.2f} |", r.ap[c]["bev"].get<double>(), r.ap[c]["3d"].get<double>());
    md += fmt::format(" {:.2f} / {:.2f} |", r.ap["mean"]["bev"].get<double>(), r.ap["mean"]["3d"].get<double>());
    if (gap) {
      std::string cell;
      for (const char* m : {"bev", "3d"}) {
        const double s = src->ap[o.gap_class][m], a = ora->ap[o.gap_class][m], v = r.ap[o.gap_class][m];
        if (a == s) {
          cell += std::string(cell.empty() ? "" : " / ") + "n/a";
          row["closed_gap"][m] = nullptr;
        } else {
          const double g = eval::closed_gap(v, s, a);
          // Rounded to the printed digit first, so a tiny negative gap does not print as "-0.0 %".
          const double shown = std::round(g * 10.0) / 10.0;
          cell += (cell.empty() ? "" : " / ") + fmt::format("{:+.1f} %", shown == 0.0 ? 0.0 : shown);
          row["closed_gap"][m] = g;
        }
      }
      md += " " + cell + " |";
    }
    md += "\n";
    out["rows"].push_back(row);
  }
  if (gap) {
    md += "\nclosed gap = (AP - AP_" + o.source_only + ") / (AP_" + o.oracle + " - AP_" + o.source_only + ") of " +
          (o.gap_class == "mean" ? std::string("the mean") : o.gap_class) + ".\n";
    for (const char* m : {"bev", "3d"}) {
      if (ora->ap[o.gap_class][m].get<double>() < src->ap[o.gap_class][m].get<double>())
        md += std::string("\nNote: the oracle is below source-only in AP_") + (std::string(m) == "bev" ? "BEV" : "3D") +
              " (" + o.gap_class + "), so the closed gap there is not meaningful (an under-trained oracle?).\n";
    }
    out["closed_gap_of"] = o.gap_class;
  }
  if (!o.curves.empty()) {
    TORCH_CHECK(o.curve_metric == "bev" || o.curve_metric == "3d", "--curve-metric: expected bev or 3d, got ",
                o.curve_metric);
    const std::string cls = o.curve_class.empty() ? o.gap_class : o.curve_class;
    std::vector<viz::PlotSeries> series;
    for (const Run& r : runs) series.push_back(ap_curve(r, cls, o.curve_metric));
    viz::LinePlotOptions po;
    po.title = cls + (o.curve_metric == "3d" ? " AP_3D" : " AP_BEV") + " (moderate, R40) at each evaluation";
    po.x_label = "optimizer step";
    po.y_label = "AP";
    const std::filesystem::path p(o.curves);
    if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
    viz::write_line_plot(o.curves, series, po);
    for (const viz::PlotSeries& c : series) {
      nlohmann::json points = nlohmann::json::array();
      for (size_t i = 0; i < c.x.size(); ++i) points.push_back({c.x[i], c.y[i]});
      out["curves"][c.name] = points;
    }
    out["curves_of"] = {{"class", cls}, {"metric", o.curve_metric}, {"png", o.curves}};
    md += "\nCurves: " + o.curves + " (" + cls + " AP_" + (o.curve_metric == "3d" ? "3D" : "BEV") +
          " at each evaluation against the optimizer step).\n";
  }
  std::cout << md;
  if (!o.out.empty()) {
    const std::filesystem::path p(o.out);
    if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
    write_file_atomic(o.out + ".md", md);
    write_file_atomic(o.out + ".json", out.dump(2) + "\n");
    std::cout << "wrote " << o.out << ".md and " << o.out << ".json\n";
  }
}

}  // namespace

void register_compare(CLI::App& app, Action* action) {
  auto o = std::make_shared<CompareOptions>();
  CLI::App* sub = app.add_subcommand("compare", "AP table of finished runs with the closed gap");
  sub->add_option("--run", o->runs, "name=run folder (report.json) or stal3d eval --out folder (summary.json); repeat, in table order")->required();
  sub->add_option("--source-only", o->source_only, "name of the source-only run (closed gap)");
  sub->add_option("--oracle", o->oracle, "name of the oracle run (closed gap)");
  sub->add_option("--which", o->which, "final (default) or best evaluation of each run")->capture_default_str();
  sub->add_option("--gap-class", o->gap_class, "the AP the closed gap uses: a class (e.g. Car) or mean")
      ->capture_default_str();
  sub->add_option("--title", o->title, "table title")->capture_default_str();
  sub->add_option("--out", o->out, "write <out>.md and <out>.json");
  sub->add_option("--curves", o->curves, "write a PNG of each run's AP at every evaluation (from its metrics.jsonl)");
  sub->add_option("--curve-class", o->curve_class, "the class the curves show (default: --gap-class)");
  sub->add_option("--curve-metric", o->curve_metric, "bev or 3d")->capture_default_str();
  sub->callback([o, action] { *action = [o] { run_compare(*o); }; });
}

}  // namespace stal3d::cli
