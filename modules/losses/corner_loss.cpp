#include "stal3d/modules/losses/corner_loss.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <vector>

#include "stal3d/modules/common/box_frame.h"

namespace stal3d::nn {

at::Tensor box_corners_3d(const at::Tensor& boxes) {
  TORCH_CHECK(boxes.dim() == 2 && boxes.size(1) >= 7, "box_corners_3d: boxes must be [N, 7], got ", boxes.sizes());
  static const std::vector<double> signs{1, 1, -1, 1, -1, -1, -1, -1, -1, -1, 1, -1,
                                        1, 1, 1,  1, -1, 1,  -1, -1, 1,  -1, 1, 1};
  const at::Tensor unit = at::tensor(signs, boxes.options()).view({1, 8, 3}) * 0.5;
  return box_local_to_world(unit * boxes.narrow(1, 3, 3).unsqueeze(1), boxes);
}

at::Tensor corner_loss(const at::Tensor& pred, const at::Tensor& gt) {
  TORCH_CHECK(pred.sizes() == gt.sizes(), "corner_loss: pred and gt boxes must have the same shape, got ", pred.sizes(),
              " and ", gt.sizes());
  const at::Tensor p = box_corners_3d(pred), g = box_corners_3d(gt);
  at::Tensor flipped = gt.clone();
  flipped.select(1, 6).add_(M_PI);
  const at::Tensor dist = at::min((p - g).norm(2, 2), (p - box_corners_3d(flipped)).norm(2, 2));  // [N, 8]
  const at::Tensor loss = at::where(dist < 1.0, 0.5 * dist * dist, dist - 0.5);
  return loss.mean(1);
}

}  // namespace stal3d::nn
