#pragma once
// Moving points between a box's own frame (centre at the origin, heading 0) and the world: the
// rotation about z shared by the RoI grid, the box corners and the refinement targets.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// v [..., 2+] with its (x, y) turned by `angle` (broadcast against v's leading dimensions) about z;
// the other columns unchanged. Differentiable.
at::Tensor rotate_about_z(const at::Tensor& v, const at::Tensor& angle);

// Points local [N, K, 3] given in the frames of boxes [N, 7+] to world coordinates: turned by each
// box's heading, then moved to its centre. Returns [N, K, 3].
at::Tensor box_local_to_world(const at::Tensor& local, const at::Tensor& boxes);

}  // namespace stal3d::nn
