#include "stal3d/modules/roi_heads/roi_grid_pool.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <vector>

namespace stal3d::nn {

at::Tensor roi_grid_pool(const at::Tensor& features_in, const at::Tensor& rois_in, const RoiGridPoolOptions& o) {
  TORCH_CHECK(features_in.dim() == 4, "roi_grid_pool: features must be [B, C, H, W], got ", features_in.sizes());
  TORCH_CHECK(rois_in.dim() == 3 && rois_in.size(2) == 7 && rois_in.size(0) == features_in.size(0),
              "roi_grid_pool: rois must be [B, K, 7] with the features' batch size, got ", rois_in.sizes());
  TORCH_CHECK(o.point_cloud_range.size() == 6 && o.voxel_size.size() == 3, "roi_grid_pool: range and voxel size needed");
  const at::Tensor features = features_in.detach(), rois = rois_in.detach();
  const int64_t b = features.size(0), c = features.size(1), h = features.size(2), w = features.size(3);
  const int64_t k = rois.size(1);
  const double cell_x = o.voxel_size[0] * o.downsample, cell_y = o.voxel_size[1] * o.downsample;
  const at::Tensor x = rois.select(2, 0), y = rois.select(2, 1), dx = rois.select(2, 3), dy = rois.select(2, 4);
  const at::Tensor r = rois.select(2, 6);
  const at::Tensor x1 = (x - dx / 2 - o.point_cloud_range[0]) / cell_x, x2 = (x + dx / 2 - o.point_cloud_range[0]) / cell_x;
  const at::Tensor y1 = (y - dy / 2 - o.point_cloud_range[1]) / cell_y, y2 = (y + dy / 2 - o.point_cloud_range[1]) / cell_y;
  const double wm1 = static_cast<double>(w - 1), hm1 = static_cast<double>(h - 1);
  const at::Tensor cos_r = at::cos(r), sin_r = at::sin(r);
  const at::Tensor row0 = at::stack({(x2 - x1) / wm1 * cos_r, -(x2 - x1) / wm1 * sin_r, (x1 + x2 - wm1) / wm1}, -1);
  const at::Tensor row1 = at::stack({(y2 - y1) / hm1 * sin_r, (y2 - y1) / hm1 * cos_r, (y1 + y2 - hm1) / hm1}, -1);
  const at::Tensor theta = at::stack({row0, row1}, -2).reshape({b * k, 2, 3});
  const int64_t g = o.grid_size;
  const at::Tensor grid = at::affine_grid_generator(theta, {b * k, c, g, g}, /*align_corners=*/true)
                              .reshape({b, k * g, g, 2});
  // One grid_sample per sample with its ROIs stacked along the grid's rows: repeating the map per
  // ROI would copy K x C x H x W floats.
  std::vector<at::Tensor> pooled;
  for (int64_t s = 0; s < b; ++s) {
    const at::Tensor out = at::grid_sampler(features.narrow(0, s, 1), grid.narrow(0, s, 1), /*bilinear*/ 0,
                                            /*zeros*/ 0, /*align_corners=*/true);  // [1, C, K * g, g]
    pooled.push_back(out.reshape({c, k, g, g}).permute({1, 0, 2, 3}));
  }
  return at::cat(pooled, 0).contiguous();
}

}  // namespace stal3d::nn
