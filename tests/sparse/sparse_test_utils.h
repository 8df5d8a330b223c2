#pragma once
// Random sparse sites for the sparse-convolution tests.
#include <ATen/ATen.h>

#include <algorithm>
#include <tuple>
#include <vector>

namespace stal3d::test {

// `n` distinct sites (b, z, y, x) of a [batch, D, H, W] grid as int32 [n, 4], in random order.
inline at::Tensor random_unique_sites(int64_t n, int64_t batch, const std::vector<int64_t>& shape) {
  const int64_t cells = batch * shape[0] * shape[1] * shape[2];
  at::Tensor lin = at::randperm(cells, at::kLong).narrow(0, 0, n);
  at::Tensor x = lin % shape[2];
  lin = lin.div(shape[2], "floor");
  at::Tensor y = lin % shape[1];
  lin = lin.div(shape[1], "floor");
  at::Tensor z = lin % shape[0];
  at::Tensor b = lin.div(shape[0], "floor");
  return at::stack({b, z, y, x}, 1).to(at::kInt).contiguous();
}

// Random unique sites of a [batch, D, H, W] grid (at least one), sorted by (b, z, y, x): the
// order sparse tensors keep.
inline at::Tensor random_sites(int64_t batch, const std::vector<int64_t>& shape, double density) {
  const int64_t cells = batch * shape[0] * shape[1] * shape[2];
  const int64_t n = std::max<int64_t>(1, static_cast<int64_t>(density * cells));
  const at::Tensor sites = random_unique_sites(n, batch, shape).to(at::kLong);
  const at::Tensor key = ((sites.select(1, 0) * shape[0] + sites.select(1, 1)) * shape[1] + sites.select(1, 2)) *
                             shape[2] + sites.select(1, 3);
  return sites.index_select(0, std::get<1>(key.sort())).to(at::kInt).contiguous();
}

}  // namespace stal3d::test
