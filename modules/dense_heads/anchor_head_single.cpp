#include "stal3d/modules/dense_heads/anchor_head_single.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>

#include <cmath>

#include "stal3d/modules/dense_heads/box_coder.h"

namespace stal3d::nn {

void AnchorHeadSingleImpl::reset() {
  const int64_t a = num_anchors_per_location();
  const int64_t c = options.input_channels();
  TORCH_CHECK(c > 0 && a > 0, "AnchorHeadSingleOptions: input_channels and anchors per location must be positive");
  conv_cls = register_module("conv_cls", torch::nn::Conv2d(torch::nn::Conv2dOptions(c, a * num_class(), 1)));
  conv_box = register_module("conv_box", torch::nn::Conv2d(torch::nn::Conv2dOptions(c, a * 7, 1)));
  conv_dir_cls = register_module(
      "conv_dir_cls", torch::nn::Conv2d(torch::nn::Conv2dOptions(c, a * options.num_dir_bins(), 1)));
  {
    // OpenPCDet's init: a rare-foreground prior on the class bias and tiny box weights, so early
    // training is not swamped by the background anchors.
    torch::NoGradGuard no_grad;
    const double p = options.prior_probability();
    conv_cls->bias.fill_(-std::log((1 - p) / p));
    conv_box->weight.normal_(0.0, 0.001);
  }
  at::Tensor labels;
  anchors = register_buffer(
      "anchors", generate_anchors(options.classes(), options.feature_size(), options.point_cloud_range(), &labels));
  anchor_class = register_buffer("anchor_class", labels);
}

AnchorHeadOutput AnchorHeadSingleImpl::forward(const at::Tensor& x) {
  TORCH_CHECK(x.dim() == 4 && x.size(1) == options.input_channels(), "AnchorHeadSingle: expected [B, ",
              options.input_channels(), ", H, W], got ", x.sizes());
  TORCH_CHECK(x.size(3) == options.feature_size()[0] && x.size(2) == options.feature_size()[1],
              "AnchorHeadSingle: feature map is ", x.size(3), " x ", x.size(2), " (W x H) but the anchors were made for ",
              options.feature_size()[0], " x ", options.feature_size()[1]);
  const int64_t b = x.size(0);
  AnchorHeadOutput out;
  out.cls_map = conv_cls->forward(x);
  // [B, A * C, H, W] -> [B, H, W, A * C] -> [B, H * W * A, C]
  out.cls_preds = out.cls_map.permute({0, 2, 3, 1}).reshape({b, -1, num_class()});
  out.box_preds = conv_box->forward(x).permute({0, 2, 3, 1}).reshape({b, -1, 7});
  out.dir_preds = conv_dir_cls->forward(x).permute({0, 2, 3, 1}).reshape({b, -1, options.num_dir_bins()});
  return out;
}

at::Tensor AnchorHeadSingleImpl::decode(const AnchorHeadOutput& out) const {
  at::Tensor boxes = decode_boxes(out.box_preds, anchors.unsqueeze(0).expand_as(out.box_preds));
  const at::Tensor heading = apply_direction(boxes.select(-1, 6), out.dir_preds, options.dir_offset(),
                                             options.dir_limit_offset(), options.num_dir_bins());
  return at::cat({boxes.narrow(-1, 0, 6), heading.unsqueeze(-1)}, -1);
}

}  // namespace stal3d::nn
