#include "stal3d/modules/dense_heads/box_coder.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>

namespace stal3d::nn {
namespace {

constexpr double kPi = 3.14159265358979323846;

void check7(const at::Tensor& t, const char* name) {
  TORCH_CHECK(t.dim() >= 1 && t.size(-1) == 7, "box coder: ", name, " must be [..., 7], got ", t.sizes());
}

}  // namespace

at::Tensor limit_period(const at::Tensor& v, double offset, double period) {
  return v - at::floor(v / period + offset) * period;
}

at::Tensor encode_boxes(const at::Tensor& boxes, const at::Tensor& anchors) {
  check7(boxes, "boxes");
  check7(anchors, "anchors");
  const auto a = anchors.unbind(-1);
  const auto g = boxes.unbind(-1);
  const at::Tensor adx = a[3].clamp_min(1e-5), ady = a[4].clamp_min(1e-5), adz = a[5].clamp_min(1e-5);
  const at::Tensor gdx = g[3].clamp_min(1e-5), gdy = g[4].clamp_min(1e-5), gdz = g[5].clamp_min(1e-5);
  const at::Tensor diagonal = at::sqrt(adx * adx + ady * ady);
  return at::stack({(g[0] - a[0]) / diagonal, (g[1] - a[1]) / diagonal, (g[2] - a[2]) / adz, at::log(gdx / adx),
                    at::log(gdy / ady), at::log(gdz / adz), g[6] - a[6]},
                   -1);
}

at::Tensor decode_boxes(const at::Tensor& deltas, const at::Tensor& anchors) {
  check7(deltas, "deltas");
  check7(anchors, "anchors");
  const auto a = anchors.unbind(-1);
  const auto t = deltas.unbind(-1);
  const at::Tensor adx = a[3].clamp_min(1e-5), ady = a[4].clamp_min(1e-5), adz = a[5].clamp_min(1e-5);
  const at::Tensor diagonal = at::sqrt(adx * adx + ady * ady);
  return at::stack({t[0] * diagonal + a[0], t[1] * diagonal + a[1], t[2] * adz + a[2], at::exp(t[3]) * adx,
                    at::exp(t[4]) * ady, at::exp(t[5]) * adz, t[6] + a[6]},
                   -1);
}

std::pair<at::Tensor, at::Tensor> add_sin_difference(const at::Tensor& preds, const at::Tensor& targets) {
  const at::Tensor p = preds.narrow(-1, 6, 1), t = targets.narrow(-1, 6, 1);
  return {at::cat({preds.narrow(-1, 0, 6), at::sin(p) * at::cos(t)}, -1),
          at::cat({targets.narrow(-1, 0, 6), at::cos(p) * at::sin(t)}, -1)};
}

at::Tensor direction_bins(const at::Tensor& heading, double dir_offset, int64_t bins) {
  TORCH_CHECK(bins > 0, "direction_bins: bins must be positive");
  const at::Tensor rot = limit_period(heading - dir_offset, 0.0, 2 * kPi);
  return at::floor(rot / (2 * kPi / static_cast<double>(bins))).to(at::kLong).clamp(0, bins - 1);
}

at::Tensor apply_direction(const at::Tensor& heading, const at::Tensor& dir_logits, double dir_offset,
                           double dir_limit_offset, int64_t bins) {
  const double period = 2 * kPi / static_cast<double>(bins);
  const at::Tensor labels = dir_logits.argmax(-1);
  const at::Tensor rot = limit_period(heading - dir_offset, dir_limit_offset, period);
  return rot + dir_offset + period * labels.to(heading.scalar_type());
}

}  // namespace stal3d::nn
