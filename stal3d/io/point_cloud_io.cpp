#include "stal3d/io/point_cloud_io.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <fstream>

#include "stal3d/io/input_limits.h"

namespace stal3d::io {

at::Tensor load_points_bin(const std::string& path, int64_t num_features) {
  TORCH_CHECK(num_features >= 3, "load_points_bin: num_features must be >= 3, got ", num_features);
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  TORCH_CHECK(in.good(), "cannot open point file '", path, "'");
  const std::streamoff bytes = in.tellg();
  const int64_t stride = num_features * static_cast<int64_t>(sizeof(float));
  TORCH_CHECK(bytes % stride == 0, "point file '", path, "' has ", bytes,
              " bytes, not a multiple of the point stride ", stride, " (", num_features,
              " float32 columns): truncated or wrong column count");
  const int64_t n = bytes / stride;
  at::Tensor points = at::empty({n, num_features}, at::kFloat);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(points.data_ptr<float>()), bytes);
  TORCH_CHECK(in.good() || n == 0, "failed reading point file '", path, "'");
  // x, y, z only: a dataset checks the feature columns it uses (Dataset::finish), others may hold anything.
  check_points(points.narrow(1, 0, 3), path);
  return points;
}

}  // namespace stal3d::io
