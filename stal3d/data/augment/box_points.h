#pragma once
// Geometry shared by the object-level augmentations: the points of one box, moving them through the
// box frame, and the conflict test of ROS / object rotation (first candidate with BEV IoU 0 to all
// other boxes).

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>

namespace stal3d::data::augment {

using Box7 = std::array<double, 7>;

Box7 box_row(const at::Tensor& boxes, int64_t i);
void set_box_row(at::Tensor& boxes, int64_t i, const Box7& b);

// [N] bool: points (x, y, z in the first columns) inside `box` (roiaware semantics, ops::points_in_boxes_mask).
at::Tensor points_in_box(const at::Tensor& points, const Box7& box);

// Moves the points at `idx`: into the frame of `box` (subtract centre, rotate by -heading), scale per
// axis, rotate by `extra_heading`, back out (rotate by heading) and re-centre at `new_centre`.
void transform_box_points(at::Tensor& points, const at::Tensor& idx, const Box7& box,
                          const std::array<double, 3>& scale, double extra_heading,
                          const std::array<double, 3>& new_centre);

// Index of the first of `candidates` [T, 7] whose BEV IoU with every box of `boxes` except row
// `self` is 0; -1 when all conflict. With no other box, 0.
int64_t first_free_candidate(const at::Tensor& candidates, const at::Tensor& boxes, int64_t self);

// Removes the points that lie in exactly one of {before mask, inside `box` now}: background
// swallowed by an enlarged / rotated box and object points that left it.
void remove_xor_points(at::Tensor& points, const at::Tensor& before_mask, const Box7& box);

}  // namespace stal3d::data::augment
