#pragma once
// One ST3D self-training round: the current model labels the whole target training
// split (eval mode, no augmentation, test voxel limits), thresholds split the boxes into positive /
// ignored / dropped, the memory bank merges them with what it holds, the round is written to
// ps_label/round_<k>.json, and, where the target has labels (for evaluation only), the precision /
// recall of the round's fresh labels and of the merged bank are measured, with the size error of
// the matched positives. The labels never enter training. The thresholds are fixed or quantiles of
// the round's candidate scores (config::ThresholdRule); either way they are set from all the
// candidates of the split, so data-parallel ranks hand over candidates and threshold after merging.

#include <nlohmann/json.hpp>

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stal3d/config/experiment_config.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"
#include "stal3d/modules/detectors/detector.h"
#include "stal3d/trainers/pseudo_label/memory_bank.h"
#include "stal3d/trainers/pseudo_label/thresholds.h"

namespace stal3d::trainers {

class PseudoLabelRounds {
 public:
  PseudoLabelRounds(const config::PseudoLabelConfig& config, std::string dir);

  // Generates round current_round() + 1 at `epoch`; returns its statistics (counts, quality).
  nlohmann::json generate(nn::Detector& model, const std::shared_ptr<const data::Dataset>& target,
                          const data::VoxelGridOptions& voxels, int64_t epoch, bool show_progress);

  // The two halves of generate, for data-parallel ranks that each label a share of the frames:
  // the candidate boxes (every post-processed detection, classes positive) of the frames `indices`
  // of `target` ...
  PseudoLabelMap predict(nn::Detector& model, const std::shared_ptr<const data::Dataset>& target,
                         const std::vector<int64_t>& indices, const data::VoxelGridOptions& voxels, int64_t epoch,
                         bool show_progress) const;
  // ... and, once every share is in `candidates`, the thresholds, the thresholded fresh labels and
  // the memory-bank merge of round current_round() + 1. `publish` (rank 0) writes the round file
  // and measures the labels against the target's own.
  nlohmann::json merge(PseudoLabelMap candidates, const std::shared_ptr<const data::Dataset>& target, bool publish);

  // The thresholds of round current_round() + 1 for these candidates (the configured rule).
  PseudoLabelThresholds thresholds_for(const PseudoLabelMap& candidates, int64_t num_classes) const;

  // Frames labelled per forward pass (ranks split the target in blocks of this size, so batches
  // and hence predictions are those of a single process).
  static constexpr int64_t kPredictBatch = 4;

  // The source_precision rule: the model (the Stage-I weights) labels `source_val`, and the
  // calibrated thresholds (calibration.h) become every round's; returns the calibration (per class:
  // the scores, the precision and recall they reach, or "fallback").
  nlohmann::json calibrate(nn::Detector& model, const std::shared_ptr<const data::Dataset>& source_val,
                           const data::VoxelGridOptions& voxels, bool show_progress);
  // The source_precision rule's calibrated thresholds, before the first round (and not on a resume
  // after it: restore reads them back from round 0's file).
  void set_thresholds(const PseudoLabelThresholds& thresholds);
  // Whether thresholds for the next round are known (always, except source_precision before set_thresholds).
  bool has_thresholds() const {
    return config_.threshold_rule != config::ThresholdRule::kSourcePrecision || first_thresholds_.has_value();
  }

  // Reloads the memory bank as it was after round `round` (resume).
  void restore(int64_t round);

  int64_t current_round() const { return round_; }
  // The memory bank in the form the dataset takes (boxes, signed classes, scores per frame).
  std::shared_ptr<const std::map<std::string, data::PseudoLabels>> dataset_labels() const;
  std::string round_path(int64_t round) const;

 private:
  // Whether round 0's thresholds serve every round (quantile from first_round; source_precision).
  bool frozen_thresholds() const;

  config::PseudoLabelConfig config_;
  std::string dir_;
  int64_t round_ = -1;
  MemoryBank bank_;
  std::optional<PseudoLabelThresholds> first_thresholds_;  // frozen_thresholds(): every round's
};

}  // namespace stal3d::trainers
