#include "stal3d/trainers/pseudo_label/calibration.h"

#include <c10/util/Exception.h>

#include <algorithm>

namespace stal3d::trainers {
namespace {

double per_class(const std::vector<double>& values, size_t index) {
  return values.size() == 1 ? values[0] : values[index];
}

void check_precisions(const std::vector<double>& pos, const std::vector<double>& neg, size_t num_classes) {
  TORCH_CHECK(!pos.empty() && pos.size() == neg.size(),
              "precision_thresholds: pos_precision and neg_precision need the same number (>= 1) of values, got ",
              pos.size(), " and ", neg.size());
  TORCH_CHECK(pos.size() == 1 || pos.size() == num_classes, "precision_thresholds: expected 1 or ", num_classes,
              " precision values, got ", pos.size());
  for (size_t i = 0; i < pos.size(); ++i)
    TORCH_CHECK(0 < neg[i] && neg[i] <= pos[i] && pos[i] <= 1,
                "precision_thresholds: need 0 < neg_precision <= pos_precision <= 1, got ", neg[i], " and ", pos[i]);
}

nlohmann::json point_json(const std::optional<ScoreAtPrecision>& p) {
  if (!p) return "fallback";
  return {{"score", p->score}, {"precision", p->precision}, {"recall", p->recall}};
}

}  // namespace

std::optional<ScoreAtPrecision> score_at_precision(const ClassMatches& matches, double precision) {
  std::vector<ScoredMatch> d = matches.detections;
  std::stable_sort(d.begin(), d.end(), [](const ScoredMatch& a, const ScoredMatch& b) { return a.score > b.score; });
  std::optional<ScoreAtPrecision> best;
  int64_t tp = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    tp += d[i].matched ? 1 : 0;
    // A threshold keeps every tie of the score it sits on: only whole tie groups are cut points.
    if (i + 1 < d.size() && d[i + 1].score == d[i].score) continue;
    const double p = static_cast<double>(tp) / static_cast<double>(i + 1);
    if (p >= precision) {
      const double r = matches.num_gt > 0 ? static_cast<double>(tp) / static_cast<double>(matches.num_gt) : 0.0;
      best = ScoreAtPrecision{d[i].score, p, r};
    }
  }
  return best;
}

PrecisionCalibration precision_thresholds(const std::vector<ClassMatches>& matches,
                                          const std::vector<double>& pos_precision,
                                          const std::vector<double>& neg_precision,
                                          const PseudoLabelThresholds& fallback) {
  TORCH_CHECK(!matches.empty(), "precision_thresholds: no classes");
  check_precisions(pos_precision, neg_precision, matches.size());
  validate(fallback);
  PrecisionCalibration out;
  out.thresholds.pos.clear();  // the defaults (ST3D's values) are no class's
  out.thresholds.neg.clear();
  for (size_t i = 0; i < matches.size(); ++i) {
    const ClassMatches& m = matches[i];
    TORCH_CHECK(m.cls == static_cast<int64_t>(i) + 1, "precision_thresholds: expected class ", i + 1, " at index ",
                i, ", got ", m.cls);
    PrecisionCalibration::Class c;
    c.cls = m.cls;
    c.num_gt = m.num_gt;
    c.num_detections = static_cast<int64_t>(m.detections.size());
    c.pos = score_at_precision(m, per_class(pos_precision, i));
    c.neg = score_at_precision(m, per_class(neg_precision, i));
    const double pos = c.pos ? c.pos->score : fallback.pos_for(m.cls);
    const double neg = c.neg ? c.neg->score : fallback.neg_for(m.cls);
    out.thresholds.pos.push_back(pos);
    // Only a fallback pos can sit below a calibrated neg (a lower precision never cuts higher).
    out.thresholds.neg.push_back(std::min(neg, pos));
    out.classes.push_back(c);
  }
  validate(out.thresholds);
  return out;
}

nlohmann::json calibration_json(const PrecisionCalibration& c, const std::vector<std::string>& class_names) {
  nlohmann::json j = nlohmann::json::object();
  for (const PrecisionCalibration::Class& k : c.classes) {
    const std::string name =
        k.cls >= 1 && k.cls <= static_cast<int64_t>(class_names.size()) ? class_names[k.cls - 1] : std::to_string(k.cls);
    j[name] = {{"num_gt", k.num_gt}, {"detections", k.num_detections}, {"pos", point_json(k.pos)},
               {"neg", point_json(k.neg)}};
  }
  j["thresholds"] = {{"pos", c.thresholds.pos}, {"neg", c.thresholds.neg}};
  return j;
}

}  // namespace stal3d::trainers
