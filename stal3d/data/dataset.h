#pragma once
// One interface over the dataset formats (KITTI object layout, custom LiDAR-frame layout). A
// Dataset knows its frame ids for one split and loads a frame fully prepared up to augmentation:
// feature selection, SHIFT_COOR, class mapping, range filtering, the minimum-points filter, and
// labels or injected pseudo-labels.

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "stal3d/data/dataset_config.h"
#include "stal3d/data/frame.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"

namespace stal3d::data {

class Dataset {
 public:
  virtual ~Dataset() = default;
  int64_t size() const { return static_cast<int64_t>(ids_.size()); }
  const std::string& frame_id(int64_t i) const;
  const std::vector<std::string>& frame_ids() const { return ids_; }
  const DatasetConfig& config() const { return config_; }
  const std::string& split() const { return split_; }
  virtual Frame load(int64_t i) const = 0;   // thread-safe; class mapping, shift, range filter, min points, labels or
                                             // pseudo-labels; no augmentation
  virtual bool has_labels() const = 0;
  // For evaluation with stal3d::eval: the frame's ground truth as KITTI camera-frame objects (DontCare etc. kept) and
  // the calibration to export predictions with eval::predictions_to_kitti (custom datasets: a virtual front camera,
  // see custom_dataset.h).
  virtual data::FrameAnnotations annotations(int64_t i) const = 0;
  virtual data::KittiCalib calib(int64_t i) const = 0;
  // Pseudo-label mode: once set, every frame's labels come from this map (a frame with no entry has zero boxes);
  // nullptr returns to the dataset's own labels. Frames with zero boxes are valid everywhere.
  void set_pseudo_labels(std::shared_ptr<const std::map<std::string, PseudoLabels>> labels);
  std::shared_ptr<const std::map<std::string, PseudoLabels>> pseudo_labels() const;

  // Frames left out at construction because skip_bad_frames was set (one message each, also logged).
  const std::vector<std::string>& skipped_frames() const { return skipped_; }

  // Keeps the first n frames of the split (the lite experiments cut frames, not the method).
  void keep_first(int64_t n) {
    if (n >= 0 && n < size()) ids_.resize(static_cast<size_t>(n));
  }

 protected:
  Dataset(DatasetConfig config, std::string split) : config_(std::move(config)), split_(std::move(split)) {}
  // The shared tail of load(): raw points [N, raw columns] in the sensor frame and raw-frame labels
  // (or none when pseudo-labels are active) -> the prepared frame.
  Frame finish(const std::string& id, at::Tensor raw_points, at::Tensor boxes, at::Tensor classes,
               const std::string& point_file) const;
  // Records a bad frame: throws, or logs and remembers it when skip_bad_frames is set.
  void bad_frame(const std::string& message);

  DatasetConfig config_;
  std::string split_;
  std::vector<std::string> ids_;
  std::vector<std::string> skipped_;

 private:
  mutable std::mutex pseudo_mutex_;
  std::shared_ptr<const std::map<std::string, PseudoLabels>> pseudo_;
};

std::shared_ptr<Dataset> make_dataset(const DatasetConfig& config, const std::string& split);

// Point-cloud range filtering as OpenPCDet's mask_points_and_boxes_outside_range: points
// with x and y inside the range (z is left to the voxelizer), boxes with at least one corner inside
// the full 3-D range (only when remove_boxes).
void filter_by_range(Frame& frame, const std::vector<double>& range, bool remove_boxes = true);
// Drops boxes with fewer than `min_points` points inside (OpenPCDet's MIN_POINTS_OF_GT).
void filter_min_points(Frame& frame, int64_t min_points);
// Wraps headings into [-pi, pi) (limit_period, offset 0.5, period 2 pi).
void wrap_headings(Frame& frame);

}  // namespace stal3d::data
