#pragma once
// MeanVFE (OpenPCDet backbones_3d/vfe/mean_vfe.py): a voxel's feature is the mean of its filled
// point slots. No parameters; a module so detector code composes it like the other stages.

#include <ATen/core/Tensor.h>
#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

namespace stal3d::nn {

struct MeanVFEOptions {
  /* implicit */ MeanVFEOptions(int64_t num_point_features) : num_point_features_(num_point_features) {}
  TORCH_ARG(int64_t, num_point_features);
};

//   MeanVFE vfe(MeanVFEOptions(4));   at::Tensor f = vfe->forward(voxels, num_points);   // [V, 4]
class MeanVFEImpl : public torch::nn::Cloneable<MeanVFEImpl> {
 public:
  explicit MeanVFEImpl(MeanVFEOptions options) : options(options) { reset(); }
  void reset() override {}
  at::Tensor forward(const at::Tensor& voxels, const at::Tensor& num_points);
  int64_t output_channels() const { return options.num_point_features(); }

  MeanVFEOptions options;
};
TORCH_MODULE(MeanVFE);

}  // namespace stal3d::nn
