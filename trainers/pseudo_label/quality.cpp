#include "stal3d/trainers/pseudo_label/quality.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <numeric>

#include "stal3d/ops/iou3d.h"

namespace stal3d::trainers {
namespace {

// Greedy matching of `dets` (indices into the rows of iou, in descending score order) to the
// columns not yet taken; marks the taken columns and, per det, whether it matched.
std::vector<char> greedy_match(const at::Tensor& iou, const std::vector<int64_t>& dets, double thresh,
                               std::vector<char>& taken) {
  std::vector<char> matched(dets.size(), 0);
  if (dets.empty() || taken.empty()) return matched;
  const at::Tensor c = iou.to(at::kDouble).contiguous();
  const double* d = c.data_ptr<double>();
  const int64_t g = c.size(1);
  for (size_t k = 0; k < dets.size(); ++k) {
    const int64_t i = dets[k];
    int64_t best = -1;
    double best_iou = thresh;
    for (int64_t j = 0; j < g; ++j)
      if (!taken[static_cast<size_t>(j)] && d[i * g + j] >= best_iou) {
        if (best >= 0 && d[i * g + j] == best_iou) continue;  // first of equal IoUs
        best = j;
        best_iou = d[i * g + j];
      }
    if (best >= 0) {
      taken[static_cast<size_t>(best)] = 1;
      matched[k] = 1;
    }
  }
  return matched;
}

int64_t count(const std::vector<char>& flags) { return std::accumulate(flags.begin(), flags.end(), int64_t{0}); }

void finish(ClassQuality& q) {
  q.fn = q.num_gt - q.tp;
  q.fp = q.num_positive - q.tp;
  q.precision = q.num_positive > 0 ? static_cast<double>(q.tp) / q.num_positive : 0.0;
  q.recall = q.num_gt > 0 ? static_cast<double>(q.tp) / q.num_gt : 0.0;
}

// One frame's labels of one class against its ground truth of that class.
struct FrameClassMatch {
  int64_t num_gt = 0;
  std::vector<int64_t> positives;       // rows of the frame's labels, descending score
  std::vector<char> positive_matched;   // per positive
  const float* scores = nullptr;        // the frame's label scores
  int64_t num_ignored = 0;
  int64_t ignored_matched = 0;          // ground truth the positives missed, covered by an ignored label
};

double iou_thresh_of(const QualityOptions& o, int64_t cls) {
  return o.iou_thresholds.size() == 1 ? o.iou_thresholds[0] : o.iou_thresholds[static_cast<size_t>(cls - 1)];
}

void check_options(const QualityOptions& o, const char* who) {
  TORCH_CHECK(o.num_classes >= 1, who, ": num_classes must be >= 1, got ", o.num_classes);
  TORCH_CHECK(o.iou_thresholds.size() == 1 || static_cast<int64_t>(o.iou_thresholds.size()) == o.num_classes, who,
              ": expected 1 or ", o.num_classes, " IoU thresholds, got ", o.iou_thresholds.size());
}

// Calls on_match(cls, match) for every frame of `gt` and class 1..num_classes (options checked by
// the caller); bad frames are errors naming `who` and the frame.
template <class OnMatch>
void match_labels(const PseudoLabelMap& labels, const GtBoxMap& gt, const QualityOptions& o, const char* who,
                  OnMatch&& on_match) {
  for (const auto& [id, p] : labels)
    TORCH_CHECK(gt.count(id), who, ": frame ", id, " has pseudo-labels but no ground truth");
  for (const auto& [id, g] : gt) {
    const int64_t num_g = g.boxes.defined() ? g.boxes.size(0) : 0;
    TORCH_CHECK(num_g == 0 || (g.boxes.dim() == 2 && g.boxes.size(1) == 7 && g.classes.defined() &&
                               g.classes.dim() == 1 && g.classes.size(0) == num_g),
                who, ": frame ", id, ": expected ground-truth boxes [G, 7] and classes [G]");
    const at::Tensor g_boxes = num_g ? g.boxes.to(at::kFloat).contiguous() : at::zeros({0, 7}, at::kFloat);
    const at::Tensor g_cls = num_g ? g.classes.to(at::kLong).contiguous() : at::zeros({0}, at::kLong);
    const auto it = labels.find(id);
    const PseudoBoxes p = it == labels.end() || it->second.empty() ? PseudoBoxes::make_empty() : it->second;
    p.check(std::string(who) + ": frame " + id);
    for (int64_t i = 0; i < num_g; ++i) {
      const int64_t c = g_cls.data_ptr<int64_t>()[i];
      TORCH_CHECK(c >= 1 && c <= o.num_classes, who, ": frame ", id, ": ground-truth class ", c, " outside 1..",
                  o.num_classes);
    }
    const at::Tensor p_cls = p.classes.contiguous();
    const at::Tensor p_score = p.scores.contiguous();
    for (int64_t i = 0; i < p.size(); ++i) {
      const int64_t c = std::abs(p_cls.data_ptr<int64_t>()[i]);
      TORCH_CHECK(c >= 1 && c <= o.num_classes, who, ": frame ", id, ": pseudo-label class ",
                  p_cls.data_ptr<int64_t>()[i], " outside +-1..", o.num_classes);
    }
    const at::Tensor iou = p.empty() || num_g == 0 ? at::Tensor()
                                                   : ops::boxes_iou_3d(p.boxes.contiguous(), g_boxes);
    for (int64_t cls = 1; cls <= o.num_classes; ++cls) {
      const at::Tensor gi = g_cls.eq(cls).nonzero().view({-1});
      FrameClassMatch m;
      m.num_gt = gi.size(0);
      m.scores = p_score.data_ptr<float>();
      std::vector<int64_t> ign;
      for (int64_t i = 0; i < p.size(); ++i) {
        const int64_t c = p_cls.data_ptr<int64_t>()[i];
        if (c == cls) m.positives.push_back(i);
        if (c == -cls) ign.push_back(i);
      }
      // Descending score; ties keep the stored order.
      auto by_score = [s = m.scores](int64_t a, int64_t b) { return s[a] > s[b]; };
      std::stable_sort(m.positives.begin(), m.positives.end(), by_score);
      std::stable_sort(ign.begin(), ign.end(), by_score);
      m.num_ignored = static_cast<int64_t>(ign.size());
      m.positive_matched.assign(m.positives.size(), 0);
      if (m.num_gt > 0 && iou.defined()) {
        const at::Tensor cls_iou = iou.index_select(1, gi);
        std::vector<char> taken(static_cast<size_t>(m.num_gt), 0);
        m.positive_matched = greedy_match(cls_iou, m.positives, iou_thresh_of(o, cls), taken);
        m.ignored_matched = count(greedy_match(cls_iou, ign, iou_thresh_of(o, cls), taken));
      }
      on_match(cls, m);
    }
  }
}

}  // namespace

PseudoLabelQuality pseudo_label_quality(const PseudoLabelMap& labels, const GtBoxMap& gt,
                                        const QualityOptions& o) {
  check_options(o, "pseudo_label_quality");
  PseudoLabelQuality out;
  for (int64_t c = 1; c <= o.num_classes; ++c) {
    ClassQuality q;
    q.cls = c;
    q.iou_thresh = iou_thresh_of(o, c);
    out.classes.push_back(q);
  }
  match_labels(labels, gt, o, "pseudo_label_quality", [&](int64_t cls, const FrameClassMatch& m) {
    ClassQuality& q = out.classes[static_cast<size_t>(cls - 1)];
    q.num_gt += m.num_gt;
    q.num_positive += static_cast<int64_t>(m.positives.size());
    q.num_ignored += m.num_ignored;
    q.tp += count(m.positive_matched);
    q.ignored_on_missed_gt += m.ignored_matched;
  });
  out.total.iou_thresh = 0;
  for (ClassQuality& q : out.classes) {
    finish(q);
    out.total.num_gt += q.num_gt;
    out.total.num_positive += q.num_positive;
    out.total.tp += q.tp;
    out.total.num_ignored += q.num_ignored;
    out.total.ignored_on_missed_gt += q.ignored_on_missed_gt;
  }
  finish(out.total);
  return out;
}

std::vector<ClassMatches> positive_matches(const PseudoLabelMap& labels, const GtBoxMap& gt,
                                           const QualityOptions& o) {
  check_options(o, "positive_matches");
  std::vector<ClassMatches> out(static_cast<size_t>(o.num_classes));
  match_labels(labels, gt, o, "positive_matches", [&](int64_t cls, const FrameClassMatch& m) {
    ClassMatches& c = out[static_cast<size_t>(cls - 1)];
    c.num_gt += m.num_gt;
    for (size_t k = 0; k < m.positives.size(); ++k)
      c.detections.push_back({m.scores[m.positives[k]], m.positive_matched[k] != 0});
  });
  for (size_t c = 0; c < out.size(); ++c) out[c].cls = static_cast<int64_t>(c) + 1;
  return out;
}

}  // namespace stal3d::trainers
