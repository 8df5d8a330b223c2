#pragma once
// The AP a perfect detector gets on a ground truth: its labels (DontCare left out) as detections.
// The KITTI protocol samples precision at the recall each detection's score reaches, so on few
// labelled objects even a perfect detector's AP is far below 100: with one valid object a single
// true positive fills only the first of the 41 precision slots, which R40 leaves out (R40 0, R11
// 100 / 11); with n <= 40 objects R40 is 100 (n - 1) / 40. A model's AP on such a test set means
// little beside this ceiling; `stal3d eval` prints it when it is below 100.

#include <vector>

#include "stal3d/data/kitti_label.h"
#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

EvalResult ap_ceiling(const std::vector<data::FrameAnnotations>& gt, const EvalOptions& options);

// Whether some class and difficulty has too few valid objects for a perfect detector to reach 100
// (fewer than 81: the 41 thresholds need 80 to cover every recall slot).
bool ceiling_may_fall_short(const EvalResult& result);

}  // namespace stal3d::eval
