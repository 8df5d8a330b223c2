#include "stal3d/modules/common/box_frame.h"

#include <ATen/ATen.h>

namespace stal3d::nn {

at::Tensor rotate_about_z(const at::Tensor& v, const at::Tensor& angle) {
  const at::Tensor c = angle.cos(), s = angle.sin(), x = v.select(-1, 0), y = v.select(-1, 1);
  const at::Tensor xy = at::stack({x * c - y * s, x * s + y * c}, -1);
  return v.size(-1) == 2 ? xy : at::cat({xy, v.narrow(-1, 2, v.size(-1) - 2)}, -1);
}

at::Tensor box_local_to_world(const at::Tensor& local, const at::Tensor& boxes) {
  return rotate_about_z(local, boxes.select(1, 6).unsqueeze(1)) + boxes.narrow(1, 0, 3).unsqueeze(1);
}

}  // namespace stal3d::nn
