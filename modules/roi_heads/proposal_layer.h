#pragma once
// The proposal layer of SECOND-IoU: per sample, score = max over classes of the raw
// class logit, label = argmax + 1, top `pre_max_size` by score, rotated-BEV NMS, at most
// `post_max_size` kept. Unfilled slots are zero boxes with `valid` false (the reference leaves
// them as zero boxes with score 0; masking them keeps them out of every later step).

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace stal3d::nn {

struct ProposalOptions {
  int64_t pre_max_size = 9000;
  int64_t post_max_size = 512;
  double nms_threshold = 0.8;
};

inline ProposalOptions train_proposals() { return {9000, 512, 0.8}; }
inline ProposalOptions test_proposals() { return {1024, 100, 0.7}; }

struct Proposals {
  at::Tensor rois;        // [B, K, 7]
  at::Tensor roi_scores;  // [B, K] raw logits
  at::Tensor roi_labels;  // [B, K] int64, 1-based, 0 in empty slots
  at::Tensor valid;       // [B, K] bool
};

// boxes [B, N, 7] decoded, cls_logits [B, N, C]. Works without gradients (proposals are detached).
Proposals propose(const at::Tensor& boxes, const at::Tensor& cls_logits, const ProposalOptions& options);

}  // namespace stal3d::nn
