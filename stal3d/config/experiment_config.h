#pragma once
// An experiment (configs/experiments/*.json, what `stal3d train` runs) -> validated typed options.
// It names a model config and the source / target dataset configs, and holds the two training
// stages: Stage I `pretrain` on the labelled source, Stage II `adapt` (self-training rounds with a
// memory bank, joint source + target batches, optional adversarial alignment and scale filtering).
// File paths inside an experiment are relative to the working directory (run from the repository
// root, as OpenPCDet's tools/ are run from tools/); `--set` can point them anywhere.

#include <nlohmann/json.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "stal3d/config/adversarial_config.h"
#include "stal3d/config/model_config.h"
#include "stal3d/config/optimizer_config.h"
#include "stal3d/data/dataset_config.h"

namespace stal3d::config {

struct DomainSetup {
  std::string dataset_path;      // the dataset config file
  data::DatasetConfig dataset;   // with the experiment's "set" overrides merged in
  std::string train_split, val_split;
  int64_t max_train_frames = 0;  // 0 = the whole split (the lite tasks cut frames, not the method)
  int64_t max_val_frames = 0;
};

// How one domain's batch enters a joint step (ST3D++'s SRC/TAR blocks): whether it is used, and
// its loss weights (the overall weight and the separate weights of the class, box (loc + dir) and
// IoU terms; adapt.sfm sets the rest when Stage II starts).
struct DomainLossConfig {
  bool use = true;
  nn::DomainLossWeights weights;
};

// How a round's score thresholds are set. kFixed: pos_thresh / neg_thresh (ST3D's values, chosen
// for its full model's score scale). kQuantile: per class, the pos_quantile / neg_quantile of the
// round's own candidate scores over the whole target split, so every method keeps the same share of
// its detections whatever its score scale (a method whose scores sink does not starve its memory
// bank); from the first round only (then frozen) or recomputed every round. A class without
// candidates falls back to the fixed values. kSourcePrecision: calibrated once, before the first
// round, from the Stage-I weights on the labelled source val split: per class the lowest scores at
// which the detections above them reach pos_precision / neg_precision (trainers/pseudo_label/
// calibration.h); the same values for every round and every method from those weights. A class
// that never reaches a precision keeps its fixed value.
enum class ThresholdRule { kFixed, kQuantile, kSourcePrecision };

struct PseudoLabelConfig {
  bool enabled = true;                    // false: target batches bring no detection loss (AL only)
  std::vector<double> pos_thresh{0.6};    // per class (one value = every class)
  std::vector<double> neg_thresh{0.2};
  ThresholdRule threshold_rule = ThresholdRule::kFixed;
  std::vector<double> pos_quantile{0.7};  // per class (one value = every class), kQuantile
  std::vector<double> neg_quantile{0.3};
  bool quantile_each_round = true;        // false: the first round's quantile thresholds stay
  std::vector<double> pos_precision{0.8};  // per class (one value = every class), kSourcePrecision
  std::vector<double> neg_precision{0.5};
  std::vector<double> calibration_iou;      // 3-D IoU of a right detection per class; empty = 0.7 car / 0.5
  std::vector<int64_t> update_epochs{0};  // rounds at these epochs ...
  int64_t interval = 2;                   // ... and at every multiple of `interval` (> 0)
  bool memory_ensemble = true;            // consistency ensemble (3-D IoU match, higher score wins)
  double memory_iou_thresh = 0.1;
  bool memory_voting = true;
  int64_t ignore_after = 2, remove_after = 3;
};

struct PretrainConfig {
  int64_t epochs = 0;  // 0 skips Stage I (e.g. adapting a given checkpoint)
  int64_t batch_size = 4;          // frames per micro-batch (per process when data-parallel)
  int64_t accumulate_steps = 1;    // micro-batches whose gradients one optimizer step averages
  OptimizerConfig optim;
  int64_t eval_every = 0;  // evaluate on the target val split every N epochs; 0 = at the end only
};

struct AdaptConfig {
  bool enabled = false;
  int64_t epochs = 30;
  int64_t batch_size = 4;          // frames per micro-batch (per process when data-parallel)
  int64_t accumulate_steps = 1;    // micro-batches whose gradients one optimizer step averages
  OptimizerConfig optim;
  std::string init_checkpoint;  // Stage-I weights; empty = this run's own pretrain result
  PseudoLabelConfig pseudo_label;
  // Evaluate on the target val split every N epochs; 0 = at the epochs that start a pseudo-label
  // round (the final model is always evaluated).
  int64_t eval_every = 0;
  DomainLossConfig source;
  DomainLossConfig target;
  bool target_augment = true;     // the target dataset's augmentation list applies to target batches
  bool dsnorm = false;            // ST3D++ domain-specific BatchNorm statistics
  // The adversarial alignment's options (none: no alignment), checked at load time against the
  // model's BEV channels and anchors.
  std::optional<AdversarialConfig> adversarial;
  std::optional<SfmConfig> sfm;   // none: no scale filtering
};

struct EvalConfig {
  std::vector<std::string> classes;  // default: the model's classes
  bool fov_filter = true;            // keep predictions whose centre is in the camera view (KITTI)
};

struct ExperimentConfig {
  explicit ExperimentConfig(ModelConfig model_config) : model(std::move(model_config)) {}
  std::string name;
  std::string tag = "default";
  std::string description;
  // The weights' seed: initial weights (detector and methods) and the training forward's draws
  // (RoI sampling, dropout).
  uint64_t seed = 0;
  // The data streams' seed: batch order, augmentation draws and point shuffles of both stages.
  // Unset, the seed. Apart from it, one can vary the data with the weights fixed and the other
  // way round, to see which of the two a figure's spread over seeds comes from.
  std::optional<uint64_t> data_seed;
  uint64_t data_stream_seed() const { return data_seed.value_or(seed); }
  int64_t num_workers = 1;  // loader threads
  int64_t log_every = 10;   // steps between log lines when stdout is not a terminal
  std::string model_path;
  ModelConfig model;  // SecondIoUOptions has no default: the experiment is built around its model
  DomainSetup source, target;
  PretrainConfig pretrain;
  AdaptConfig adapt;
  EvalConfig eval;
  nlohmann::json resolved;  // the merged JSON after `_base_` and `--set`, as written to the run folder
};

// `source` names the origin in error messages (a file name).
ExperimentConfig parse_experiment_config(const nlohmann::json& json, const std::string& source);
// load_layered_json of `path`, then of each overlay merged over it in order (an overlay is layered
// JSON too: a task's data and domain settings applied to any method's config), then
// apply_overrides, then parse_experiment_config.
ExperimentConfig load_experiment_config(const std::string& path, const std::vector<std::string>& overrides = {},
                                        const std::vector<std::string>& overlays = {});

}  // namespace stal3d::config
