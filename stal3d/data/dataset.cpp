#include "stal3d/data/dataset.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>
#include <iostream>

#include "stal3d/data/custom_dataset.h"
#include "stal3d/data/kitti_dataset.h"
#include "stal3d/io/input_limits.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::data {

const std::string& Dataset::frame_id(int64_t i) const {
  TORCH_CHECK(i >= 0 && i < size(), "dataset '", config_.name, "' split '", split_, "': frame index ", i,
              " out of range [0, ", size(), ")");
  return ids_[static_cast<size_t>(i)];
}

void Dataset::set_pseudo_labels(std::shared_ptr<const std::map<std::string, PseudoLabels>> labels) {
  if (labels) {
    for (const auto& [id, p] : *labels) {
      TORCH_CHECK(p.boxes.defined() && p.boxes.dim() == 2 && p.boxes.size(1) == 7, "pseudo-labels of frame '", id,
                  "': boxes must be [M, 7], got ", p.boxes.defined() ? p.boxes.sizes() : at::IntArrayRef{});
      const int64_t m = p.boxes.size(0);
      TORCH_CHECK(p.classes.defined() && p.classes.dim() == 1 && p.classes.size(0) == m, "pseudo-labels of frame '",
                  id, "': classes must be [", m, "]");
      TORCH_CHECK(p.scores.defined() && p.scores.dim() == 1 && p.scores.size(0) == m, "pseudo-labels of frame '", id,
                  "': scores must be [", m, "]");
      const int64_t k = static_cast<int64_t>(config_.class_names.size());
      if (m > 0) {
        const int64_t worst = p.classes.abs().max().item<int64_t>(), least = p.classes.abs().min().item<int64_t>();
        TORCH_CHECK(least >= 1 && worst <= k, "pseudo-labels of frame '", id, "': class ids must be +-1..", k,
                    ", got |id| in [", least, ", ", worst, "]");
      }
    }
  }
  std::lock_guard<std::mutex> lock(pseudo_mutex_);
  pseudo_ = std::move(labels);
}

std::shared_ptr<const std::map<std::string, PseudoLabels>> Dataset::pseudo_labels() const {
  std::lock_guard<std::mutex> lock(pseudo_mutex_);
  return pseudo_;
}

void Dataset::bad_frame(const std::string& message) {
  TORCH_CHECK(config_.skip_bad_frames, message, " (set skip_bad_frames to skip such frames)");
  std::cerr << "stal3d data: skipping bad frame: " << message << "\n";
  skipped_.push_back(message);
}

Frame Dataset::finish(const std::string& id, at::Tensor raw, at::Tensor boxes, at::Tensor classes,
                      const std::string& point_file) const {
  const auto cols = config_.feature_columns();
  TORCH_CHECK(raw.size(1) == static_cast<int64_t>(config_.raw_point_features.size()), "point file '", point_file,
              "': expected ", config_.raw_point_features.size(), " columns, got ", raw.size(1));
  Frame f;
  f.id = id;
  f.points = raw.index_select(1, at::tensor(cols, at::kLong)).to(at::kFloat).contiguous();
  // NaN / Inf in any used column would poison voxel means and the BEV map; see input_limits.h.
  io::check_points(f.points, point_file);
  const at::Tensor shift = at::tensor({config_.shift_coor[0], config_.shift_coor[1], config_.shift_coor[2]}, at::kFloat);
  f.points.narrow(1, 0, 3).add_(shift);

  if (auto pseudo = pseudo_labels()) {
    auto it = pseudo->find(id);
    if (it == pseudo->end()) {
      clear_boxes(f);
    } else {
      f.gt_boxes = it->second.boxes.to(at::kFloat).contiguous().clone();
      f.gt_classes = it->second.classes.to(at::kLong).contiguous().clone();
      f.gt_scores = it->second.scores.to(at::kFloat).contiguous().clone();
    }
  } else if (boxes.defined() && boxes.size(0) > 0) {
    f.gt_boxes = boxes.to(at::kFloat).contiguous().clone();
    f.gt_boxes.narrow(1, 0, 3).add_(shift);
    f.gt_classes = classes.to(at::kLong).contiguous();
    f.gt_scores = at::ones({f.gt_boxes.size(0)}, at::kFloat);
  } else {
    clear_boxes(f);
  }
  // Reference order (ST3D prepare_data): drop boxes without points, then range masking.
  filter_min_points(f, config_.min_points_in_gt);
  filter_by_range(f, config_.point_cloud_range, config_.remove_outside_boxes);
  return f;
}

void filter_min_points(Frame& frame, int64_t min_points) {
  if (min_points <= 0 || frame.gt_boxes.size(0) == 0) return;
  const at::Tensor mask = ops::points_in_boxes_mask(frame.points.narrow(1, 0, 3).contiguous(), frame.gt_boxes);
  select_boxes(frame, mask.sum(1).ge(min_points));
}

void filter_by_range(Frame& frame, const std::vector<double>& r, bool remove_boxes) {
  TORCH_CHECK(r.size() == 6, "filter_by_range: expected 6 range values, got ", r.size());
  const at::Tensor x = frame.points.select(1, 0), y = frame.points.select(1, 1);
  const at::Tensor keep = x.ge(r[0]).logical_and_(x.le(r[3])).logical_and_(y.ge(r[1])).logical_and_(y.le(r[4]));
  if (!keep.all().item<bool>()) select_points(frame, keep);
  const int64_t m = frame.gt_boxes.size(0);
  if (!remove_boxes || m == 0) return;
  at::Tensor keep_boxes = at::zeros({m}, at::kBool);
  auto b = frame.gt_boxes.accessor<float, 2>();
  auto k = keep_boxes.accessor<bool, 1>();
  for (int64_t i = 0; i < m; ++i) {
    const double c = std::cos(b[i][6]), s = std::sin(b[i][6]);
    for (int corner = 0; corner < 8 && !k[i]; ++corner) {
      const double lx = ((corner & 1) ? 0.5 : -0.5) * b[i][3], ly = ((corner & 2) ? 0.5 : -0.5) * b[i][4];
      const double lz = ((corner & 4) ? 0.5 : -0.5) * b[i][5];
      const double px = b[i][0] + lx * c - ly * s, py = b[i][1] + lx * s + ly * c, pz = b[i][2] + lz;
      k[i] = px >= r[0] && px <= r[3] && py >= r[1] && py <= r[4] && pz >= r[2] && pz <= r[5];
    }
  }
  if (!keep_boxes.all().item<bool>()) select_boxes(frame, keep_boxes);
}

void wrap_headings(Frame& frame) {
  if (frame.gt_boxes.size(0) == 0) return;
  constexpr double kTwoPi = 6.283185307179586;
  at::Tensor h = frame.gt_boxes.select(1, 6);
  h.sub_(at::floor(h / kTwoPi + 0.5) * kTwoPi);
}

std::shared_ptr<Dataset> make_dataset(const DatasetConfig& config, const std::string& split) {
  if (config.format == "kitti") return std::make_shared<KittiDataset>(config, split);
  if (config.format == "custom") return std::make_shared<CustomDataset>(config, split);
  TORCH_CHECK(false, "dataset '", config.name, "': unknown format '", config.format, "' (expected kitti or custom)");
  return nullptr;
}

}  // namespace stal3d::data
