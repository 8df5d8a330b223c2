#include "stal3d/eval/kitti_eval.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <mutex>
#include <set>

#include "stal3d/eval/difficulty.h"
#include "stal3d/eval/overlaps.h"

namespace stal3d::eval {
namespace {

// The reference's "no detection assigned" score sentinel.
constexpr double kNoDetection = -10000000.0;

// A frame's objects and every overlap the protocol asks for, computed once for all classes.
struct PreparedFrame {
  const std::vector<data::KittiObject>* gt = nullptr;
  const std::vector<data::KittiObject>* det = nullptr;
  FrameOverlaps overlaps;
  int num_dontcare = 0;
  std::vector<double> dontcare_overlap;  // [det x dontcare], intersection over detection area
};

// clean_data of one frame for one class and difficulty; only objects that take part (label != -1)
// are listed, in file order, so the matching loops skip the rest for free.
struct FrameLabels {
  std::vector<int> gt_index;
  std::vector<int8_t> gt_label;
  std::vector<int> det_index;
  std::vector<int8_t> det_label;
};

struct LabelSet {
  std::vector<FrameLabels> frames;
  int64_t num_gt = 0;
};

struct FrameStats {
  int64_t tp = 0, fp = 0, fn = 0;
  double similarity = 0;
  bool has_similarity = false;
};

// Reused per-task buffers.
struct Scratch {
  std::vector<char> assigned, below_threshold;
  std::vector<double> delta;
};

// compute_statistics of the protocol (OpenPCDet's kitti_object_eval_python) on one frame.
FrameStats frame_statistics(const PreparedFrame& f, const FrameLabels& lab, int metric,
                            double min_overlap, bool compute_fp, double threshold, bool compute_aos,
                            std::vector<double>* tp_scores, Scratch& s) {
  FrameStats st;
  const auto& det = *f.det;
  const auto& gt = *f.gt;
  const size_t nd = lab.det_index.size();
  s.assigned.assign(nd, 0);
  s.below_threshold.assign(nd, 0);
  s.delta.clear();
  if (compute_fp) {
    for (size_t k = 0; k < nd; ++k) s.below_threshold[k] = det[lab.det_index[k]].score < threshold;
  }
  const std::vector<double>& ov = metric == kMetricBbox  ? f.overlaps.bbox
                                  : metric == kMetricBev ? f.overlaps.bev
                                                         : f.overlaps.box3d;
  const size_t stride = static_cast<size_t>(f.overlaps.num_gt);
  for (size_t g = 0; g < lab.gt_index.size(); ++g) {
    const int gi = lab.gt_index[g];
    int best = -1;
    double valid_detection = kNoDetection;
    double max_overlap = 0;
    bool assigned_ignored_det = false;
    for (size_t k = 0; k < nd; ++k) {
      if (s.assigned[k] || s.below_threshold[k]) continue;
      const int di = lab.det_index[k];
      const double o = ov[static_cast<size_t>(di) * stride + gi];
      if (!(o > min_overlap)) continue;
      if (!compute_fp) {
        // Recall thresholds: the highest-scoring candidate.
        if (det[di].score > valid_detection) {
          best = static_cast<int>(k);
          valid_detection = det[di].score;
        }
      } else if ((o > max_overlap || assigned_ignored_det) && lab.det_label[k] == kValid) {
        // PR values: the valid candidate of largest overlap ...
        max_overlap = o;
        best = static_cast<int>(k);
        valid_detection = 1;
        assigned_ignored_det = false;
      } else if (valid_detection == kNoDetection && lab.det_label[k] == kIgnored) {
        // ... and an ignored (too small) one only while nothing else was found.
        best = static_cast<int>(k);
        valid_detection = 1;
        assigned_ignored_det = true;
      }
    }
    if (valid_detection == kNoDetection) {
      if (lab.gt_label[g] == kValid) ++st.fn;
    } else if (lab.gt_label[g] == kIgnored || lab.det_label[best] == kIgnored) {
      s.assigned[best] = 1;
    } else {
      ++st.tp;
      if (tp_scores) tp_scores->push_back(det[lab.det_index[best]].score);
      if (compute_aos) s.delta.push_back(gt[gi].alpha - det[lab.det_index[best]].alpha);
      s.assigned[best] = 1;
    }
  }
  if (!compute_fp) return st;

  for (size_t k = 0; k < nd; ++k) {
    if (!(s.assigned[k] || lab.det_label[k] == kIgnored || s.below_threshold[k])) ++st.fp;
  }
  // DontCare regions absorb unmatched detections for the 2-D metric only.
  if (metric == kMetricBbox && f.num_dontcare > 0) {
    int64_t stuff = 0;
    for (int c = 0; c < f.num_dontcare; ++c) {
      for (size_t k = 0; k < nd; ++k) {
        if (s.assigned[k] || lab.det_label[k] == kIgnored || s.below_threshold[k]) continue;
        const double o =
            f.dontcare_overlap[static_cast<size_t>(lab.det_index[k]) * f.num_dontcare + c];
        if (o > min_overlap) {
          s.assigned[k] = 1;
          ++stuff;
        }
      }
    }
    st.fp -= stuff;
  }
  if (compute_aos) {
    // FPs contribute similarity 0; a frame with neither TP nor FP contributes nothing.
    double sum = 0;
    for (double d : s.delta) sum += (1.0 + std::cos(d)) / 2.0;
    st.similarity = sum;
    st.has_similarity = st.tp > 0 || st.fp > 0;
  }
  return st;
}

void finish_curve(PrCurve& c, const std::vector<double>& values) {
  std::array<double, kNumSamplePts> p{};
  for (size_t i = 0; i < values.size(); ++i) p[i] = values[i];
  for (size_t i = 0; i < values.size(); ++i) p[i] = *std::max_element(p.begin() + i, p.end());
  c.precision = p;
  c.ap_r11 = ap_r11(p);
  c.ap_r40 = ap_r40(p);
}

// One (class, difficulty, metric, overlap set): the recall thresholds, then TP/FP/FN per threshold.
void evaluate_curve(const std::vector<PreparedFrame>& frames, const LabelSet& labels, int metric,
                    double min_overlap, bool compute_aos, PrCurve& curve, PrCurve* aos_curve) {
  Scratch scratch;
  std::vector<double> tp_scores;
  for (size_t i = 0; i < frames.size(); ++i)
    frame_statistics(frames[i], labels.frames[i], metric, min_overlap, false, 0.0, false,
                     &tp_scores, scratch);
  curve.thresholds = recall_thresholds(std::move(tp_scores), labels.num_gt);
  const size_t nt = curve.thresholds.size();
  curve.tp.assign(nt, 0);
  curve.fp.assign(nt, 0);
  curve.fn.assign(nt, 0);
  std::vector<double> similarity(nt, 0.0);
  for (size_t i = 0; i < frames.size(); ++i) {
    const FrameLabels& lab = labels.frames[i];
    if (lab.gt_index.empty() && lab.det_index.empty()) continue;
    for (size_t t = 0; t < nt; ++t) {
      const FrameStats st = frame_statistics(frames[i], lab, metric, min_overlap, true,
                                             curve.thresholds[t], compute_aos, nullptr, scratch);
      curve.tp[t] += st.tp;
      curve.fp[t] += st.fp;
      curve.fn[t] += st.fn;
      if (st.has_similarity) similarity[t] += st.similarity;
    }
  }
  std::vector<double> precision(nt, 0.0), aos(nt, 0.0);
  for (size_t t = 0; t < nt; ++t) {
    const double denom = static_cast<double>(curve.tp[t] + curve.fp[t]);
    precision[t] = denom > 0 ? curve.tp[t] / denom : 0.0;
    aos[t] = denom > 0 ? similarity[t] / denom : 0.0;
  }
  finish_curve(curve, precision);
  if (aos_curve) {
    aos_curve->thresholds = curve.thresholds;
    aos_curve->tp = curve.tp;
    aos_curve->fp = curve.fp;
    aos_curve->fn = curve.fn;
    finish_curve(*aos_curve, aos);
  }
}

std::array<double, 3> overlaps_of(const EvalOptions& o, const std::string& cls, int set) {
  auto it = o.min_overlaps.find(cls);
  const ClassOverlaps c = it != o.min_overlaps.end() ? it->second : default_min_overlaps(cls);
  return set == kStrict ? c.strict : c.loose;
}

}  // namespace

const char* metric_name(int metric) {
  static const char* const kNames[kNumMetrics] = {"bbox", "bev", "3d", "aos"};
  TORCH_CHECK(metric >= 0 && metric < kNumMetrics, "metric must be 0..3, got ", metric);
  return kNames[metric];
}

ClassOverlaps default_min_overlaps(const std::string& cls) {
  struct Entry {
    const char* name;
    ClassOverlaps o;
  };
  static const Entry kTable[] = {
      {"Car", {{0.7, 0.7, 0.7}, {0.7, 0.5, 0.5}}},
      {"Pedestrian", {{0.5, 0.5, 0.5}, {0.5, 0.25, 0.25}}},
      {"Cyclist", {{0.5, 0.5, 0.5}, {0.5, 0.25, 0.25}}},
      {"Van", {{0.7, 0.7, 0.7}, {0.7, 0.5, 0.5}}},
      {"Person_sitting", {{0.5, 0.5, 0.5}, {0.5, 0.25, 0.25}}},
      {"Truck", {{0.7, 0.7, 0.7}, {0.7, 0.5, 0.5}}},
  };
  for (const auto& e : kTable)
    if (same_class(e.name, cls)) return e.o;
  TORCH_CHECK(false, "no default minimum overlaps for class '", cls,
              "' (known: Car, Pedestrian, Cyclist, Van, Person_sitting, Truck); set "
              "EvalOptions::min_overlaps for it");
}

const ClassResult& EvalResult::get(const std::string& cls, int overlap_set) const {
  for (const auto& r : results)
    if (same_class(r.cls, cls) && r.overlap_set == overlap_set) return r;
  TORCH_CHECK(false, "class '", cls, "' was not evaluated");
}

std::vector<double> recall_thresholds(std::vector<double> scores, int64_t num_gt) {
  std::sort(scores.begin(), scores.end(), std::greater<double>());
  std::vector<double> kept;
  double target = 0;
  const size_t n = scores.size();
  for (size_t i = 0; i < n; ++i) {
    const double left = static_cast<double>(i + 1) / static_cast<double>(num_gt);
    const double right =
        i + 1 < n ? static_cast<double>(i + 2) / static_cast<double>(num_gt) : left;
    // Skip this score when the next one lands strictly closer to the target recall.
    if (right - target < target - left && i + 1 < n) continue;
    kept.push_back(scores[i]);
    target += 1.0 / (kNumSamplePts - 1.0);
  }
  // At most 41 in exact arithmetic; guard the precision slots against rounding in `target`.
  if (kept.size() > static_cast<size_t>(kNumSamplePts)) kept.resize(kNumSamplePts);
  return kept;
}

double ap_r40(const std::array<double, kNumSamplePts>& p) {
  double sum = 0;
  for (int i = 1; i < kNumSamplePts; ++i) sum += p[i];
  return sum / 40.0 * 100.0;
}

double ap_r11(const std::array<double, kNumSamplePts>& p) {
  double sum = 0;
  for (int i = 0; i < kNumSamplePts; i += 4) sum += p[i];
  return sum / 11.0 * 100.0;
}

EvalResult evaluate_kitti(const std::vector<data::FrameAnnotations>& gt, const Predictions& pred,
                          const EvalOptions& options) {
  TORCH_CHECK(!options.classes.empty(), "evaluate_kitti: no classes to evaluate");
  std::set<std::string> ids;
  for (const auto& f : gt) {
    TORCH_CHECK(ids.insert(f.frame_id).second, "evaluate_kitti: ground-truth frame '", f.frame_id,
                "' is listed twice");
  }
  for (const auto& [id, dets] : pred) {
    TORCH_CHECK(ids.count(id), "evaluate_kitti: predictions for frame '", id,
                "', which is not in the ground truth (", gt.size(), " frames)");
  }
  // Resolve every class's overlaps before any work, so an unknown class fails fast.
  std::vector<std::array<std::array<double, 3>, kNumOverlapSets>> min_ov;
  for (const auto& cls : options.classes)
    min_ov.push_back({overlaps_of(options, cls, kStrict), overlaps_of(options, cls, kLoose)});

  static const std::vector<data::KittiObject> kNone;
  const int64_t num_frames = static_cast<int64_t>(gt.size());
  std::vector<PreparedFrame> frames(gt.size());
  std::exception_ptr error;
  std::mutex error_mutex;
#pragma omp parallel for schedule(dynamic, 16)
  for (int64_t i = 0; i < num_frames; ++i) {
    try {
      PreparedFrame& f = frames[i];
      f.gt = &gt[i].objects;
      auto it = pred.find(gt[i].frame_id);
      f.det = it != pred.end() ? &it->second : &kNone;
      f.overlaps = compute_frame_overlaps(*f.gt, *f.det);
      std::vector<int> dc;
      for (size_t j = 0; j < f.gt->size(); ++j)
        if (same_class((*f.gt)[j].type, "DontCare")) dc.push_back(static_cast<int>(j));
      f.num_dontcare = static_cast<int>(dc.size());
      f.dontcare_overlap.resize(f.det->size() * dc.size());
      for (size_t k = 0; k < f.det->size(); ++k)
        for (size_t c = 0; c < dc.size(); ++c)
          f.dontcare_overlap[k * dc.size() + c] =
              image_box_overlap((*f.det)[k].bbox, (*f.gt)[dc[c]].bbox, 0);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);

  const int num_classes = static_cast<int>(options.classes.size());
  std::vector<LabelSet> labels(num_classes * kNumDifficulties);
  for (int c = 0; c < num_classes; ++c) {
    for (int d = 0; d < kNumDifficulties; ++d) {
      LabelSet& ls = labels[c * kNumDifficulties + d];
      ls.frames.resize(gt.size());
      for (size_t i = 0; i < gt.size(); ++i) {
        FrameLabels& fl = ls.frames[i];
        const auto& g = *frames[i].gt;
        for (size_t j = 0; j < g.size(); ++j) {
          const ObjectLabel l =
              ground_truth_label(g[j], options.classes[c], d, options.gt_min_height_inclusive);
          if (l == kNotConsidered) continue;
          fl.gt_index.push_back(static_cast<int>(j));
          fl.gt_label.push_back(l);
          if (l == kValid) ++ls.num_gt;
        }
        const auto& dt = *frames[i].det;
        for (size_t k = 0; k < dt.size(); ++k) {
          const ObjectLabel l = detection_label(dt[k], options.classes[c], d);
          if (l == kNotConsidered) continue;
          fl.det_index.push_back(static_cast<int>(k));
          fl.det_label.push_back(l);
        }
      }
    }
  }

  EvalResult result;
  result.num_frames = num_frames;
  result.classes = options.classes;
  result.has_aos = options.compute_aos;
  for (int c = 0; c < num_classes; ++c) {
    for (int s = 0; s < kNumOverlapSets; ++s) {
      ClassResult r;
      r.cls = options.classes[c];
      r.overlap_set = s;
      r.min_overlap = min_ov[c][s];
      for (int d = 0; d < kNumDifficulties; ++d)
        r.num_gt[d] = labels[c * kNumDifficulties + d].num_gt;
      result.results.push_back(std::move(r));
    }
  }
  // Every (class, set, difficulty, metric) is independent: one task each, results in fixed slots,
  // so the numbers do not depend on the thread count.
  const int64_t num_tasks =
      static_cast<int64_t>(num_classes) * kNumOverlapSets * kNumDifficulties * 3;
#pragma omp parallel for schedule(dynamic, 1)
  for (int64_t task = 0; task < num_tasks; ++task) {
    try {
      const int metric = static_cast<int>(task % 3);
      const int d = static_cast<int>((task / 3) % kNumDifficulties);
      const int cs = static_cast<int>(task / (3 * kNumDifficulties));
      const int c = cs / kNumOverlapSets;
      ClassResult& r = result.results[cs];
      const bool aos = options.compute_aos && metric == kMetricBbox;
      evaluate_curve(frames, labels[c * kNumDifficulties + d], metric, r.min_overlap[metric], aos,
                     r.curves[metric][d], aos ? &r.curves[kMetricAos][d] : nullptr);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);

  for (auto& r : result.results) {
    for (int m = 0; m < kNumMetrics; ++m) {
      for (int d = 0; d < kNumDifficulties; ++d) {
        r.ap_r11[m][d] = r.curves[m][d].ap_r11;
        r.ap_r40[m][d] = r.curves[m][d].ap_r40;
        result.mean_r11[r.overlap_set][m][d] += r.ap_r11[m][d] / num_classes;
        result.mean_r40[r.overlap_set][m][d] += r.ap_r40[m][d] / num_classes;
      }
    }
  }
  return result;
}

}  // namespace stal3d::eval
