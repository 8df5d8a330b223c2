#include "stal3d/io/input_limits.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

namespace stal3d::io {

void check_points(const at::Tensor& points, const std::string& file) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "point file '", file, "': expected [N, >= 3] points, got ",
              points.sizes());
  const at::Tensor xyz = points.narrow(1, 0, 3);
  const at::Tensor bad = at::isfinite(points).logical_not().any(1) | (xyz.abs() > kMaxCoordinateMetres).any(1);
  if (!bad.any().item<bool>()) return;
  const int64_t row = bad.nonzero()[0][0].item<int64_t>();
  const at::Tensor p = points[row].to(at::kDouble);
  TORCH_CHECK(at::isfinite(p).all().item<bool>(), "point file '", file, "': point ", row,
              " has a non-finite value (expected finite x, y, z and features)");
  TORCH_CHECK(false, "point file '", file, "': point ", row, " has a coordinate beyond +-", kMaxCoordinateMetres,
              " m (x, y, z = ", p[0].item<double>(), ", ", p[1].item<double>(), ", ", p[2].item<double>(),
              "): not a LiDAR measurement");
}

void check_box(const double box[7], const char* const names[7], const std::string& where) {
  for (int k = 0; k < 3; ++k)
    TORCH_CHECK(std::abs(box[k]) <= kMaxCoordinateMetres, where, ": field ", names[k], " is ", box[k],
                ", beyond +-", kMaxCoordinateMetres, " m");
  for (int k = 3; k < 6; ++k)
    TORCH_CHECK(box[k] > 0 && box[k] <= kMaxBoxSizeMetres, where, ": field ", names[k], " is ", box[k],
                ", expected a size in (0, ", kMaxBoxSizeMetres, "] m");
}

std::vector<std::string> split_fields(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> fields;
  for (std::string t; in >> t;) fields.push_back(t);
  return fields;
}

double finite_field(const std::vector<std::string>& fields, size_t index, const char* name, const std::string& where) {
  const std::string& text = fields.at(index);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  TORCH_CHECK(end != text.c_str() && *end == '\0' && std::isfinite(v), where, ": field ", index + 1, " (", name,
              ") must be a finite number, got '", text, "'");
  return v;
}

}  // namespace stal3d::io
