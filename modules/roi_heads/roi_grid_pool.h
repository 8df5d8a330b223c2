#pragma once
// ROI grid pooling of SECOND's IoU head: a grid_size x grid_size bilinear sample of
// the BEV map per ROI through affine_grid / grid_sample with align_corners = true. The affine
// matrix reproduces the reference exactly, including its quirk: the box scaling diag(sx, sy) is
// applied after the rotation, so for headings other than 0 and pi the sampled region is a
// parallelogram stretched along the world axes. Matching pretrained weights needs this, so it is
// kept; ROIs and features are detached (the IoU loss trains only the head's own layers).

#include <ATen/core/Tensor.h>

#include <vector>

namespace stal3d::nn {

struct RoiGridPoolOptions {
  int64_t grid_size = 7;
  std::vector<double> point_cloud_range;  // x_min, y_min, z_min, x_max, y_max, z_max
  std::vector<double> voxel_size;         // vx, vy, vz
  int64_t downsample = 8;                 // BEV stride
};

// features [B, C, H, W], rois [B, K, 7] -> pooled [B * K, C, grid, grid].
at::Tensor roi_grid_pool(const at::Tensor& features, const at::Tensor& rois, const RoiGridPoolOptions& options);

}  // namespace stal3d::nn
