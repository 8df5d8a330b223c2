#pragma once
// Helpers shared by the op tests: literal box tensors and independent reference geometry.

#include <ATen/ATen.h>

#include <array>
#include <cmath>
#include <initializer_list>
#include <vector>

namespace stal3d::test {

constexpr double kPi = 3.14159265358979323846;

inline at::Tensor boxes_of(std::initializer_list<std::array<double, 7>> rows,
                           at::ScalarType dtype = at::kFloat) {
  std::vector<double> flat;
  for (const auto& r : rows) flat.insert(flat.end(), r.begin(), r.end());
  return at::tensor(flat, at::kDouble).reshape({static_cast<int64_t>(rows.size()), 7}).to(dtype);
}

// Independent point-in-rotated-rectangle test through the corner polygon (cross products of the
// edges), not through the rotate-into-box-frame formula the ops use.
inline bool inside_polygon(const double* box, double x, double y) {
  const double c = std::cos(box[6]), s = std::sin(box[6]);
  const double hx = box[3] / 2, hy = box[4] / 2;
  const double ux[4] = {hx, -hx, -hx, hx}, uy[4] = {hy, hy, -hy, -hy};
  double px[4], py[4];
  for (int k = 0; k < 4; ++k) {
    px[k] = box[0] + ux[k] * c - uy[k] * s;
    py[k] = box[1] + ux[k] * s + uy[k] * c;
  }
  for (int k = 0; k < 4; ++k) {
    const int j = (k + 1) % 4;
    const double cross = (px[j] - px[k]) * (y - py[k]) - (py[j] - py[k]) * (x - px[k]);
    if (cross < 0) return false;  // corners run counter-clockwise
  }
  return true;
}

// BEV IoU estimated by counting the cells of a fine grid over both boxes' bounding square.
inline double brute_force_iou_bev(const double* a, const double* b, int cells = 500) {
  const double ra = std::hypot(a[3], a[4]) / 2, rb = std::hypot(b[3], b[4]) / 2;
  const double x0 = std::min(a[0] - ra, b[0] - rb), x1 = std::max(a[0] + ra, b[0] + rb);
  const double y0 = std::min(a[1] - ra, b[1] - rb), y1 = std::max(a[1] + ra, b[1] + rb);
  const double step_x = (x1 - x0) / cells, step_y = (y1 - y0) / cells;
  long in_a = 0, in_b = 0, both = 0;
  for (int i = 0; i < cells; ++i) {
    const double x = x0 + (i + 0.5) * step_x;
    for (int j = 0; j < cells; ++j) {
      const double y = y0 + (j + 0.5) * step_y;
      const bool pa = inside_polygon(a, x, y), pb = inside_polygon(b, x, y);
      in_a += pa;
      in_b += pb;
      both += pa && pb;
    }
  }
  const long uni = in_a + in_b - both;
  return uni > 0 ? static_cast<double>(both) / uni : 0.0;
}

}  // namespace stal3d::test
