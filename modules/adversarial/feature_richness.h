#pragma once
// STAL3D's Background-Suppression weights (paper Sec. III-C): the Feature Richness Score of a BEV
// location is the highest anchor class probability there, S = max_i sigmoid(p_i) over the
// A x num_class logits of the location; per sample only the top-k fraction of locations keep their
// score, the rest get weight 0 (background). Also the ablation's channel attention A' = 1 + beta A.
// Every weight returned here is detached: the weights select where to align, they are not trained.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// cls_map [B, A * num_class, H, W] raw logits -> [B, H, W] in (0, 1), detached.
at::Tensor feature_richness(const at::Tensor& cls_map);

// Number of locations kept out of `locations` for fraction k in [0, 1]: 0 for k = 0, otherwise
// max(1, round(k * locations)) (round half away from zero). Rounding, not ceil: k * N carries
// floating error (0.2 * 250 = 50.000000000000007), which ceil would turn into one extra location.
int64_t topk_count(double k, int64_t locations);

// score [B, H, W] -> bool [B, H, W]: per sample, exactly topk_count(k, H * W) locations are true,
// those with the highest scores; equal scores are ranked by their row-major index (lower first),
// so the mask is deterministic. Samples are independent. NaN scores are rejected.
at::Tensor topk_location_mask(const at::Tensor& score, double k);

// features [B, C, H, W] -> [B, H, W] = 1 + beta * mean_c |features| (detached).
at::Tensor channel_attention(const at::Tensor& features, double beta);

}  // namespace stal3d::nn
