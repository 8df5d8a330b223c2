#include "stal3d/modules/backbones_2d/height_compression.h"

#include <ATen/ATen.h>

namespace stal3d::nn {

at::Tensor height_compression(const SparseTensor& encoded) {
  const at::Tensor dense = encoded.to_dense();  // [B, C, D, H, W]
  const int64_t b = dense.size(0), c = dense.size(1), d = dense.size(2);
  return dense.reshape({b, c * d, dense.size(3), dense.size(4)});
}

}  // namespace stal3d::nn
