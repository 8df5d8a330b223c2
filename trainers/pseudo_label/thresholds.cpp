#include "stal3d/trainers/pseudo_label/thresholds.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>

namespace stal3d::trainers {
namespace {

double lookup(const std::vector<double>& values, int64_t cls, const char* name) {
  TORCH_CHECK(!values.empty(), "pseudo-label thresholds: ", name, " is empty");
  if (values.size() == 1) return values[0];
  TORCH_CHECK(cls >= 1 && cls <= static_cast<int64_t>(values.size()), "pseudo-label thresholds: ", name,
              " has ", values.size(), " values (classes 1..", values.size(), "), got class ", cls);
  return values[static_cast<size_t>(cls - 1)];
}

}  // namespace

double PseudoLabelThresholds::pos_for(int64_t cls) const { return lookup(pos, cls, "pos"); }
double PseudoLabelThresholds::neg_for(int64_t cls) const { return lookup(neg, cls, "neg"); }

void validate(const PseudoLabelThresholds& t) {
  TORCH_CHECK(!t.pos.empty() && !t.neg.empty(), "pseudo-label thresholds: pos and neg need at least one value, got ",
              t.pos.size(), " and ", t.neg.size());
  TORCH_CHECK(t.pos.size() == 1 || t.neg.size() == 1 || t.pos.size() == t.neg.size(),
              "pseudo-label thresholds: pos has ", t.pos.size(), " values and neg ", t.neg.size(),
              "; expected one value or one per class in both");
  for (double v : t.pos) TORCH_CHECK(v >= 0 && v <= 1, "pseudo-label thresholds: pos values must lie in [0, 1], got ", v);
  for (double v : t.neg) TORCH_CHECK(v >= 0 && v <= 1, "pseudo-label thresholds: neg values must lie in [0, 1], got ", v);
  const int64_t n = static_cast<int64_t>(std::max(t.pos.size(), t.neg.size()));
  for (int64_t c = 1; c <= n; ++c)
    TORCH_CHECK(t.neg_for(c) <= t.pos_for(c), "pseudo-label thresholds: class ", c, " has neg ", t.neg_for(c),
                " above pos ", t.pos_for(c));
}

PseudoBoxes select_pseudo_labels(const nn::FramePredictions& p, const PseudoLabelThresholds& t) {
  if (!p.boxes.defined() || p.boxes.size(0) == 0) return PseudoBoxes::make_empty();
  const int64_t n = p.boxes.size(0);
  TORCH_CHECK(p.boxes.dim() == 2 && p.boxes.size(1) == 7, "select_pseudo_labels: boxes must be [P, 7], got ",
              p.boxes.sizes());
  for (const at::Tensor* v : {&p.scores, &p.labels, &p.cls_scores, &p.iou_scores})
    TORCH_CHECK(v->defined() && v->dim() == 1 && v->size(0) == n,
                "select_pseudo_labels: scores, labels, cls_scores and iou_scores must be [", n, "], got ",
                v->defined() ? v->sizes() : at::IntArrayRef{});
  const at::Tensor labels = p.labels.to(at::kCPU, at::kLong).contiguous();
  const at::Tensor scores = p.scores.to(at::kCPU, at::kFloat).contiguous();
  const int64_t* lab = labels.data_ptr<int64_t>();
  const float* sc = scores.data_ptr<float>();
  std::vector<int64_t> keep;
  std::vector<int64_t> signed_classes;
  for (int64_t i = 0; i < n; ++i) {
    TORCH_CHECK(lab[i] >= 1, "select_pseudo_labels: labels are 1-based, got ", lab[i], " at row ", i);
    const double s = sc[i];
    if (s < t.neg_for(lab[i])) continue;
    keep.push_back(i);
    signed_classes.push_back(s >= t.pos_for(lab[i]) ? lab[i] : -lab[i]);
  }
  const at::Tensor index = at::tensor(keep, at::kLong);
  PseudoBoxes out;
  out.boxes = p.boxes.to(at::kCPU, at::kFloat).index_select(0, index).contiguous();
  out.classes = at::tensor(signed_classes, at::kLong);
  out.scores = scores.index_select(0, index);
  out.cls_scores = p.cls_scores.to(at::kCPU, at::kFloat).index_select(0, index);
  out.iou_scores = p.iou_scores.to(at::kCPU, at::kFloat).index_select(0, index);
  out.counters = at::zeros({static_cast<int64_t>(keep.size())}, at::kLong);
  return out;
}

PseudoBoxes apply_thresholds(const PseudoBoxes& c, const PseudoLabelThresholds& t) {
  if (c.empty()) return PseudoBoxes::make_empty();
  c.check("apply_thresholds: candidates");
  const at::Tensor classes = c.classes.contiguous();
  const at::Tensor scores = c.scores.contiguous();
  const int64_t* cls = classes.data_ptr<int64_t>();
  const float* sc = scores.data_ptr<float>();
  std::vector<int64_t> keep, signed_classes;
  for (int64_t i = 0; i < c.size(); ++i) {
    TORCH_CHECK(cls[i] >= 1, "apply_thresholds: candidates must have positive classes, got ", cls[i], " at row ", i);
    if (sc[i] < t.neg_for(cls[i])) continue;
    keep.push_back(i);
    signed_classes.push_back(sc[i] >= t.pos_for(cls[i]) ? cls[i] : -cls[i]);
  }
  PseudoBoxes out = c.index_select(at::tensor(keep, at::kLong));
  out.classes = at::tensor(signed_classes, at::kLong);
  return out;
}

PseudoLabelThresholds quantile_thresholds(const PseudoLabelMap& candidates, const std::vector<double>& pos_q,
                                          const std::vector<double>& neg_q, int64_t num_classes,
                                          const PseudoLabelThresholds& fallback) {
  TORCH_CHECK(num_classes >= 1, "quantile_thresholds: num_classes must be >= 1, got ", num_classes);
  const PseudoLabelThresholds q{pos_q, neg_q};
  validate(q);  // same shape rules as thresholds, values in [0, 1]
  std::vector<std::vector<float>> by_class(static_cast<size_t>(num_classes));
  for (const auto& [id, boxes] : candidates) {
    if (boxes.empty()) continue;
    const at::Tensor classes = boxes.classes.contiguous(), scores = boxes.scores.contiguous();
    for (int64_t i = 0; i < boxes.size(); ++i) {
      const int64_t c = std::abs(classes.data_ptr<int64_t>()[i]);
      TORCH_CHECK(c >= 1 && c <= num_classes, "quantile_thresholds: frame ", id, " has class ", c, " beyond 1..",
                  num_classes);
      by_class[static_cast<size_t>(c - 1)].push_back(scores.data_ptr<float>()[i]);
    }
  }
  auto quantile = [](const std::vector<float>& sorted, double p) {
    const double pos = p * static_cast<double>(sorted.size() - 1);
    const size_t lo = static_cast<size_t>(std::floor(pos));
    const size_t hi = std::min(lo + 1, sorted.size() - 1);
    return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
  };
  PseudoLabelThresholds out;
  out.pos.clear();  // the struct's defaults are one value each
  out.neg.clear();
  for (int64_t c = 1; c <= num_classes; ++c) {
    std::vector<float>& s = by_class[static_cast<size_t>(c - 1)];
    if (s.empty()) {
      out.pos.push_back(fallback.pos_for(c));
      out.neg.push_back(fallback.neg_for(c));
      continue;
    }
    std::sort(s.begin(), s.end());
    out.pos.push_back(quantile(s, q.pos_for(c)));
    out.neg.push_back(quantile(s, q.neg_for(c)));
  }
  return out;
}

}  // namespace stal3d::trainers
