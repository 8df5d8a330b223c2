#include "stal3d/modules/roi_heads/pvrcnn_head.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/conv.h>
#include <torch/utils.h>

#include "stal3d/modules/common/box_frame.h"
#include "stal3d/modules/roi_heads/fc_layers.h"

namespace stal3d::nn {

void validate(const PVRCNNHeadOptions& o) {
  TORCH_CHECK(o.input_channels() > 0, "PVRCNNHeadOptions: input_channels must be positive, got ", o.input_channels());
  TORCH_CHECK(o.grid_size() > 0, "PVRCNNHeadOptions: grid_size must be positive, got ", o.grid_size());
  TORCH_CHECK(o.code_size() > 0 && o.num_class() > 0, "PVRCNNHeadOptions: code_size and num_class must be positive");
  TORCH_CHECK(o.dropout() >= 0 && o.dropout() < 1, "PVRCNNHeadOptions: dropout must be in [0, 1), got ", o.dropout());
  for (const auto* fc : {&o.shared_fc(), &o.cls_fc(), &o.reg_fc()}) {
    TORCH_CHECK(!fc->empty(), "PVRCNNHeadOptions: shared_fc, cls_fc and reg_fc need at least one layer");
    for (const int64_t w : *fc) TORCH_CHECK(w > 0, "PVRCNNHeadOptions: layer widths must be positive, got ", w);
  }
}

at::Tensor roi_grid_points(const at::Tensor& rois, int64_t g) {
  TORCH_CHECK(rois.dim() == 2 && rois.size(1) >= 7, "roi_grid_points: rois must be [N, 7], got ", rois.sizes());
  const at::Tensor cells = at::arange(g, rois.options());
  const auto mesh = at::meshgrid({cells, cells, cells}, "ij");  // x slowest, as nonzero() of a dense grid
  const at::Tensor idx = at::stack({mesh[0].flatten(), mesh[1].flatten(), mesh[2].flatten()}, 1);  // [g^3, 3]
  const at::Tensor size = rois.narrow(1, 3, 3).unsqueeze(1);                                    // [N, 1, 3]
  const at::Tensor local = (idx.unsqueeze(0) + 0.5) / static_cast<double>(g) * size - size / 2;  // [N, g^3, 3]
  return box_local_to_world(local, rois);
}

void PVRCNNHeadImpl::reset() {
  validate(options);
  roi_grid_pool_layer = register_module(
      "roi_grid_pool_layer", StackSAModule(StackSAModuleOptions()
                                               .in_channels(options.input_channels())
                                               .radii(options.pool_radii())
                                               .nsamples(options.pool_nsamples())
                                               .mlps(options.pool_mlps())));
  const int64_t g3 = options.grid_size() * options.grid_size() * options.grid_size();
  torch::nn::Sequential shared, cls, reg;
  append_fc(shared, output_channels(roi_grid_pool_layer->options) * g3, options.shared_fc(), options.dropout(),
            /*dropout_after_all_but_last=*/true);
  append_fc(cls, options.shared_fc().back(), options.cls_fc(), options.dropout(), /*dropout_after_all_but_last=*/false);
  cls->push_back(torch::nn::Conv1d(torch::nn::Conv1dOptions(options.cls_fc().back(), options.num_class(), 1)));
  append_fc(reg, options.shared_fc().back(), options.reg_fc(), options.dropout(), /*dropout_after_all_but_last=*/false);
  torch::nn::Conv1d reg_out(
      torch::nn::Conv1dOptions(options.reg_fc().back(), options.code_size() * options.num_class(), 1));
  reg->push_back(reg_out);
  shared_fc_layer = register_module("shared_fc_layer", shared);
  cls_layers = register_module("cls_layers", cls);
  reg_layers = register_module("reg_layers", reg);
  // OpenPCDet's init_weights covers the grid pool's Conv2d layers too, then starts the last
  // regression layer near zero.
  init_conv1d_xavier(*this);
  torch::NoGradGuard no_grad;
  for (auto& m : roi_grid_pool_layer->modules(false)) {
    if (auto* conv = m->as<torch::nn::Conv2dImpl>()) torch::nn::init::xavier_normal_(conv->weight);
  }
  reg_out->weight.normal_(0, 0.001);
}

at::Tensor PVRCNNHeadImpl::pool(const at::Tensor& rois, const at::Tensor& keypoints, const at::Tensor& point_features,
                                const at::Tensor& point_scores) {
  TORCH_CHECK(rois.dim() == 3 && rois.size(2) == 7, "PVRCNNHead: rois must be [B, R, 7], got ", rois.sizes());
  const int64_t b = rois.size(0), r = rois.size(1);
  TORCH_CHECK(keypoints.dim() == 2 && keypoints.size(1) == 4 && keypoints.size(0) % b == 0,
              "PVRCNNHead: keypoints must be [B * K, 4] (batch index, x, y, z) for B = ", b, ", got ",
              keypoints.sizes());
  TORCH_CHECK(point_features.dim() == 2 && point_features.size(0) == keypoints.size(0) &&
                  point_features.size(1) == options.input_channels(),
              "PVRCNNHead: point_features must be [", keypoints.size(0), ", ", options.input_channels(), "], got ",
              point_features.sizes());
  const int64_t k = keypoints.size(0) / b, g3 = options.grid_size() * options.grid_size() * options.grid_size();
  at::Tensor features = point_features;
  if (point_scores.defined()) {
    TORCH_CHECK(point_scores.dim() == 1 && point_scores.size(0) == keypoints.size(0),
                "PVRCNNHead: point_scores must be [", keypoints.size(0), "], got ", point_scores.sizes());
    features = features * point_scores.unsqueeze(1);  // predicted keypoint weighting
  }
  const at::Tensor grid = roi_grid_points(rois.reshape({b * r, 7}), options.grid_size())
                              .reshape({b * r * g3, 3})
                              .to(keypoints.scalar_type())
                              .contiguous();
  const at::Tensor pooled = roi_grid_pool_layer->forward(
      keypoints.narrow(1, 1, 3).contiguous(), at::full({b}, k, at::kLong), grid, at::full({b}, r * g3, at::kLong),
      features.contiguous());
  return pooled.view({b * r, g3, pooled.size(1)});
}

PVRCNNHeadOutput PVRCNNHeadImpl::forward(const at::Tensor& rois, const at::Tensor& keypoints,
                                         const at::Tensor& point_features, const at::Tensor& point_scores,
                                         const c10::optional<at::Generator>& generator) {
  const at::Tensor pooled = pool(rois, keypoints, point_features, point_scores);  // [B*R, g^3, C]
  // Channel-major flattening ([C, g^3] per RoI), as OpenPCDet permutes before its view.
  const at::Tensor flat = pooled.permute({0, 2, 1}).reshape({pooled.size(0), -1, 1});
  const at::Tensor shared = run_layers(shared_fc_layer, flat, generator);
  const int64_t b = rois.size(0), r = rois.size(1);
  return {run_layers(cls_layers, shared, generator).reshape({b, r, -1}),
          run_layers(reg_layers, shared, generator).reshape({b, r, -1})};
}

}  // namespace stal3d::nn
