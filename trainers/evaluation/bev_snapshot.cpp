#include "stal3d/trainers/evaluation/bev_snapshot.h"

#include <c10/util/Exception.h>

#include <filesystem>

#include "stal3d/trainers/evaluation/evaluate_model.h"

namespace stal3d::trainers {

int64_t write_bev_snapshot(nn::Detector& model, const std::shared_ptr<const data::Dataset>& dataset, int64_t index,
                           const data::VoxelGridOptions& voxels, const viz::BevView& view, const std::string& path) {
  TORCH_CHECK(index >= 0 && index < dataset->size(), "write_bev_snapshot: frame ", index, " of a split of ",
              dataset->size());
  const data::Frame frame = dataset->load(index);
  at::Tensor predicted;
  predict_dataset(model, dataset, {index}, 1, voxels,
                  [&](int64_t, const nn::FramePredictions& p) { predicted = p.boxes; });
  viz::BevImage image(view);
  image.draw_points(frame.points);
  if (frame.gt_boxes.defined() && frame.gt_boxes.size(0) > 0) image.draw_boxes(frame.gt_boxes, {60, 220, 60}, 2);
  if (predicted.defined() && predicted.size(0) > 0) image.draw_boxes(predicted, {240, 70, 60}, 1);
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  image.save_png(path);
  return predicted.defined() ? predicted.size(0) : 0;
}

}  // namespace stal3d::trainers
