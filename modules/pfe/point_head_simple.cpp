#include "stal3d/modules/pfe/point_head_simple.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/linear.h>

#include "stal3d/modules/losses/losses.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::nn {

void validate(const PointHeadSimpleOptions& o) {
  TORCH_CHECK(o.input_channels() > 0, "PointHeadSimpleOptions: input_channels must be positive, got ",
              o.input_channels());
  for (size_t i = 0; i < o.cls_fc().size(); ++i) {
    TORCH_CHECK(o.cls_fc()[i] > 0, "PointHeadSimpleOptions: cls_fc[", i, "] must be positive, got ", o.cls_fc()[i]);
  }
  TORCH_CHECK(o.num_class() >= 1, "PointHeadSimpleOptions: num_class must be >= 1, got ", o.num_class());
  TORCH_CHECK(o.gt_extra_width().size() == 3, "PointHeadSimpleOptions: gt_extra_width needs 3 values (dx, dy, dz), "
              "got ", o.gt_extra_width().size());
  for (size_t i = 0; i < 3; ++i) {
    TORCH_CHECK(o.gt_extra_width()[i] >= 0, "PointHeadSimpleOptions: gt_extra_width[", i, "] must be >= 0, got ",
                o.gt_extra_width()[i]);
  }
  TORCH_CHECK(o.focal_alpha() >= 0 && o.focal_alpha() <= 1 && o.focal_gamma() >= 0,
              "PointHeadSimpleOptions: focal_alpha must be in [0, 1] and focal_gamma >= 0");
}

void PointHeadSimpleImpl::reset() {
  validate(options);
  cls_layers = register_module("cls_layers", torch::nn::Sequential());
  int64_t in = options.input_channels();
  for (const int64_t width : options.cls_fc()) {
    cls_layers->push_back(torch::nn::Linear(torch::nn::LinearOptions(in, width).bias(false)));
    cls_layers->push_back(torch::nn::BatchNorm1d(width));
    cls_layers->push_back(torch::nn::ReLU());
    in = width;
  }
  cls_layers->push_back(torch::nn::Linear(in, options.num_class()));
}

at::Tensor PointHeadSimpleImpl::forward(const at::Tensor& point_features) {
  TORCH_CHECK(point_features.dim() == 2 && point_features.size(1) == options.input_channels(),
              "PointHeadSimple: point_features must be [M, ", options.input_channels(), "], got ",
              point_features.sizes());
  return cls_layers->forward(point_features);
}

at::Tensor PointHeadSimpleImpl::point_scores(const at::Tensor& logits) {
  return std::get<0>(logits.sigmoid().max(1));
}

at::Tensor PointHeadSimpleImpl::assign_targets(const at::Tensor& point_coords, const at::Tensor& gt_boxes,
                                               const at::Tensor& gt_classes) const {
  TORCH_CHECK(point_coords.dim() == 2 && point_coords.size(1) == 4,
              "PointHeadSimple::assign_targets: point_coords must be [M, 4] (batch index, x, y, z), got ",
              point_coords.sizes());
  TORCH_CHECK(gt_boxes.dim() == 3 && gt_boxes.size(2) == 7 && gt_classes.dim() == 2 &&
                  gt_classes.size(0) == gt_boxes.size(0) && gt_classes.size(1) == gt_boxes.size(1),
              "PointHeadSimple::assign_targets: gt_boxes must be [B, G, 7] and gt_classes [B, G], got ",
              gt_boxes.sizes(), " and ", gt_classes.sizes());
  at::Tensor labels = at::zeros({point_coords.size(0)}, point_coords.options().dtype(at::kLong));
  const at::Tensor batch = point_coords.select(1, 0).to(at::kLong);
  const at::Tensor extra = at::tensor(options.gt_extra_width(), gt_boxes.options());
  for (int64_t b = 0; b < gt_boxes.size(0); ++b) {
    const at::Tensor rows = (batch == b).nonzero().squeeze(1);
    const at::Tensor kept = gt_classes[b] != 0;
    if (rows.numel() == 0 || !kept.any().item<bool>()) continue;
    const at::Tensor boxes = gt_boxes[b].index({kept}).contiguous();
    const at::Tensor classes = gt_classes[b].index({kept});
    const at::Tensor xyz = point_coords.index_select(0, rows).narrow(1, 1, 3).to(boxes.scalar_type()).contiguous();
    at::Tensor enlarged = boxes.clone();
    enlarged.narrow(1, 3, 3).add_(extra);
    const at::Tensor in_box = ops::points_in_boxes_index(xyz, boxes);
    const at::Tensor in_enlarged = ops::points_in_boxes_index(xyz, enlarged);
    const at::Tensor box_class = classes.index_select(0, in_box.clamp_min(0));
    at::Tensor frame = at::zeros_like(in_box);
    frame.masked_fill_(in_enlarged >= 0, -1);
    const at::Tensor fg = (in_box >= 0) & (box_class > 0);
    frame = at::where(fg, options.num_class() == 1 ? at::ones_like(box_class) : box_class, frame);
    frame.masked_fill_((in_box >= 0) & (box_class < 0), -1);
    labels.index_copy_(0, rows, frame);
  }
  return labels;
}

at::Tensor PointHeadSimpleImpl::keypoint_losses(const at::Tensor& logits, const at::Tensor& labels) const {
  TORCH_CHECK(logits.dim() == 2 && logits.size(1) == options.num_class() && labels.dim() == 1 &&
                  labels.size(0) == logits.size(0),
              "PointHeadSimple::loss: logits must be [M, ", options.num_class(), "] and labels [M], got ",
              logits.sizes(), " and ", labels.sizes());
  const at::Tensor positives = labels > 0;
  const at::Tensor weights = ((labels == 0) | positives).to(logits.scalar_type()) /
                             positives.sum().to(logits.scalar_type()).clamp_min(1.0);
  // One-hot over the classes 1..num_class (background is all zeros).
  const at::Tensor one_hot = at::one_hot(labels.clamp_min(0), options.num_class() + 1)
                                 .narrow(1, 1, options.num_class())
                                 .to(logits.scalar_type());
  return sigmoid_focal_loss(logits.unsqueeze(0), one_hot.unsqueeze(0), weights.unsqueeze(0), options.focal_alpha(),
                            options.focal_gamma())
      .squeeze(0)
      .sum(1);
}

at::Tensor PointHeadSimpleImpl::loss(const at::Tensor& logits, const at::Tensor& labels) const {
  return keypoint_losses(logits, labels).sum();
}

at::Tensor PointHeadSimpleImpl::sample_loss(const at::Tensor& logits, const at::Tensor& labels,
                                            const at::Tensor& point_coords, int64_t batch_size) const {
  TORCH_CHECK(point_coords.dim() == 2 && point_coords.size(0) == logits.size(0) && point_coords.size(1) == 4,
              "PointHeadSimple::sample_loss: point_coords must be [", logits.size(0), ", 4], got ",
              point_coords.sizes());
  const at::Tensor per_keypoint = keypoint_losses(logits, labels);
  return at::zeros({batch_size}, per_keypoint.options())
      .index_add(0, point_coords.select(1, 0).to(at::kLong), per_keypoint);
}

}  // namespace stal3d::nn
