#pragma once
// ResidualCoder (OpenPCDet box_coder_utils, code size 7) and the direction-bin helpers of the
// anchor head, as stateless functions on [..., 7] tensors.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// limit_period(v, offset, period) = v - floor(v / period + offset) * period.
at::Tensor limit_period(const at::Tensor& v, double offset, double period);

// Residuals of boxes against anchors: xy by the anchor diagonal, z by its height, log size ratios,
// heading difference. Sizes are clamped to >= 1e-5.
at::Tensor encode_boxes(const at::Tensor& boxes, const at::Tensor& anchors);

// The exact inverse of encode_boxes.
at::Tensor decode_boxes(const at::Tensor& deltas, const at::Tensor& anchors);

// The "sin-difference" trick for the regression loss: heading channel of predictions becomes
// sin(p) cos(t) and of targets cos(p) sin(t), so smooth-L1 acts on sin(p - t).
std::pair<at::Tensor, at::Tensor> add_sin_difference(const at::Tensor& preds, const at::Tensor& targets);

// Direction bin of a heading: floor(limit_period(heading - dir_offset, 0, 2 pi) / (2 pi / bins)),
// clamped to [0, bins - 1].
at::Tensor direction_bins(const at::Tensor& heading, double dir_offset = 0.78539, int64_t bins = 2);

// Inference heading: limit_period(r - dir_offset, dir_limit_offset, period) + dir_offset
// + period * argmax bin, period = 2 pi / bins.
at::Tensor apply_direction(const at::Tensor& heading, const at::Tensor& dir_logits, double dir_offset = 0.78539,
                           double dir_limit_offset = 0.0, int64_t bins = 2);

}  // namespace stal3d::nn
