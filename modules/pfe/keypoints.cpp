#include "stal3d/modules/pfe/keypoints.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/ops/point_sampling.h"

namespace stal3d::nn {

at::Tensor sample_keypoints(const at::Tensor& points, int64_t batch_size, int64_t num_keypoints) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 4, "sample_keypoints: points must be [N, 1 + 3 + C] (batch "
              "index, x, y, z, ...), got ", points.sizes());
  TORCH_CHECK(num_keypoints > 0, "sample_keypoints: num_keypoints must be positive, got ", num_keypoints);
  const at::Tensor batch = points.select(1, 0).to(at::kLong);
  std::vector<at::Tensor> frames;
  for (int64_t b = 0; b < batch_size; ++b) {
    const at::Tensor xyz = points.index({batch == b}).narrow(1, 1, 3).contiguous();
    const int64_t n = xyz.size(0);
    TORCH_CHECK(n > 0, "sample_keypoints: frame ", b, " of the batch has no points to sample keypoints from");
    at::Tensor idx = ops::furthest_point_sample(xyz.unsqueeze(0), std::min(n, num_keypoints))[0];
    if (n < num_keypoints) idx = idx.repeat({num_keypoints / n + 1}).narrow(0, 0, num_keypoints);
    const at::Tensor kp = xyz.index_select(0, idx);
    frames.push_back(at::cat({at::full({num_keypoints, 1}, static_cast<double>(b), kp.options()), kp}, 1));
  }
  return at::cat(frames);
}

at::Tensor voxel_centers(const at::Tensor& indices, int64_t downsample, const std::vector<double>& voxel_size,
                         const std::vector<double>& point_cloud_range) {
  TORCH_CHECK(indices.dim() == 2 && indices.size(1) == 4, "voxel_centers: indices must be [N, 4] (b, z, y, x), got ",
              indices.sizes());
  TORCH_CHECK(voxel_size.size() == 3 && point_cloud_range.size() == 6,
              "voxel_centers: voxel_size needs 3 values and point_cloud_range 6");
  const at::Tensor xyz = indices.index_select(1, at::tensor({3, 2, 1}, at::kLong)).to(at::kFloat);
  const at::Tensor size = at::tensor({voxel_size[0], voxel_size[1], voxel_size[2]}, at::kFloat) * downsample;
  const at::Tensor origin = at::tensor({point_cloud_range[0], point_cloud_range[1], point_cloud_range[2]}, at::kFloat);
  return (xyz + 0.5) * size + origin;
}

at::Tensor bilinear_interpolate(const at::Tensor& map, const at::Tensor& x, const at::Tensor& y) {
  TORCH_CHECK(map.dim() == 3, "bilinear_interpolate: the map must be [H, W, C], got ", map.sizes());
  TORCH_CHECK(x.dim() == 1 && y.sizes() == x.sizes(), "bilinear_interpolate: x and y must be [M], got ", x.sizes(),
              " and ", y.sizes());
  const int64_t h = map.size(0), w = map.size(1);
  const at::Tensor x0 = x.floor().to(at::kLong).clamp(0, w - 1), x1 = (x.floor().to(at::kLong) + 1).clamp(0, w - 1);
  const at::Tensor y0 = y.floor().to(at::kLong).clamp(0, h - 1), y1 = (y.floor().to(at::kLong) + 1).clamp(0, h - 1);
  const at::Tensor flat = map.reshape({h * w, map.size(2)});
  auto at_cell = [&](const at::Tensor& yy, const at::Tensor& xx) { return flat.index_select(0, yy * w + xx); };
  const at::Tensor fx0 = x0.to(x.scalar_type()), fx1 = x1.to(x.scalar_type());
  const at::Tensor fy0 = y0.to(y.scalar_type()), fy1 = y1.to(y.scalar_type());
  const at::Tensor wa = ((fx1 - x) * (fy1 - y)).unsqueeze(1), wb = ((fx1 - x) * (y - fy0)).unsqueeze(1);
  const at::Tensor wc = ((x - fx0) * (fy1 - y)).unsqueeze(1), wd = ((x - fx0) * (y - fy0)).unsqueeze(1);
  return at_cell(y0, x0) * wa + at_cell(y1, x0) * wb + at_cell(y0, x1) * wc + at_cell(y1, x1) * wd;
}

}  // namespace stal3d::nn
