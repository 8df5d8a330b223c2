#pragma once
// PV-RCNN's predicted keypoint weighting (OpenPCDet's PointHeadSimple with pv_rcnn.yaml's
// POINT_HEAD): an MLP on each keypoint's features before fusion predicts whether the keypoint lies
// on an object; its sigmoid score later weights the keypoint's fused features in the RoI head.
// Trained by a sigmoid focal loss against points-in-boxes labels: inside a box foreground, inside
// the box enlarged by gt_extra_width but not the box itself ignored, elsewhere background.
// State-dict names follow OpenPCDet: cls_layers.<i>.

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/pimpl.h>

#include <vector>

namespace stal3d::nn {

struct PointHeadSimpleOptions {
  /* implicit */ PointHeadSimpleOptions(int64_t input_channels) : input_channels_(input_channels) {}
  TORCH_ARG(int64_t, input_channels);
  // Hidden widths (Linear without bias + BatchNorm1d + ReLU each), then Linear(., num_class).
  TORCH_ARG(std::vector<int64_t>, cls_fc) = std::vector<int64_t>{256, 256};
  // 1: class-agnostic (pv_rcnn.yaml); otherwise one logit per class id 1..num_class.
  TORCH_ARG(int64_t, num_class) = 1;
  TORCH_ARG(std::vector<double>, gt_extra_width) = std::vector<double>{0.2, 0.2, 0.2};
  TORCH_ARG(double, focal_alpha) = 0.25;
  TORCH_ARG(double, focal_gamma) = 2.0;
};

// Throws naming the field unless the channels and widths are positive, num_class >= 1, three
// non-negative extra widths and alpha in [0, 1], gamma >= 0.
void validate(const PointHeadSimpleOptions& options);

//   PointHeadSimple head(PointHeadSimpleOptions(640));
//   at::Tensor logits = head->forward(vsa.point_features_before_fusion);          // [M, 1]
//   at::Tensor labels = head->assign_targets(vsa.point_coords, gt_boxes, gt_classes);
//   at::Tensor loss = head->loss(logits, labels);
class PointHeadSimpleImpl : public torch::nn::Cloneable<PointHeadSimpleImpl> {
 public:
  explicit PointHeadSimpleImpl(PointHeadSimpleOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  // [M, num_class] logits.
  at::Tensor forward(const at::Tensor& point_features);
  // [M]: the max sigmoid score over the classes (the keypoint weight of the RoI head).
  static at::Tensor point_scores(const at::Tensor& logits);
  // [M] int64 labels of keypoints point_coords [M, 4] (batch index, x, y, z) for gt_boxes [B, G, 7]
  // and gt_classes [B, G] (> 0 class, < 0 a box to ignore, 0 padding): the class (1 when
  // class-agnostic) inside a box, -1 inside an ignored box or only inside an enlarged box, 0
  // elsewhere. The first containing box wins.
  at::Tensor assign_targets(const at::Tensor& point_coords, const at::Tensor& gt_boxes,
                            const at::Tensor& gt_classes) const;
  // Focal loss summed over the keypoints, background and foreground weighted 1 and normalised by
  // the number of foreground keypoints (at least 1); ignored keypoints weigh 0.
  at::Tensor loss(const at::Tensor& logits, const at::Tensor& labels) const;
  // The same loss per frame [batch_size] (keypoints point_coords [M, 4] with the batch index
  // first), normalised by the whole batch's foreground count, so that the frames sum to loss().
  at::Tensor sample_loss(const at::Tensor& logits, const at::Tensor& labels, const at::Tensor& point_coords,
                         int64_t batch_size) const;
  // Each keypoint's share of loss() [M].
  at::Tensor keypoint_losses(const at::Tensor& logits, const at::Tensor& labels) const;

  PointHeadSimpleOptions options;
  torch::nn::Sequential cls_layers{nullptr};
};
TORCH_MODULE(PointHeadSimple);

}  // namespace stal3d::nn
