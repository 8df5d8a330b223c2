#pragma once
// How far the matched detections' boxes are from the ground truth, per class: the size bias that
// STAL3D's Scale Filtering Module targets shows up here long before it shows in AP. Per frame and
// class, detections are taken in descending score and each claims the not yet matched
// ground-truth box of highest BEV IoU, if that IoU reaches `min_bev_iou` (0.5: a box that found
// its object, even with a biased size). Both sets are KITTI camera-frame objects, as evaluated.
//   {"Car": {"num_gt": G, "matched": M, "dl": .., "dw": .., "dh": ..,           mean signed (pred - gt), m
//            "abs_dl": .., "abs_dw": .., "abs_dh": .., "centre": ..,          mean |.|, BEV centre distance
//            "dz": .., "abs_dz": ..,            the box centre's height, pred - gt (up positive), and its |.|
//            "footprint_07": F, "vertical_miss": V, "vertical_miss_share": V / F}, ...}
// F: matches whose footprint reaches BEV IoU 0.7; V: those of them below 3-D IoU 0.7, which only
// their vertical extent (height, centre height) can cause.
// The height matters apart from the footprint: at 3-D IoU 0.7 a car whose footprint is right by
// BEV IoU 0.85 (a car 1.5 m tall) is missed once its centre is about 0.16 m too high or low.
// A class without matches has counts only.

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

nlohmann::json matched_box_errors(const std::vector<data::FrameAnnotations>& gt, const Predictions& predictions,
                                  const std::vector<std::string>& classes, double min_bev_iou = 0.5);

}  // namespace stal3d::eval
