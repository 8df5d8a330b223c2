#pragma once
// SECOND-IoU post-processing: score the unrefined test ROIs by IoU, class or a blend,
// drop low scores, class-agnostic rotated NMS, keep the top boxes.

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

#include "stal3d/modules/roi_heads/proposal_layer.h"

namespace stal3d::nn {

struct PostProcessingOptions {
  std::string score_type = "iou";  // "iou", "cls" or "hybrid_iou_cls"
  double iou_score_weight = 0.5;   // hybrid_iou_cls: w_iou iou + w_cls cls, the weights sum to 1
  double cls_score_weight = 0.5;
  double score_thresh = 0.1;
  double nms_thresh = 0.01;
  int64_t nms_pre_max_size = 4096;
  int64_t nms_post_max_size = 500;
};

struct FramePredictions {
  at::Tensor boxes;       // [P, 7]
  at::Tensor scores;      // [P] the NMS score
  at::Tensor labels;      // [P] 1-based
  at::Tensor cls_scores;  // [P] sigmoid of the ROI class logit
  at::Tensor iou_scores;  // [P] sigmoid of the IoU head
};

// Checks the options (score type known, hybrid weights summing to 1) with a clear error.
void validate(const PostProcessingOptions& options);

std::vector<FramePredictions> post_process(const Proposals& proposals, const at::Tensor& iou_logits,
                                           const PostProcessingOptions& options);

}  // namespace stal3d::nn
