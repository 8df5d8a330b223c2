#include "stal3d/modules/adversarial/feature_richness.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace stal3d::nn {

at::Tensor feature_richness(const at::Tensor& cls_map) {
  TORCH_CHECK(cls_map.defined() && cls_map.dim() == 4 && cls_map.size(1) > 0,
              "feature_richness: cls_map must be [B, A * num_class, H, W], got ",
              cls_map.defined() ? cls_map.sizes() : at::IntArrayRef{});
  // sigmoid is monotone: max of sigmoids = sigmoid of the max, one sigmoid per location.
  return at::sigmoid(std::get<0>(cls_map.detach().max(1)));
}

int64_t topk_count(double k, int64_t locations) {
  TORCH_CHECK(std::isfinite(k) && k >= 0 && k <= 1, "topk_location_mask: k must be in [0, 1], got ", k);
  if (k == 0 || locations == 0) return 0;
  return std::clamp<int64_t>(std::llround(k * static_cast<double>(locations)), 1, locations);
}

at::Tensor topk_location_mask(const at::Tensor& score, double k) {
  TORCH_CHECK(score.defined() && score.dim() == 3, "topk_location_mask: score must be [B, H, W], got ",
              score.defined() ? score.sizes() : at::IntArrayRef{});
  const int64_t b = score.size(0), n = score.size(1) * score.size(2);
  const int64_t keep = topk_count(k, n);
  const at::Tensor s = score.detach().to(at::kCPU, at::kDouble).contiguous().view({b, n});
  TORCH_CHECK(!at::isnan(s).any().item<bool>(), "topk_location_mask: score contains NaN");
  at::Tensor mask = at::zeros({b, n}, at::kBool);
  const double* sp = s.data_ptr<double>();
  bool* mp = mask.data_ptr<bool>();
  std::vector<int64_t> order(n);
  for (int64_t i = 0; i < b; ++i) {
    const double* row = sp + i * n;
    std::iota(order.begin(), order.end(), 0);
    // A strict total order (score desc, then index asc), so partial_sort's choice is unique.
    std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                      [row](int64_t x, int64_t y) { return row[x] > row[y] || (row[x] == row[y] && x < y); });
    for (int64_t j = 0; j < keep; ++j) mp[i * n + order[j]] = true;
  }
  return mask.view(score.sizes()).to(score.device());
}

at::Tensor channel_attention(const at::Tensor& features, double beta) {
  TORCH_CHECK(features.defined() && features.dim() == 4, "channel_attention: features must be [B, C, H, W], got ",
              features.defined() ? features.sizes() : at::IntArrayRef{});
  TORCH_CHECK(std::isfinite(beta) && beta >= 0, "channel_attention: beta must be finite and >= 0, got ", beta);
  return 1.0 + beta * features.detach().abs().mean(1);
}

}  // namespace stal3d::nn
