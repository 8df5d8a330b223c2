#include "stal3d/modules/backbones_3d/mean_vfe.h"

#include <c10/util/Exception.h>

#include "stal3d/ops/voxelize.h"

namespace stal3d::nn {

at::Tensor MeanVFEImpl::forward(const at::Tensor& voxels, const at::Tensor& num_points) {
  TORCH_CHECK(voxels.dim() == 3 && voxels.size(2) == options.num_point_features(), "MeanVFE: voxels must be [V, P, ",
              options.num_point_features(), "], got ", voxels.sizes());
  return ops::mean_vfe(voxels, num_points);
}

}  // namespace stal3d::nn
