#include "stal3d/trainers/logging/metrics_plots.h"

#include <cmath>
#include <filesystem>
#include <map>

#include "stal3d/trainers/logging/metrics_log.h"
#include "stal3d/viz/line_plot.h"

namespace stal3d::trainers {
namespace {

// Series of every numeric key with `prefix` in the records of `kind`, against `x_key` (falling back
// to `x_fallback`, then the record's index).
std::vector<viz::PlotSeries> collect(const std::vector<nlohmann::json>& records, const std::string& kind,
                                const std::string& prefix, const std::string& x_key, const std::string& x_fallback) {
  std::map<std::string, viz::PlotSeries> by_name;
  int64_t index = 0;
  for (const nlohmann::json& r : records) {
    if (r.value("kind", std::string()) != kind) continue;
    double x = static_cast<double>(index++);
    if (r.contains(x_key) && r[x_key].is_number())
      x = r[x_key].get<double>();
    else if (r.contains(x_fallback) && r[x_fallback].is_number())
      x = r[x_fallback].get<double>();
    for (const auto& item : r.items()) {
      if (item.key().rfind(prefix, 0) != 0) continue;
      // null: a non-finite value written by the log; it breaks the line.
      if (!item.value().is_number() && !item.value().is_null()) continue;
      viz::PlotSeries& s = by_name[item.key()];
      s.name = item.key();
      s.x.push_back(x);
      s.y.push_back(item.value().is_number() ? item.value().get<double>() : std::nan(""));
    }
  }
  std::vector<viz::PlotSeries> out;
  for (auto& [name, s] : by_name) out.push_back(std::move(s));
  return out;
}

bool has_finite_point(const std::vector<viz::PlotSeries>& series) {
  for (const viz::PlotSeries& s : series)
    for (size_t i = 0; i < s.y.size(); ++i)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) return true;
  return false;
}

}  // namespace

std::vector<std::string> plot_metrics(const std::string& metrics_path, const std::string& out_dir) {
  const std::vector<nlohmann::json> records = read_metrics(metrics_path);
  struct Spec {
    const char* file;
    const char* kind;
    const char* prefix;
    const char* x_key;
    const char* x_fallback;
    const char* title;
    const char* y_label;
  };
  const Spec specs[] = {
      {"loss.png", "step", kLossPrefix, "step", "step", "Loss terms", "loss"},
      {"ap.png", "eval", kApPrefix, "round", "epoch", "AP per round", "AP %"},
      {"pseudo_labels.png", "round", kPseudoPrefix, "round", "epoch", "Pseudo-labels per round", "count"},
      {"pseudo_label_quality.png", "round", kQualityPrefix, "round", "epoch",
       "Pseudo-label precision / recall (fresh round, memory bank)", "fraction"},
      {"size_error.png", "eval", kSizePrefix, "epoch", "round", "Mean size error of matched detections",
       "pred - gt (m)"},
      {"centre_error.png", "eval", kCentrePrefix, "epoch", "round",
       "Vertical fit of matched detections: centre height error (m), share of vertical misses",
       "m / fraction"},
      {"diagnostics.png", "epoch", kDiagPrefix, "epoch", "step",
       "Epoch means: clipping share, domain accuracy, adversarial and detection terms", "value"},
  };
  std::vector<std::string> written;
  for (const Spec& spec : specs) {
    const std::vector<viz::PlotSeries> series = collect(records, spec.kind, spec.prefix, spec.x_key, spec.x_fallback);
    if (!has_finite_point(series)) continue;
    viz::LinePlotOptions o;
    o.title = spec.title;
    o.x_label = spec.x_key;
    o.y_label = spec.y_label;
    const std::string path = (std::filesystem::path(out_dir) / spec.file).string();
    viz::write_line_plot(path, series, o);
    written.push_back(path);
  }
  return written;
}

}  // namespace stal3d::trainers
