#include "stal3d/modules/pfe/stack_sa_module.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>

#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/group_points.h"

namespace stal3d::nn {

void validate(const StackSAModuleOptions& o) {
  const size_t scales = o.radii().size();
  TORCH_CHECK(scales > 0, "StackSAModuleOptions: radii must have at least one scale");
  TORCH_CHECK(o.nsamples().size() == scales && o.mlps().size() == scales, "StackSAModuleOptions: radii, nsamples ",
              "and mlps need one entry per scale, got ", scales, ", ", o.nsamples().size(), " and ", o.mlps().size());
  TORCH_CHECK(o.in_channels() >= 0, "StackSAModuleOptions: in_channels must be >= 0, got ", o.in_channels());
  TORCH_CHECK(o.use_xyz() || o.in_channels() > 0,
              "StackSAModuleOptions: with use_xyz false the points need features (in_channels > 0)");
  for (size_t s = 0; s < scales; ++s) {
    TORCH_CHECK(o.radii()[s] > 0, "StackSAModuleOptions: radii[", s, "] must be positive, got ", o.radii()[s]);
    TORCH_CHECK(o.nsamples()[s] > 0, "StackSAModuleOptions: nsamples[", s, "] must be positive, got ",
                o.nsamples()[s]);
    TORCH_CHECK(!o.mlps()[s].empty(), "StackSAModuleOptions: mlps[", s, "] needs at least one layer");
    for (size_t k = 0; k < o.mlps()[s].size(); ++k) {
      TORCH_CHECK(o.mlps()[s][k] > 0, "StackSAModuleOptions: mlps[", s, "][", k, "] must be positive, got ",
                  o.mlps()[s][k]);
    }
  }
}

int64_t output_channels(const StackSAModuleOptions& o) {
  int64_t c = 0;
  for (const auto& mlp : o.mlps()) c += mlp.back();
  return c;
}

void StackSAModuleImpl::reset() {
  validate(options);
  mlps = register_module("mlps", torch::nn::ModuleList());
  for (const auto& widths : options.mlps()) {
    torch::nn::Sequential mlp;
    int64_t in = options.in_channels() + (options.use_xyz() ? 3 : 0);
    for (const int64_t out : widths) {
      torch::nn::Conv2d conv(torch::nn::Conv2dOptions(in, out, 1).bias(false));
      torch::nn::init::kaiming_normal_(conv->weight);  // OpenPCDet's init_weights
      mlp->push_back(conv);
      mlp->push_back(torch::nn::BatchNorm2d(out));
      mlp->push_back(torch::nn::ReLU());
      in = out;
    }
    mlps->push_back(mlp);
  }
}

at::Tensor StackSAModuleImpl::forward(const at::Tensor& xyz, const at::Tensor& xyz_batch_cnt,
                                      const at::Tensor& new_xyz, const at::Tensor& new_xyz_batch_cnt,
                                      const at::Tensor& features) {
  const bool has_features = options.in_channels() > 0;
  TORCH_CHECK(!has_features || (features.defined() && features.dim() == 2 && features.size(0) == xyz.size(0) &&
                                features.size(1) == options.in_channels()),
              "StackSAModule: features must be [N = ", xyz.size(0), ", ", options.in_channels(), "], got ",
              features.defined() ? features.sizes() : at::IntArrayRef{});
  std::vector<at::Tensor> outputs;
  for (size_t s = 0; s < options.radii().size(); ++s) {
    const at::Tensor idx = ops::ball_query(xyz, xyz_batch_cnt, new_xyz, new_xyz_batch_cnt, options.radii()[s],
                                           options.nsamples()[s]);
    torch::nn::SequentialImpl& mlp = *mlps->ptr<torch::nn::SequentialImpl>(s);
    // The first 1x1 convolution is linear in the grouped [offsets; features]: its feature part runs
    // on the N points before grouping (N x C x C' instead of M x S x C x C' multiply-adds, and the
    // gather moves C' channels instead of C), its offset part on the grouped offsets. The same
    // function as OpenPCDet's conv over the concatenation, summed in another order.
    const at::Tensor w = mlp.ptr<torch::nn::Conv2dImpl>(0)->weight;  // [C', (3 +) C, 1, 1]
    const at::Tensor weight = w.view({w.size(0), w.size(1)});
    at::Tensor h;  // [M, C', S]
    if (has_features) {
      const at::Tensor w_features = weight.narrow(1, options.use_xyz() ? 3 : 0, options.in_channels());
      h = ops::group_points(at::matmul(features, w_features.t()).contiguous(), idx);
    }
    if (options.use_xyz()) {
      // Offsets to the centre; an empty ball's slots are all -1 and stay zero, as OpenPCDet zeroes them.
      const at::Tensor empty = idx.select(1, 0).lt(0).view({-1, 1, 1});
      const at::Tensor offsets = (ops::group_points(xyz, idx) - new_xyz.unsqueeze(-1)).masked_fill(empty, 0);
      const at::Tensor from_offsets = at::matmul(weight.narrow(1, 0, 3), offsets);  // [C', 3] x [M, 3, S]
      h = h.defined() ? h + from_offsets : from_offsets;
    }
    // OpenPCDet runs the MLP on one [1, C, M, S] image, so BatchNorm's statistics span all groups.
    at::Tensor x = h.permute({1, 0, 2}).unsqueeze(0);
    for (auto layer = mlp.begin() + 1; layer != mlp.end(); ++layer) x = layer->forward(x);
    outputs.push_back(std::get<0>(x.max(3)).squeeze(0).t());  // [M, C_out]
  }
  return outputs.size() == 1 ? outputs[0] : at::cat(outputs, 1);
}

}  // namespace stal3d::nn
