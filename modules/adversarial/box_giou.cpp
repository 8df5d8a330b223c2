#include "stal3d/modules/adversarial/box_giou.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {

at::Tensor aligned_giou_3d(const at::Tensor& frame, const at::Tensor& other) {
  TORCH_CHECK(frame.defined() && frame.dim() >= 1 && frame.size(-1) == 7,
              "aligned_giou_3d: frame must be [..., 7] (x, y, z, dx, dy, dz, heading), got ",
              frame.defined() ? frame.sizes() : at::IntArrayRef{});
  TORCH_CHECK(other.defined() && other.dim() == frame.dim() && other.size(-1) >= 6,
              "aligned_giou_3d: other must be [..., >= 6] with the frame's rank, got ",
              other.defined() ? other.sizes() : at::IntArrayRef{});
  TORCH_CHECK(frame.sizes().slice(0, frame.dim() - 1) == other.sizes().slice(0, other.dim() - 1),
              "aligned_giou_3d: frame ", frame.sizes(), " and other ", other.sizes(), " must pair up");
  const at::Tensor heading = frame.select(-1, 6);
  const at::Tensor c = at::cos(heading), s = at::sin(heading);
  const at::Tensor dx = other.select(-1, 0) - frame.select(-1, 0);
  const at::Tensor dy = other.select(-1, 1) - frame.select(-1, 1);
  // The other box's centre in the frame box's coordinates (rotation by -heading).
  const at::Tensor offset[3] = {c * dx + s * dy, c * dy - s * dx, other.select(-1, 2) - frame.select(-1, 2)};
  at::Tensor inter = at::ones_like(heading), enclose = at::ones_like(heading);
  at::Tensor volume_a = at::ones_like(heading), volume_b = at::ones_like(heading);
  for (int64_t axis = 0; axis < 3; ++axis) {
    const at::Tensor half_a = frame.select(-1, 3 + axis) * 0.5;
    const at::Tensor half_b = other.select(-1, 3 + axis) * 0.5;
    const at::Tensor lo_b = offset[axis] - half_b, hi_b = offset[axis] + half_b;
    const at::Tensor overlap = (at::minimum(half_a, hi_b) - at::maximum(-half_a, lo_b)).clamp_min(0);
    inter = inter * overlap;
    enclose = enclose * (at::maximum(half_a, hi_b) - at::minimum(-half_a, lo_b));
    volume_a = volume_a * (2 * half_a);
    volume_b = volume_b * (2 * half_b);
  }
  const at::Tensor uni = volume_a + volume_b - inter;
  const double eps = 1e-9;
  return inter / uni.clamp_min(eps) - (enclose - uni) / enclose.clamp_min(eps);
}

}  // namespace stal3d::nn
