#pragma once
// The anchor head's focal / smooth-L1 / direction terms per sample, unweighted: the regression per
// code component (x, y, z, dx, dy, dz, heading), so that nn::LossComposer applies the code weights
// and STAL3D's per-domain masks.

#include <ATen/core/Tensor.h>

#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/dense_heads/target_assigner.h"
#include "stal3d/modules/losses/loss_terms.h"

namespace stal3d::nn {

struct AnchorHeadLossOptions {
  double focal_alpha = 0.25;
  double focal_gamma = 2.0;
  double smooth_l1_beta = 1.0 / 9.0;
  double dir_offset = 0.78539;
  int64_t num_dir_bins = 2;
};

// Per-sample terms: cls [B], loc [B, 7], dir [B] (iou [B] zeros: the second stage's). Every anchor weight is divided by its sample's
// number of positives (at least 1) and every term by the batch size, so the batch's term is the sum
// over its samples.
SampleLosses anchor_head_sample_losses(const AnchorHeadOutput& out, const AnchorTargets& targets,
                                       const at::Tensor& anchors, const AnchorHeadLossOptions& options);

}  // namespace stal3d::nn
