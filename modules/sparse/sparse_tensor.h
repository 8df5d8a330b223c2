#pragma once
// SparseTensor: active-site features of a 3-D grid, the value that flows through the sparse
// backbone (spconv's SparseConvTensor). Rulebooks built during one forward are cached by
// `indice_key` and shared by every tensor derived from the same input, so layers with the same key
// (e.g. the two subm2 layers) build it once.

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace stal3d::nn {

struct Rulebook {
  at::Tensor out_indices, in_rows, out_rows, offset_splits;
  std::vector<int64_t> out_shape;
  // What it was built for: a key reused with other geometry or other input sites is an error.
  std::vector<int64_t> geometry;
  const void* input_sites = nullptr;
};

using RulebookCache = std::unordered_map<std::string, Rulebook>;

struct SparseTensor {
  at::Tensor features;                 // [N, C] float
  at::Tensor indices;                  // [N, 4] int32 (b, z, y, x), sorted, unique
  std::vector<int64_t> spatial_shape;  // (D, H, W)
  int64_t batch_size = 1;
  std::shared_ptr<RulebookCache> rulebooks = std::make_shared<RulebookCache>();

  // Sorts rows by (b, z, y, x) (the voxelizer emits first-come order) and checks the shape,
  // ranges and uniqueness of the sites.
  //   auto x = SparseTensor::from_unsorted(voxel_features, coords_bzyx, {41, 1600, 1408}, 1);
  static SparseTensor from_unsorted(const at::Tensor& features, const at::Tensor& indices,
                                    std::vector<int64_t> spatial_shape, int64_t batch_size);

  // Same sites and rulebook cache, new features (after BatchNorm, ReLU...).
  SparseTensor with_features(at::Tensor new_features) const;

  int64_t num_active() const { return features.size(0); }
  int64_t channels() const { return features.size(1); }

  // Dense [B, C, D, H, W] tensor with zeros at inactive sites; differentiable in the features.
  at::Tensor to_dense() const;
};

}  // namespace stal3d::nn
