#pragma once
// Training ROI sampling of the IoU head (OpenPCDet ProposalTargetLayer): 3-D IoU of each
// ROI with the GTs of its own class, then a fixed-size mix of foreground and background ROIs.
// Ignored GTs (negative ids) never match a positive ROI label, so the IoU head never sees them.

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>

#include <cstdint>

#include "stal3d/modules/roi_heads/proposal_layer.h"

namespace stal3d::nn {

struct RoiSamplerOptions {
  int64_t roi_per_image = 128;
  double fg_ratio = 0.5;
  double reg_fg_thresh = 0.55;
  double cls_fg_thresh = 0.75;
  double cls_bg_thresh_lo = 0.1;
  double hard_bg_ratio = 0.8;
};

struct SampledRois {
  at::Tensor rois;        // [B, R, 7]
  at::Tensor roi_labels;  // [B, R]
  at::Tensor iou_targets; // [B, R] raw 3-D IoU with the best GT of the ROI's class
  at::Tensor gt_of_rois;  // [B, R, 7] that GT, for box refinement (meaningless where the IoU is 0)
  at::Tensor rows;        // [B, R] index of the ROI in the proposals
  at::Tensor valid;       // [B, R] false for a sample without any proposal
};

// gt_boxes [B, M, 7], gt_classes [B, M] signed ids (0 = padding). The draws come from `generator`
// (LibTorch's global generator when none is given), so a caller can make them reproducible without
// reseeding global state.
SampledRois sample_rois(const Proposals& proposals, const at::Tensor& gt_boxes, const at::Tensor& gt_classes,
                        const RoiSamplerOptions& options, const c10::optional<at::Generator>& generator = c10::nullopt);

}  // namespace stal3d::nn
