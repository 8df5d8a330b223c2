#include "stal3d/ops/voxelize.h"

#include <ATen/core/dispatch/Dispatcher.h>
#include <c10/util/Exception.h>
#include <torch/library.h>

#include <cmath>

namespace stal3d::ops {

std::tuple<at::Tensor, at::Tensor, at::Tensor> voxelize(const at::Tensor& points,
                                                        c10::ArrayRef<double> voxel_size,
                                                        c10::ArrayRef<double> point_cloud_range,
                                                        int64_t max_points_per_voxel,
                                                        int64_t max_voxels) {
  static auto op = c10::Dispatcher::singleton()
                       .findSchemaOrThrow("stal3d::voxelize", "")
                       .typed<std::tuple<at::Tensor, at::Tensor, at::Tensor>(
                           const at::Tensor&, c10::ArrayRef<double>, c10::ArrayRef<double>,
                           int64_t, int64_t)>();
  return op.call(points, voxel_size, point_cloud_range, max_points_per_voxel, max_voxels);
}

at::Tensor mean_vfe(const at::Tensor& voxels, const at::Tensor& num_points) {
  static auto op = c10::Dispatcher::singleton()
                       .findSchemaOrThrow("stal3d::mean_vfe", "")
                       .typed<at::Tensor(const at::Tensor&, const at::Tensor&)>();
  return op.call(voxels, num_points);
}

std::array<int64_t, 3> voxel_grid_size(c10::ArrayRef<double> voxel_size,
                                       c10::ArrayRef<double> point_cloud_range) {
  TORCH_CHECK(voxel_size.size() == 3, "stal3d::voxelize: voxel_size must have 3 values (vx, vy, vz), got ",
              voxel_size.size());
  TORCH_CHECK(point_cloud_range.size() == 6,
              "stal3d::voxelize: point_cloud_range must have 6 values "
              "(x_min, y_min, z_min, x_max, y_max, z_max), got ",
              point_cloud_range.size());
  std::array<int64_t, 3> grid{};
  for (int a = 0; a < 3; ++a) {
    const double extent = point_cloud_range[a + 3] - point_cloud_range[a];
    TORCH_CHECK(std::isfinite(voxel_size[a]) && voxel_size[a] > 0, "stal3d::voxelize: voxel_size[",
                a, "] must be a positive number, got ", voxel_size[a]);
    TORCH_CHECK(std::isfinite(extent) && extent > 0, "stal3d::voxelize: point_cloud_range must have max > min on axis ",
                a, ", got [", point_cloud_range[a], ", ", point_cloud_range[a + 3], "]");
    grid[a] = static_cast<int64_t>(std::llround(extent / voxel_size[a]));
    TORCH_CHECK(grid[a] >= 1, "stal3d::voxelize: the grid has no cell on axis ", a);
  }
  return grid;
}

TORCH_LIBRARY_FRAGMENT(stal3d, m) {
  m.def(
      "voxelize(Tensor points, float[] voxel_size, float[] point_cloud_range, "
      "int max_points_per_voxel, int max_voxels) -> (Tensor voxels, Tensor coords, Tensor num_points)");
  m.def("mean_vfe(Tensor voxels, Tensor num_points) -> Tensor");
}

}  // namespace stal3d::ops
