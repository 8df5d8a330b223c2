#include "stal3d/modules/detectors/post_processing.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>

#include "stal3d/ops/nms.h"

namespace stal3d::nn {

void validate(const PostProcessingOptions& o) {
  TORCH_CHECK(o.score_type == "iou" || o.score_type == "cls" || o.score_type == "hybrid_iou_cls",
              "post_processing.score_type must be 'iou', 'cls' or 'hybrid_iou_cls', got '", o.score_type, "'");
  if (o.score_type == "hybrid_iou_cls") {
    TORCH_CHECK(std::fabs(o.iou_score_weight + o.cls_score_weight - 1.0) < 1e-6,
                "post_processing: hybrid_iou_cls weights must sum to 1, got ", o.iou_score_weight, " + ",
                o.cls_score_weight);
  }
}

std::vector<FramePredictions> post_process(const Proposals& p, const at::Tensor& iou_logits,
                                           const PostProcessingOptions& o) {
  validate(o);
  std::vector<FramePredictions> frames;
  for (int64_t s = 0; s < p.rois.size(0); ++s) {
    const at::Tensor valid = p.valid[s];
    const at::Tensor iou = at::sigmoid(iou_logits[s].detach());
    const at::Tensor cls = at::sigmoid(p.roi_scores[s]);
    at::Tensor score = o.score_type == "iou" ? iou
                       : o.score_type == "cls" ? cls
                                               : iou * o.iou_score_weight + cls * o.cls_score_weight;
    const at::Tensor keep_rows = (valid & (score >= o.score_thresh)).nonzero().squeeze(1);
    const at::Tensor boxes = p.rois[s].index_select(0, keep_rows).contiguous();
    const at::Tensor kept_scores = score.index_select(0, keep_rows).contiguous();
    const at::Tensor keep = ops::nms_rotated(boxes, kept_scores, o.nms_thresh, o.nms_pre_max_size, o.nms_post_max_size);
    const at::Tensor rows = keep_rows.index_select(0, keep);
    FramePredictions f;
    f.boxes = p.rois[s].index_select(0, rows);
    f.scores = score.index_select(0, rows);
    f.labels = p.roi_labels[s].index_select(0, rows);
    f.cls_scores = cls.index_select(0, rows);
    f.iou_scores = iou.index_select(0, rows);
    frames.push_back(f);
  }
  return frames;
}

}  // namespace stal3d::nn
