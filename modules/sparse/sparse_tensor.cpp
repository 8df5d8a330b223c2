#include "stal3d/modules/sparse/sparse_tensor.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {

SparseTensor SparseTensor::from_unsorted(const at::Tensor& features, const at::Tensor& indices,
                                         std::vector<int64_t> spatial_shape, int64_t batch_size) {
  TORCH_CHECK(features.dim() == 2, "SparseTensor: features must be [N, C], got shape ", features.sizes());
  TORCH_CHECK(indices.dim() == 2 && indices.size(1) == 4, "SparseTensor: indices must be [N, 4] = (b, z, y, x), got shape ",
              indices.sizes());
  TORCH_CHECK(features.size(0) == indices.size(0), "SparseTensor: ", features.size(0), " feature rows but ",
              indices.size(0), " index rows");
  TORCH_CHECK(spatial_shape.size() == 3, "SparseTensor: spatial_shape must be (D, H, W), got ", spatial_shape.size(),
              " values");
  TORCH_CHECK(batch_size > 0, "SparseTensor: batch_size must be positive, got ", batch_size);
  const at::Tensor idx = indices.to(at::kLong);
  if (idx.size(0) > 0) {
    const at::Tensor lo = std::get<0>(idx.min(0)), hi = std::get<0>(idx.max(0));
    const int64_t limits[4] = {batch_size, spatial_shape[0], spatial_shape[1], spatial_shape[2]};
    const char* names[4] = {"b", "z", "y", "x"};
    for (int a = 0; a < 4; ++a) {
      TORCH_CHECK(lo[a].item<int64_t>() >= 0 && hi[a].item<int64_t>() < limits[a], "SparseTensor: index ", names[a],
                  " must lie in [0, ", limits[a], "), got [", lo[a].item<int64_t>(), ", ", hi[a].item<int64_t>(), "]");
    }
  }
  const at::Tensor key =
      ((idx.select(1, 0) * spatial_shape[0] + idx.select(1, 1)) * spatial_shape[1] + idx.select(1, 2)) *
          spatial_shape[2] +
      idx.select(1, 3);
  const at::Tensor order = std::get<1>(key.sort());
  const at::Tensor sorted_key = key.index_select(0, order);
  if (sorted_key.numel() > 1) {
    TORCH_CHECK(!(sorted_key.narrow(0, 1, sorted_key.numel() - 1) == sorted_key.narrow(0, 0, sorted_key.numel() - 1))
                     .any()
                     .item<bool>(),
                "SparseTensor: indices contain duplicate sites");
  }
  SparseTensor t;
  t.features = features.index_select(0, order);
  t.indices = indices.to(at::kInt).index_select(0, order).contiguous();
  t.spatial_shape = std::move(spatial_shape);
  t.batch_size = batch_size;
  return t;
}

SparseTensor SparseTensor::with_features(at::Tensor new_features) const {
  TORCH_CHECK(new_features.dim() == 2 && new_features.size(0) == features.size(0),
              "SparseTensor::with_features: expected ", features.size(0), " rows, got shape ", new_features.sizes());
  SparseTensor t = *this;
  t.features = std::move(new_features);
  return t;
}

at::Tensor SparseTensor::to_dense() const {
  const int64_t c = features.size(1);
  const at::Tensor idx = indices.to(at::kLong);
  const at::Tensor lin =
      ((idx.select(1, 0) * spatial_shape[0] + idx.select(1, 1)) * spatial_shape[1] + idx.select(1, 2)) *
          spatial_shape[2] +
      idx.select(1, 3);
  const int64_t sites = batch_size * spatial_shape[0] * spatial_shape[1] * spatial_shape[2];
  const at::Tensor dense = at::zeros({sites, c}, features.options()).index_copy(0, lin, features);
  return dense.view({batch_size, spatial_shape[0], spatial_shape[1], spatial_shape[2], c}).permute({0, 4, 1, 2, 3});
}

}  // namespace stal3d::nn
