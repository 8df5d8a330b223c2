#pragma once
// The typed batch the detector consumes (OpenPCDet's batch_dict as a struct: named fields keep the
// data flow checkable and the modules exportable).

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>

#include <string>
#include <vector>

namespace stal3d::nn {

struct Batch {
  at::Tensor voxels;      // [V, P, C] points per voxel (unused slots zero)
  at::Tensor num_points;  // [V] int32
  at::Tensor coords;      // [V, 4] int32 (b, z, y, x)
  int64_t batch_size = 1;
  at::Tensor gt_boxes;    // [B, M, 7]; rows of padding have class 0
  at::Tensor gt_classes;  // [B, M] int64 signed class ids: > 0 class, < 0 ignored box, 0 padding
  at::Tensor is_target;   // [B] bool: sample from the target domain (per-domain loss switches)
  std::vector<std::string> frame_ids;
  // Each frame's points [N_i, C] as voxelized (after augmentation), for detectors with a
  // point-based stage; references to the frames' tensors, not copies.
  std::vector<at::Tensor> points;
  // The training forward's random draws (the IoU stage's RoI sampling) come from this generator;
  // unset, from LibTorch's global one.
  c10::optional<at::Generator> generator;
};

}  // namespace stal3d::nn
