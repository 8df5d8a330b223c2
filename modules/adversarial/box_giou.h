#pragma once
// Generalized IoU (Rezatofighi et al., CVPR 2019) of 3-D boxes that share one orientation: the
// distance RG_AL (regressor alignment, Jiang et al. 2021) measures between the main box regressor
// and its adversarial twin. Both boxes of a pair come from the same anchor, so they are compared in
// the frame of the first box (its heading); the second box's own heading is not used. In that
// frame both are axis-aligned, and the intersection, union and smallest enclosing box are products
// of per-axis lengths, so the value is differentiable everywhere but on measure-zero kinks.
//   GIoU = IoU - (|C| - |A u B|) / |C|   in [-1, 1]; 1 - GIoU is the distance, in [0, 2].

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// frame [..., 7] (x, y, z, dx, dy, dz, heading) and other [..., >= 6] (x, y, z, dx, dy, dz, ...)
// -> [...] GIoU of each pair, in the dtype of the inputs. Sizes must be positive.
at::Tensor aligned_giou_3d(const at::Tensor& frame, const at::Tensor& other);

}  // namespace stal3d::nn
