#pragma once
// A detector's loss terms before any weight is applied: what nn::LossComposer weighs. The terms
// come per domain so that the per-domain switches (ST3D++'s SRC/TAR weights, STAL3D's Scale
// Filtering Module) are weights like the others, not options of the detector.

#include <ATen/core/Tensor.h>

namespace stal3d::nn {

// One domain's share of a batch's loss: the sum over that domain's samples of their terms, each
// already normalised as the detector defines it (so source + target is the whole batch's loss).
struct DomainLossTerms {
  at::Tensor cls;  // scalar: focal classification
  at::Tensor loc;  // [7]: smooth-L1 per regression component (x, y, z, dx, dy, dz, heading)
  at::Tensor dir;  // scalar: direction-bin cross-entropy
  at::Tensor iou;  // scalar: the second stage's IoU loss (PV-RCNN: its IoU-guided confidence)
  // Terms of detectors with a point stage and box refinement (PV-RCNN); undefined otherwise.
  at::Tensor point_cls;      // scalar: keypoint foreground segmentation
  at::Tensor refine_loc;     // [7]: smooth-L1 per refinement residual component
  at::Tensor refine_corner;  // scalar: corner loss of the refined boxes
};

struct DetectorLosses {
  DomainLossTerms source, target;
};

// Per-sample contributions: cls [B], loc [B, 7], dir [B], iou [B] (and, where defined,
// point_cls [B], refine_loc [B, 7], refine_corner [B]), each such that the batch's term is the sum
// over its samples.
struct SampleLosses {
  at::Tensor cls, loc, dir, iou;
  at::Tensor point_cls, refine_loc, refine_corner;
};

// Sums the samples of each domain; `is_target` [B] bool (undefined: every sample is source).
DetectorLosses split_by_domain(const SampleLosses& samples, const at::Tensor& is_target);

}  // namespace stal3d::nn
