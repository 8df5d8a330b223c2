// Uses the installed headers and libraries the way embedding LibTorch code would.
#include <ATen/ATen.h>

#include <cmath>
#include <iostream>

#include <stal3d/common/runtime.h>
#include <stal3d/ops/ops.h>
#include <stal3d/version.h>

int main() {
  stal3d::init_runtime({});
  const at::Tensor a = at::tensor({0.0, 0.0, 0.0, 4.0, 2.0, 1.0, 0.0}, at::kDouble).reshape({1, 7});
  const at::Tensor b = at::tensor({1.0, 0.0, 0.0, 4.0, 2.0, 1.0, 0.0}, at::kDouble).reshape({1, 7});
  const double iou = stal3d::ops::boxes_iou_bev(a, b).item<double>();
  std::cout << "stal3d " << STAL3D_VERSION_STRING << " iou " << iou << "\n";
  return std::fabs(iou - 0.6) < 1e-9 ? 0 : 1;
}
