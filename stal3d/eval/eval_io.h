#pragma once
// Loading the evaluation inputs from disk: KITTI label_2 folders with a split or frame-id list,
// and KITTI result folders (one <frame id>.txt per frame, 16 fields with a score).

#include <string>
#include <vector>

#include "stal3d/data/frame_ids.h"
#include "stal3d/eval/kitti_eval.h"

namespace stal3d::eval {

// The label folder of a KITTI data root: <root>/training/label_2, <root>/label_2, or <root>
// itself when it holds the .txt files directly.
std::string resolve_label_dir(const std::string& data_root);

// <data_root>/ImageSets/<split>.txt.
std::vector<std::string> split_frame_ids(const std::string& data_root, const std::string& split);

// <label_dir>/<id>.txt for every id; a missing file is an error.
std::vector<data::FrameAnnotations> load_ground_truth(const std::string& label_dir,
                                                const std::vector<std::string>& frame_ids);

// Every <id>.txt in `result_dir`; each line needs the 16th field (score).
Predictions load_predictions(const std::string& result_dir);

}  // namespace stal3d::eval
