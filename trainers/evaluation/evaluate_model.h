#pragma once
// Evaluating a detector on a labelled split: inference over the split (eval mode, no augmentation,
// test voxel limits), LiDAR boxes -> KITTI camera-frame result lines (undoing the dataset's
// shift_coor), the KITTI protocol, and the reports: result files, text table and JSON.

#include <nlohmann/json.hpp>

#include <functional>
#include <string>
#include <vector>

#include "stal3d/config/model_config.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"
#include "stal3d/eval/kitti_eval.h"
#include "stal3d/modules/detectors/detector.h"

namespace stal3d::trainers {

struct EvaluateOptions {
  std::vector<std::string> classes;  // evaluated class names; default = the model's
  bool fov_filter = true;
  int64_t batch_size = 4;
  data::VoxelGridOptions voxels;     // test voxel limits
  std::string out_dir;               // empty = no files; else out_dir/{data/<id>.txt, result.txt, result.json}
  bool show_progress = true;
};

struct EvaluateResult {
  eval::EvalResult result;
  nlohmann::json summary;  // {"<cls>": {"bev": AP, "3d": AP}, "mean": {...}}: moderate, R40, strict
  nlohmann::json boxes;    // eval::matched_box_errors of the evaluated classes (size bias of the matches)
};

// The detector's own predictions for every frame of `dataset`, in the dataset's (shifted) frame.
using FramePredictionFn = std::function<void(int64_t index, const nn::FramePredictions&)>;
void predict_dataset(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset, int64_t batch_size,
                     const data::VoxelGridOptions& voxels, const FramePredictionFn& on_frame,
                     const std::string& progress_label = "");
// The same for the frames `indices` of `dataset` only (a data-parallel rank's share), in that order;
// `on_frame` receives the dataset index.
void predict_dataset(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset,
                     const std::vector<int64_t>& indices, int64_t batch_size, const data::VoxelGridOptions& voxels,
                     const FramePredictionFn& on_frame, const std::string& progress_label = "");

EvaluateResult evaluate_model(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset,
                              const EvaluateOptions& options);

// The summary figures the trainer logs: AP_BEV and AP_3D, moderate, R40, per class and mean.
nlohmann::json summarize(const eval::EvalResult& result);

}  // namespace stal3d::trainers
