#include "stal3d/modules/roi_heads/proposal_layer.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include "stal3d/ops/nms.h"

namespace stal3d::nn {

Proposals propose(const at::Tensor& boxes_in, const at::Tensor& cls_in, const ProposalOptions& o) {
  TORCH_CHECK(boxes_in.dim() == 3 && boxes_in.size(2) == 7, "propose: boxes must be [B, N, 7], got ", boxes_in.sizes());
  TORCH_CHECK(cls_in.dim() == 3 && cls_in.size(1) == boxes_in.size(1), "propose: cls_logits must be [B, N, C]");
  const at::Tensor boxes = boxes_in.detach(), cls = cls_in.detach();
  const int64_t b = boxes.size(0), k = o.post_max_size;
  Proposals p;
  p.rois = at::zeros({b, k, 7}, boxes.options());
  p.roi_scores = at::zeros({b, k}, boxes.options());
  p.roi_labels = at::zeros({b, k}, boxes.options().dtype(at::kLong));
  p.valid = at::zeros({b, k}, boxes.options().dtype(at::kBool));
  for (int64_t s = 0; s < b; ++s) {
    // A non-finite box or logit here means the weights have gone non-finite or a size logit has
    // overflowed exp(); NMS would only report "boxes must be finite", which does not say that.
    const bool boxes_finite = at::isfinite(boxes[s]).all().item<bool>();
    TORCH_CHECK(boxes_finite && at::isfinite(cls[s]).all().item<bool>(), "propose: the dense head's ",
                boxes_finite ? "class logits" : "decoded boxes", " for frame ", s,
                " of the batch hold a NaN or Inf: the model has diverged (non-finite weights, or a box-size "
                "output beyond exp()'s range). Look at the loss and gradient-clipping curves of the run and "
                "resume from an earlier checkpoint with a lower learning rate.");
    auto [score, label] = cls[s].max(1);
    const at::Tensor keep = ops::nms_rotated(boxes[s].contiguous(), score.contiguous(), o.nms_threshold,
                                             o.pre_max_size, o.post_max_size);
    const int64_t n = keep.numel();
    if (n == 0) continue;
    p.rois[s].narrow(0, 0, n).copy_(boxes[s].index_select(0, keep));
    p.roi_scores[s].narrow(0, 0, n).copy_(score.index_select(0, keep));
    p.roi_labels[s].narrow(0, 0, n).copy_(label.index_select(0, keep) + 1);
    p.valid[s].narrow(0, 0, n).fill_(true);
  }
  return p;
}

}  // namespace stal3d::nn
