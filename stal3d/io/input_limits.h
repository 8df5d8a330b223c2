#pragma once
// What the readers of outside data accept beyond "a finite number". One policy for every
// reader: a value outside these limits is refused with an error naming the file, the point or line
// and the field, never passed on (a unit mix-up or a corrupted file, not a measurement).

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

namespace stal3d::io {

// LiDAR returns reach a few hundred metres; a coordinate beyond 10 km is not a measurement.
inline constexpr double kMaxCoordinateMetres = 1e4;
// The longest road objects (articulated trucks, trams) are about 30 m.
inline constexpr double kMaxBoxSizeMetres = 100;

// Every point's x, y, z (the first three columns of [N, >= 3]) finite and within
// +-kMaxCoordinateMetres, every other column finite; errors name `file` and the point.
void check_points(const at::Tensor& points, const std::string& file);

// A box's centre within +-kMaxCoordinateMetres and its three sizes in (0, kMaxBoxSizeMetres];
// errors read "<where>: field <name> ...". `names` are the seven fields' names in box order.
void check_box(const double box[7], const char* const names[7], const std::string& where);

// The whitespace-separated fields of a text line.
std::vector<std::string> split_fields(const std::string& line);

// Field `index` (0-based) of a text line as a finite number; errors read "<where>: field
// <index + 1> (<name>) must be a finite number, got '<text>'" (where = "file:line").
double finite_field(const std::vector<std::string>& fields, size_t index, const char* name, const std::string& where);

}  // namespace stal3d::io
