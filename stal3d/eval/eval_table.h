#pragma once
// Reporting an EvalResult: the OpenPCDet-style text table and a JSON document with every number.

#include <nlohmann/json.hpp>

#include <string>

#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

// Per class and overlap set, an AP (R11) block then an AP_R40 block, e.g.
//   Car AP_R40@0.70, 0.70, 0.70:
//   bbox AP:94.5082, 89.6264, 87.6322
//   bev  AP:...
//   3d   AP:...
//   aos  AP:94.29, 89.32, 87.26
// followed by the mean over the classes.
std::string format_eval_table(const EvalResult& result);

// {"num_frames", "classes", "results": {cls: {"strict"|"loose": {"min_overlaps", "num_gt",
//  "AP_R11"|"AP_R40": {metric: {difficulty}}, "precision": {metric: {difficulty: [41]}},
//  "thresholds": {metric: {difficulty: [...]}}}}}, "mean": {...}, "flat": {"Car_3d/moderate_R40":
//  ..}}
nlohmann::json eval_result_to_json(const EvalResult& result);

// Writes eval_result_to_json atomically (stal3d::write_file_atomic).
void write_eval_json(const std::string& path, const EvalResult& result);

}  // namespace stal3d::eval
