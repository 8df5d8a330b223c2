#include "stal3d/trainers/evaluation/predict_frame.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include "stal3d/data/collate.h"
#include "stal3d/trainers/evaluation/evaluate_model.h"

namespace stal3d::trainers {

nn::DetectorOutput predict_points(nn::Detector& model, const config::ModelConfig& config, const at::Tensor& points) {
  const int64_t c = config.model.point_features();
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= c, "predict_points: the model reads ", c,
              " point features, got points of shape ", points.sizes());
  data::Frame frame;
  frame.id = "frame";
  frame.points = points.narrow(1, 0, c).to(at::kFloat).contiguous();
  frame.gt_boxes = at::zeros({0, 7}, at::kFloat);
  frame.gt_classes = at::zeros({0}, at::kLong);
  frame.gt_scores = at::zeros({0}, at::kFloat);
  const nn::Batch batch = data::collate({frame}, config::voxel_grid(config, false), /*is_target=*/false, nullptr);
  model->eval();
  torch::NoGradGuard no_grad;
  return model->forward(batch);
}

}  // namespace stal3d::trainers
