#include "stal3d/eval/eval_io.h"

#include <c10/util/Exception.h>

#include <filesystem>
#include <fstream>

namespace stal3d::eval {
namespace fs = std::filesystem;

std::string resolve_label_dir(const std::string& data_root) {
  const fs::path root(data_root);
  for (const fs::path& p : {root / "training" / "label_2", root / "label_2"})
    if (fs::is_directory(p)) return p.string();
  TORCH_CHECK(fs::is_directory(root), "ground-truth folder '", data_root, "' does not exist");
  return root.string();
}

std::vector<std::string> split_frame_ids(const std::string& data_root, const std::string& split) {
  const fs::path path = fs::path(data_root) / "ImageSets" / (split + ".txt");
  TORCH_CHECK(
      fs::is_regular_file(path), "split file '", path.string(),
      "' not found (expected <data root>/ImageSets/<split>.txt; use a frame-id list instead)");
  return data::read_frame_ids(path.string());
}

std::vector<data::FrameAnnotations> load_ground_truth(const std::string& label_dir,
                                                const std::vector<std::string>& frame_ids) {
  std::vector<data::FrameAnnotations> frames;
  frames.reserve(frame_ids.size());
  for (const auto& id : frame_ids) {
    const fs::path p = fs::path(label_dir) / (id + ".txt");
    TORCH_CHECK(fs::is_regular_file(p), "ground truth of frame '", id, "' not found: '", p.string(),
                "'");
    frames.push_back({id, data::load_kitti_labels(p.string())});
  }
  return frames;
}

Predictions load_predictions(const std::string& result_dir) {
  TORCH_CHECK(fs::is_directory(result_dir), "prediction folder '", result_dir, "' does not exist");
  Predictions pred;
  for (const auto& entry : fs::directory_iterator(result_dir)) {
    if (!entry.is_regular_file() || entry.path().extension() != ".txt") continue;
    auto objects = data::load_kitti_objects(entry.path().string());
    for (size_t i = 0; i < objects.size(); ++i) {
      TORCH_CHECK(objects[i].has_score, entry.path().string(), ": object ", i + 1,
                  " has no score: a KITTI result line needs 16 fields (the 16th is the score)");
    }
    pred[entry.path().stem().string()] = std::move(objects);
  }
  return pred;
}

}  // namespace stal3d::eval
