#include "stal3d/eval/ap_ceiling.h"

namespace stal3d::eval {

EvalResult ap_ceiling(const std::vector<data::FrameAnnotations>& gt, const EvalOptions& options) {
  Predictions labels;
  for (const data::FrameAnnotations& frame : gt) {
    auto& dets = labels[frame.frame_id];
    for (data::KittiObject o : frame.objects) {
      if (o.type == "DontCare") continue;
      o.score = 1;
      o.has_score = true;
      dets.push_back(o);
    }
  }
  return evaluate_kitti(gt, labels, options);
}

bool ceiling_may_fall_short(const EvalResult& result) {
  for (const ClassResult& c : result.results)
    for (const int64_t n : c.num_gt)
      if (n < 81) return true;
  return false;
}

}  // namespace stal3d::eval
