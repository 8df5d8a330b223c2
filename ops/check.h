#pragma once
// Input validation shared by the stal3d ops. Every failure is a TORCH_CHECK (c10::Error in C++,
// RuntimeError in Python) whose message names the op, the argument, what was expected and what
// was passed.

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::ops::detail {

// `t` is a CPU tensor of rank `rank`; if `width` >= 0 its last dimension equals `width`, and if
// `min_width` >= 0 its last dimension is at least `min_width`.
void check_shape(const at::Tensor& t, const char* op, const char* name, int64_t rank,
                 int64_t width = -1, int64_t min_width = -1, const char* layout = nullptr);

// float32 or float64.
void check_floating(const at::Tensor& t, const char* op, const char* name);

void check_same_dtype(const at::Tensor& a, const char* name_a, const at::Tensor& b,
                      const char* name_b, const char* op);

// Boxes [N, 7] = (x, y, z, dx, dy, dz, heading), floating, all finite, sizes >= 0.
void check_boxes(const at::Tensor& boxes, const char* op, const char* name);

// All values finite (used for points and scores).
void check_finite(const at::Tensor& t, const char* op, const char* name);

}  // namespace stal3d::ops::detail
