#include "stal3d/modules/backbones_2d/height_compression.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {

at::Tensor height_compression(const SparseTensor& encoded) {
  const at::Tensor dense = encoded.to_dense();  // [B, C, D, H, W]
  const int64_t b = dense.size(0), c = dense.size(1), d = dense.size(2);
  return dense.reshape({b, c * d, dense.size(3), dense.size(4)});
}

at::Tensor HeightCompressionImpl::forward(const SparseTensor& encoded) {
  TORCH_CHECK(encoded.channels() == options.channels() && encoded.spatial_shape.size() == 3 &&
                  encoded.spatial_shape[0] == options.depth(),
              "HeightCompression: expected ", options.channels(), " channels over ", options.depth(),
              " z cells, got ", encoded.channels(), " channels over ",
              encoded.spatial_shape.empty() ? 0 : encoded.spatial_shape[0]);
  return height_compression(encoded);
}

}  // namespace stal3d::nn
