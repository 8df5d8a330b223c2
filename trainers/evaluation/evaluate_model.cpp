#include "stal3d/trainers/evaluation/evaluate_model.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <filesystem>
#include <iostream>
#include <numeric>
#include <unistd.h>

#include "stal3d/common/atomic_file.h"
#include "stal3d/common/progress_bar.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/eval/box_errors.h"
#include "stal3d/eval/eval_table.h"
#include "stal3d/eval/prediction_export.h"

namespace stal3d::trainers {

void predict_dataset(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset, int64_t batch_size,
                     const data::VoxelGridOptions& voxels, const FramePredictionFn& on_frame,
                     const std::string& progress_label) {
  std::vector<int64_t> all(static_cast<size_t>(dataset->size()));
  std::iota(all.begin(), all.end(), int64_t{0});
  predict_dataset(model, dataset, all, batch_size, voxels, on_frame, progress_label);
}

void predict_dataset(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset,
                     const std::vector<int64_t>& indices, int64_t batch_size, const data::VoxelGridOptions& voxels,
                     const FramePredictionFn& on_frame, const std::string& progress_label) {
  data::LoaderOptions lo;
  lo.batch_size = batch_size;
  lo.shuffle = false;  // the k-th prediction is frame indices[k]
  lo.augment = false;
  lo.voxels = voxels;
  data::DataLoader loader(dataset, lo);
  loader.set_indices(indices);
  loader.set_epoch(0);
  const bool was_training = model->is_training();
  model->eval();
  torch::NoGradGuard no_grad;
  const int64_t n = static_cast<int64_t>(indices.size());
  std::unique_ptr<ProgressBar> bar;
  if (!progress_label.empty()) bar = std::make_unique<ProgressBar>(n, progress_label, std::cout, isatty(1) != 0);
  int64_t k = 0;
  while (std::optional<nn::Batch> batch = loader.next()) {
    const nn::DetectorOutput out = model->forward(*batch);
    TORCH_CHECK(static_cast<int64_t>(out.predictions.size()) == batch->batch_size,
                "predict_dataset: the detector returned ", out.predictions.size(), " frames for a batch of ",
                batch->batch_size);
    for (const nn::FramePredictions& p : out.predictions) {
      on_frame(indices[static_cast<size_t>(k)], p);
      ++k;
    }
    if (bar) bar->update(k, {});
  }
  if (bar) bar->finish();
  TORCH_CHECK(k == n, "predict_dataset: predicted ", k, " frames of ", n);
  if (was_training) model->train();
}

nlohmann::json summarize(const eval::EvalResult& result) {
  nlohmann::json s = nlohmann::json::object();
  double bev = 0, d3 = 0;
  for (const std::string& cls : result.classes) {
    const eval::ClassResult& r = result.get(cls, eval::kStrict);
    s[cls] = {{"bev", r.ap_r40[eval::kMetricBev][1]}, {"3d", r.ap_r40[eval::kMetric3d][1]},
              {"num_gt", r.num_gt[1]}};
    bev += r.ap_r40[eval::kMetricBev][1];
    d3 += r.ap_r40[eval::kMetric3d][1];
  }
  const double n = std::max<size_t>(result.classes.size(), 1);
  s["mean"] = {{"bev", bev / n}, {"3d", d3 / n}};
  return s;
}

EvaluateResult evaluate_model(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset,
                              const EvaluateOptions& options) {
  TORCH_CHECK(dataset->has_labels(), "evaluate_model: split '", dataset->split(), "' of ", dataset->config().name,
              " has no labels to evaluate against");
  std::vector<std::string> names;
  for (const std::string& c : model->class_names()) names.push_back(c);
  const std::string data_dir = options.out_dir.empty() ? "" : options.out_dir + "/data";
  if (!data_dir.empty()) std::filesystem::create_directories(data_dir);

  eval::ExportOptions export_options;
  export_options.shift_coor = dataset->config().shift_coor;
  export_options.fov_filter = options.fov_filter;
  const data::ImageSize image{static_cast<int>(dataset->config().image_width),
                              static_cast<int>(dataset->config().image_height)};
  eval::Predictions predictions;
  std::vector<data::FrameAnnotations> gt;
  gt.reserve(dataset->size());
  predict_dataset(
      model, dataset, options.batch_size, options.voxels,
      [&](int64_t index, const nn::FramePredictions& p) {
        std::vector<eval::LidarPrediction> lidar;
        const at::Tensor boxes = p.boxes.to(at::kDouble).contiguous();
        const at::Tensor scores = p.scores.to(at::kDouble).contiguous();
        const at::Tensor labels = p.labels.to(at::kLong).contiguous();
        for (int64_t i = 0; i < boxes.size(0); ++i) {
          eval::LidarPrediction lp;
          for (int k = 0; k < 7; ++k) lp.box[k] = boxes[i][k].item<double>();
          lp.score = scores[i].item<double>();
          const int64_t label = labels[i].item<int64_t>();
          TORCH_CHECK(label >= 1 && label <= static_cast<int64_t>(names.size()), "evaluate_model: label ", label,
                      " outside the model's ", names.size(), " classes");
          lp.name = names[label - 1];
          lidar.push_back(lp);
        }
        const std::string& id = dataset->frame_id(index);
        std::vector<data::KittiObject> objects =
            eval::predictions_to_kitti(lidar, dataset->calib(index), image, export_options);
        if (!data_dir.empty()) eval::write_kitti_result_file(data_dir + "/" + id + ".txt", objects);
        predictions[id] = std::move(objects);
        gt.push_back(dataset->annotations(index));
      },
      options.show_progress ? "eval " + dataset->config().name + "/" + dataset->split() : "");

  eval::EvalOptions eo;
  eo.classes = options.classes.empty() ? names : options.classes;
  EvaluateResult out;
  out.result = eval::evaluate_kitti(gt, predictions, eo);
  out.summary = summarize(out.result);
  out.boxes = eval::matched_box_errors(gt, predictions, eo.classes);
  if (!options.out_dir.empty()) {
    write_file_atomic(options.out_dir + "/result.txt", eval::format_eval_table(out.result));
    eval::write_eval_json(options.out_dir + "/result.json", out.result);
    write_file_atomic(options.out_dir + "/summary.json", out.summary.dump(2) + "\n");
    write_file_atomic(options.out_dir + "/box_errors.json", out.boxes.dump(2) + "\n");
  }
  return out;
}

}  // namespace stal3d::trainers
