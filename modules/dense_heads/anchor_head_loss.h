#pragma once
// The anchor head's focal / smooth-L1 / direction loss with the two switches STAL3D's Scale Filtering Module
// needs as first-class options: a per-component mask over the regression code
// (x, y, z, dx, dy, dz, heading) and a per-sample switch for the classification term.

#include <ATen/core/Tensor.h>

#include <array>

#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/dense_heads/target_assigner.h"

namespace stal3d::nn {

struct AnchorHeadLossOptions {
  double cls_weight = 1.0;
  double loc_weight = 2.0;
  double dir_weight = 0.2;
  double focal_alpha = 0.25;
  double focal_gamma = 2.0;
  double smooth_l1_beta = 1.0 / 9.0;
  // Weight per regression component; SFM sets dx, dy, dz to 0.
  std::array<double, 7> code_weights{1, 1, 1, 1, 1, 1, 1};
  double dir_offset = 0.78539;
  int64_t num_dir_bins = 2;
};

// Returns the Scale Filtering Module's mask: size terms off.
inline std::array<double, 7> scale_filtered_code_weights() { return {1, 1, 1, 0, 0, 0, 1}; }

struct AnchorHeadLosses {
  at::Tensor cls, loc, dir;  // scalars, already weighted
  at::Tensor total() const { return cls + loc + dir; }
};

// `cls_enabled` [B] bool (undefined = all samples): samples with false contribute no classification
// loss (STAL3D trains target samples without it). Normalisation: every weight is divided by the
// sample's number of positives (at least 1), sums are divided by the batch size.
// `code_weights` [B, 7] (undefined = options.code_weights for every sample) sets the regression
// components per sample, e.g. a different size mask for source and target samples.
AnchorHeadLosses anchor_head_loss(const AnchorHeadOutput& out, const AnchorTargets& targets,
                                  const at::Tensor& anchors, const AnchorHeadLossOptions& options,
                                  const at::Tensor& cls_enabled = at::Tensor(),
                                  const at::Tensor& code_weights = at::Tensor());

}  // namespace stal3d::nn
