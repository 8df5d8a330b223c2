#pragma once
// AnchorHeadSingle (OpenPCDet dense_heads/anchor_head_single.py): three 1x1 convolutions on the BEV
// features for class logits (A x num_class), box residuals (A x 7) and direction bins
// (A x num_dir_bins) per location, with the anchors they refer to. Outputs are flattened in
// (y, x, anchor) order, the anchors' order.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include <vector>

#include "stal3d/modules/dense_heads/anchor_generator.h"

namespace stal3d::nn {

struct AnchorHeadSingleOptions {
  AnchorHeadSingleOptions(int64_t input_channels, std::vector<AnchorClassConfig> classes,
                          std::vector<int64_t> feature_size, std::vector<double> point_cloud_range)
      : input_channels_(input_channels),
        classes_(std::move(classes)),
        feature_size_(std::move(feature_size)),
        point_cloud_range_(std::move(point_cloud_range)) {}
  TORCH_ARG(int64_t, input_channels);
  TORCH_ARG(std::vector<AnchorClassConfig>, classes);
  // (W, H) of the BEV map: grid size (x, y) / feature map stride.
  TORCH_ARG(std::vector<int64_t>, feature_size);
  TORCH_ARG(std::vector<double>, point_cloud_range);
  TORCH_ARG(int64_t, num_dir_bins) = 2;
  TORCH_ARG(double, dir_offset) = 0.78539;
  TORCH_ARG(double, dir_limit_offset) = 0.0;
  // Prior probability of the classification bias init, -log((1 - p) / p).
  TORCH_ARG(double, prior_probability) = 0.01;
};

struct AnchorHeadOutput {
  at::Tensor cls_preds;   // [B, H * W * A, num_class] logits
  at::Tensor box_preds;   // [B, H * W * A, 7] residuals
  at::Tensor dir_preds;   // [B, H * W * A, num_dir_bins] logits
  at::Tensor cls_map;     // [B, A * num_class, H, W] raw logits per location (Feature Richness Score)
};

//   AnchorHeadSingle head(AnchorHeadSingleOptions(512, {car}, {188, 188}, {-75.2, -75.2, -2, 75.2, 75.2, 4}));
class AnchorHeadSingleImpl : public torch::nn::Cloneable<AnchorHeadSingleImpl> {
 public:
  explicit AnchorHeadSingleImpl(AnchorHeadSingleOptions options) : options(std::move(options)) { reset(); }
  void reset() override;
  AnchorHeadOutput forward(const at::Tensor& spatial_features_2d);

  int64_t num_class() const { return static_cast<int64_t>(options.classes().size()); }
  int64_t num_anchors_per_location() const { return anchors_per_location(options.classes()); }

  // Decoded boxes [B, N, 7] with the direction classifier applied to the heading.
  at::Tensor decode(const AnchorHeadOutput& out) const;

  AnchorHeadSingleOptions options;
  torch::nn::Conv2d conv_cls{nullptr}, conv_box{nullptr}, conv_dir_cls{nullptr};
  at::Tensor anchors;          // [H * W * A, 7], a buffer (moves with the module)
  at::Tensor anchor_class;     // [H * W * A] 1-based class id of each anchor
};
TORCH_MODULE(AnchorHeadSingle);

}  // namespace stal3d::nn
