#include "stal3d/data/frame.h"

#include <ATen/ATen.h>

namespace stal3d::data {

void select_boxes(Frame& frame, const at::Tensor& keep) {
  const at::Tensor idx = keep.nonzero().view({-1});
  frame.gt_boxes = frame.gt_boxes.index_select(0, idx).contiguous();
  frame.gt_classes = frame.gt_classes.index_select(0, idx).contiguous();
  frame.gt_scores = frame.gt_scores.index_select(0, idx).contiguous();
}

void select_points(Frame& frame, const at::Tensor& keep) {
  frame.points = frame.points.index_select(0, keep.nonzero().view({-1})).contiguous();
}

void clear_boxes(Frame& frame) {
  frame.gt_boxes = at::zeros({0, 7}, at::kFloat);
  frame.gt_classes = at::zeros({0}, at::kLong);
  frame.gt_scores = at::zeros({0}, at::kFloat);
}

}  // namespace stal3d::data
