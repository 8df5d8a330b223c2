#include "stal3d/trainers/pseudo_label/pseudo_label_round.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <filesystem>
#include <numeric>
#include <sstream>

#include "stal3d/trainers/evaluation/evaluate_model.h"
#include "stal3d/trainers/pseudo_label/calibration.h"
#include "stal3d/trainers/pseudo_label/quality.h"
#include "stal3d/trainers/pseudo_label/round_file.h"
#include "stal3d/trainers/pseudo_label/thresholds.h"

namespace stal3d::trainers {
namespace {

const char* rule_name(config::ThresholdRule r) {
  switch (r) {
    case config::ThresholdRule::kFixed: return "fixed";
    case config::ThresholdRule::kQuantile: return "quantile (quantile_from first_round)";
    case config::ThresholdRule::kSourcePrecision: return "source_precision";
  }
  return "?";
}

MemoryBankOptions bank_options(const config::PseudoLabelConfig& c) {
  MemoryBankOptions o;
  o.enabled = c.memory_ensemble;
  o.iou_thresh = c.memory_iou_thresh;
  o.voting = c.memory_voting;
  o.ignore_after = c.ignore_after;
  o.remove_after = c.remove_after;
  validate(o);
  return o;
}

// Car 0.7, everything else 0.5 (the KITTI overlaps the paper evaluates with).
std::vector<double> quality_thresholds(const data::DatasetConfig& d) {
  std::vector<double> t;
  for (const std::string& name : d.class_names) t.push_back(name == "Car" || name == "Van" || name == "Truck" ? 0.7 : 0.5);
  return t;
}

PseudoLabelThresholds fixed_thresholds(const config::PseudoLabelConfig& c) {
  PseudoLabelThresholds t;
  t.pos = c.pos_thresh;
  t.neg = c.neg_thresh;
  validate(t);
  return t;
}

nlohmann::json quality_json(const PseudoLabelQuality& q, const data::DatasetConfig& d) {
  auto one = [](const ClassQuality& c) {
    return nlohmann::json{{"iou_thresh", c.iou_thresh}, {"num_gt", c.num_gt},    {"positive", c.num_positive},
                          {"tp", c.tp},                 {"fp", c.fp},            {"fn", c.fn},
                          {"precision", c.precision},   {"recall", c.recall},    {"ignored", c.num_ignored},
                          {"ignored_on_missed_gt", c.ignored_on_missed_gt}};
  };
  nlohmann::json j = nlohmann::json::object();
  for (const ClassQuality& c : q.classes) j[d.class_names.at(c.cls - 1)] = one(c);
  j["total"] = one(q.total);
  return j;
}

// Every post-processed detection of the frames `indices`, classes positive.
PseudoLabelMap candidate_boxes(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset,
                               const std::vector<int64_t>& indices, const data::VoxelGridOptions& voxels,
                               const std::string& progress_label) {
  PseudoLabelThresholds everything;
  everything.pos = {0.0};
  everything.neg = {0.0};
  PseudoLabelMap candidates;
  predict_dataset(
      model, dataset, indices, PseudoLabelRounds::kPredictBatch, voxels,
      [&](int64_t index, const nn::FramePredictions& p) {
        candidates[dataset->frame_id(index)] = select_pseudo_labels(p, everything);
      },
      progress_label);
  return candidates;
}

// The dataset's own labels (positive classes), frame by frame.
GtBoxMap ground_truth(const data::Dataset& dataset) {
  GtBoxMap gt;
  for (int64_t i = 0; i < dataset.size(); ++i) {
    const data::Frame f = dataset.load(i);
    const at::Tensor keep = f.gt_classes > 0;
    gt[f.id] = GtBoxes{f.gt_boxes.index({keep}), f.gt_classes.index({keep})};
  }
  return gt;
}

}  // namespace

PseudoLabelRounds::PseudoLabelRounds(const config::PseudoLabelConfig& config, std::string dir)
    : config_(config), dir_(std::move(dir)), bank_(bank_options(config)) {
  std::filesystem::create_directories(dir_);
}

std::string PseudoLabelRounds::round_path(int64_t round) const { return round_file_path(dir_, round); }

bool PseudoLabelRounds::frozen_thresholds() const {
  return config_.threshold_rule == config::ThresholdRule::kSourcePrecision ||
         (config_.threshold_rule == config::ThresholdRule::kQuantile && !config_.quantile_each_round);
}

void PseudoLabelRounds::set_thresholds(const PseudoLabelThresholds& thresholds) {
  TORCH_CHECK(config_.threshold_rule == config::ThresholdRule::kSourcePrecision,
              "pseudo-labels: set_thresholds is for the source_precision rule only");
  TORCH_CHECK(round_ < 0, "pseudo-labels: thresholds are set before the first round, not after round ", round_);
  validate(thresholds);
  first_thresholds_ = thresholds;
}

nlohmann::json PseudoLabelRounds::generate(nn::Detector& model, const std::shared_ptr<const data::Dataset>& target,
                                           const data::VoxelGridOptions& voxels, int64_t epoch, bool show_progress) {
  std::vector<int64_t> all(static_cast<size_t>(target->size()));
  std::iota(all.begin(), all.end(), int64_t{0});
  return merge(predict(model, target, all, voxels, epoch, show_progress), target, true);
}

PseudoLabelMap PseudoLabelRounds::predict(nn::Detector& model, const std::shared_ptr<const data::Dataset>& target,
                                          const std::vector<int64_t>& indices, const data::VoxelGridOptions& voxels,
                                          int64_t epoch, bool show_progress) const {
  return candidate_boxes(model, target, indices, voxels,
                         show_progress ? "pseudo-labels epoch " + std::to_string(epoch) : "");
}

nlohmann::json PseudoLabelRounds::calibrate(nn::Detector& model, const std::shared_ptr<const data::Dataset>& source_val,
                                            const data::VoxelGridOptions& voxels, bool show_progress) {
  TORCH_CHECK(source_val->has_labels(), "pseudo-labels: the source_precision rule calibrates on the labelled source ",
              "val split, but ", source_val->config().root, " has no labels");
  std::vector<int64_t> all(static_cast<size_t>(source_val->size()));
  std::iota(all.begin(), all.end(), int64_t{0});
  const PseudoLabelMap candidates =
      candidate_boxes(model, source_val, all, voxels, show_progress ? "threshold calibration (source val)" : "");
  QualityOptions qo;
  qo.iou_thresholds = config_.calibration_iou.empty() ? quality_thresholds(source_val->config()) : config_.calibration_iou;
  qo.num_classes = static_cast<int64_t>(source_val->config().class_names.size());
  TORCH_CHECK(qo.iou_thresholds.size() == 1 || static_cast<int64_t>(qo.iou_thresholds.size()) == qo.num_classes,
              "pseudo-labels: calibration_iou needs 1 or ", qo.num_classes, " values (one per class), got ",
              qo.iou_thresholds.size());
  const PrecisionCalibration c = precision_thresholds(positive_matches(candidates, ground_truth(*source_val), qo),
                                                      config_.pos_precision, config_.neg_precision,
                                                      fixed_thresholds(config_));
  set_thresholds(c.thresholds);
  nlohmann::json out = calibration_json(c, source_val->config().class_names);
  out["frames"] = source_val->size();
  out["pos_precision"] = config_.pos_precision;
  out["neg_precision"] = config_.neg_precision;
  out["iou"] = qo.iou_thresholds;
  return out;
}

PseudoLabelThresholds PseudoLabelRounds::thresholds_for(const PseudoLabelMap& candidates, int64_t num_classes) const {
  const PseudoLabelThresholds fixed = fixed_thresholds(config_);
  if (config_.threshold_rule == config::ThresholdRule::kFixed) return fixed;
  if (config_.threshold_rule == config::ThresholdRule::kSourcePrecision) {
    TORCH_CHECK(first_thresholds_.has_value(),
                "pseudo-labels: the source_precision rule needs its calibrated thresholds (set_thresholds) before "
                "the first round");
    return *first_thresholds_;
  }
  if (!config_.quantile_each_round && first_thresholds_) return *first_thresholds_;
  return quantile_thresholds(candidates, config_.pos_quantile, config_.neg_quantile, num_classes, fixed);
}

nlohmann::json PseudoLabelRounds::merge(PseudoLabelMap candidates, const std::shared_ptr<const data::Dataset>& target,
                                        bool publish) {
  const int64_t round = round_ + 1;
  const int64_t num_classes = static_cast<int64_t>(target->config().class_names.size());
  const PseudoLabelThresholds thresholds = thresholds_for(candidates, num_classes);
  if (!first_thresholds_) first_thresholds_ = thresholds;
  int64_t num_candidates = 0;
  PseudoLabelMap fresh;
  for (auto& [id, c] : candidates) {
    num_candidates += c.size();
    fresh.emplace(id, apply_thresholds(c, thresholds));
  }
  candidates.clear();
  const PseudoLabelMap fresh_copy = publish && target->has_labels() ? fresh : PseudoLabelMap{};
  // ST3D applies the ensemble from the second round on; the first round's labels are taken as is.
  const MemoryRoundStats& stats = bank_.update(round, std::move(fresh));
  round_ = round;
  if (publish) write_round_file(round_path(round), round, bank_.labels(), &thresholds);
  // Positives the bank carries over without a re-detection this round (their counter grew).
  int64_t kept_positive = 0;
  for (const auto& [id, b] : bank_.labels()) {
    if (b.empty()) continue;
    kept_positive += at::logical_and(b.classes > 0, b.counters > 0).sum().item<int64_t>();
  }

  nlohmann::json out = {{"round", round},
                        {"frames", stats.frames},
                        {"positive", stats.positive},
                        {"ignored", stats.ignored},
                        {"fresh_positive", stats.fresh_positive},
                        {"fresh_ignored", stats.fresh_ignored},
                        {"merged", stats.merged},
                        {"matched", stats.merge.matched},
                        {"replaced", stats.merge.replaced},
                        {"missed", stats.merge.missed},
                        {"aged_ignored", stats.merge.aged_ignored},
                        {"removed", stats.merge.removed},
                        {"added", stats.merge.added},
                        {"candidates", num_candidates},
                        {"kept_positive", kept_positive},
                        {"thresholds", {{"pos", thresholds.pos}, {"neg", thresholds.neg}}},
                        {"file", round_path(round)}};
  std::ostringstream summary;
  summary << stats.positive << " positive, " << stats.ignored << " ignored boxes on " << stats.frames << " frames";
  if (publish && target->has_labels()) {
    // Evaluation only: the target's own labels measure the pseudo-labels, never train on them.
    const GtBoxMap gt = ground_truth(*target);
    QualityOptions qo;
    qo.iou_thresholds = quality_thresholds(target->config());
    qo.num_classes = static_cast<int64_t>(target->config().class_names.size());
    const PseudoLabelQuality q = pseudo_label_quality(bank_.labels(), gt, qo);
    out["quality"] = quality_json(q, target->config());
    out["fresh_quality"] = quality_json(pseudo_label_quality(fresh_copy, gt, qo), target->config());
    summary << "; precision " << q.total.precision << ", recall " << q.total.recall << " (3-D IoU 0.7 car / 0.5)";
  }
  out["summary"] = summary.str();
  return out;
}

void PseudoLabelRounds::restore(int64_t round) {
  RoundFile f = read_round_file(round_path(round));
  TORCH_CHECK(f.round == round, round_path(round), ": holds round ", f.round, ", expected ", round);
  if (frozen_thresholds()) {
    // The frozen thresholds are those of round 0.
    const RoundFile first = round == 0 ? f : read_round_file(round_path(0));
    TORCH_CHECK(first.thresholds.has_value(), round_path(0),
                ": records no thresholds, which the ", rule_name(config_.threshold_rule), " rule needs to resume");
    first_thresholds_ = first.thresholds;
  }
  bank_.restore(round, std::move(f.labels));
  round_ = round;
}

std::shared_ptr<const std::map<std::string, data::PseudoLabels>> PseudoLabelRounds::dataset_labels() const {
  auto map = std::make_shared<std::map<std::string, data::PseudoLabels>>();
  for (const auto& [id, b] : bank_.labels()) {
    if (b.empty()) {
      (*map)[id] = data::PseudoLabels{at::zeros({0, 7}, at::kFloat), at::zeros({0}, at::kLong),
                                      at::zeros({0}, at::kFloat)};
    } else {
      (*map)[id] = data::PseudoLabels{b.boxes, b.classes, b.scores};
    }
  }
  return map;
}

}  // namespace stal3d::trainers
