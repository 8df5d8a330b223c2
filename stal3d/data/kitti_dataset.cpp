#include "stal3d/data/kitti_dataset.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <filesystem>
#include <fstream>

#include "stal3d/data/frame_ids.h"
#include "stal3d/io/point_cloud_io.h"

namespace stal3d::data {
namespace fs = std::filesystem;
namespace {

struct NumberedObject {
  KittiObject object;
  int line_no;
};

// load_kitti_objects without losing the line numbers (class errors must name the line).
std::vector<NumberedObject> read_labels(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open label file '", path, "' (expected a KITTI label_2 file)");
  std::vector<NumberedObject> out;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    out.push_back({parse_kitti_object(line, path, line_no), line_no});
    check_label_object(out.back().object, path, line_no);
  }
  return out;
}

}  // namespace

KittiDataset::KittiDataset(const DatasetConfig& config, const std::string& split) : Dataset(config, split) {
  const fs::path root(config_.root);
  TORCH_CHECK(fs::is_directory(root), "dataset '", config_.name, "': root '", config_.root,
              "' is not a directory (expected a KITTI object root with training/ and ImageSets/)");
  training_ = fs::is_directory(root / "training") ? (root / "training").string() : root.string();
  has_labels_ = fs::is_directory(fs::path(training_) / "label_2");
  const fs::path split_file = root / "ImageSets" / (split + ".txt");
  TORCH_CHECK(fs::exists(split_file), "dataset '", config_.name, "': split file '", split_file.string(),
              "' is missing (expected one frame id per line)");
  const std::vector<std::string> ids = data::read_frame_ids(split_file.string());
  TORCH_CHECK(!ids.empty(), "dataset '", config_.name, "': split file '", split_file.string(),
              "' is empty (expected one frame id per line)");
  for (const auto& id : ids) {
    std::string missing;
    if (!fs::exists(velodyne_path(id))) missing = velodyne_path(id);
    else if (!fs::exists(calib_path(id))) missing = calib_path(id);
    else if (has_labels_ && !fs::exists(label_path(id))) missing = label_path(id);
    if (missing.empty()) {
      ids_.push_back(id);
    } else {
      bad_frame("frame '" + id + "' of '" + split_file.string() + "': missing file '" + missing + "'");
    }
  }
  TORCH_CHECK(!ids_.empty(), "dataset '", config_.name, "': no usable frame in split '", split, "'");
}

std::string KittiDataset::velodyne_path(const std::string& id) const {
  return (fs::path(training_) / "velodyne" / (id + ".bin")).string();
}
std::string KittiDataset::label_path(const std::string& id) const {
  return (fs::path(training_) / "label_2" / (id + ".txt")).string();
}
std::string KittiDataset::calib_path(const std::string& id) const {
  return (fs::path(training_) / "calib" / (id + ".txt")).string();
}

KittiCalib KittiDataset::calib(int64_t i) const { return load_kitti_calib(calib_path(frame_id(i))); }

data::FrameAnnotations KittiDataset::annotations(int64_t i) const {
  const std::string& id = frame_id(i);
  data::FrameAnnotations a{id, {}};
  if (has_labels_) a.objects = load_kitti_objects(label_path(id));
  return a;
}

Frame KittiDataset::load(int64_t i) const {
  const std::string& id = frame_id(i);
  const std::string bin = velodyne_path(id);
  at::Tensor raw = io::load_points_bin(bin, static_cast<int64_t>(config_.raw_point_features.size()));
  const bool pseudo = pseudo_labels() != nullptr;
  const bool need_labels = has_labels_ && !pseudo;
  KittiCalib cal;
  if (config_.fov_points_only || need_labels) cal = load_kitti_calib(calib_path(id));
  if (config_.fov_points_only) {
    raw = raw.index_select(0, kitti_fov_mask(raw, cal, config_.image_width, config_.image_height).nonzero().view({-1}));
  }
  at::Tensor boxes, classes;
  if (need_labels) {
    const std::string path = label_path(id);
    std::vector<float> b;
    std::vector<int64_t> c;
    for (const auto& [o, line_no] : read_labels(path)) {
      const int64_t cls = config_.class_id(o.type, path + ":" + std::to_string(line_no));
      if (cls == 0) continue;  // DontCare, untrained classes: evaluation only
      const auto lidar = camera_box_to_lidar(o.camera_box(), cal);
      b.insert(b.end(), lidar.begin(), lidar.end());
      c.push_back(cls);
    }
    const int64_t m = static_cast<int64_t>(c.size());
    boxes = m == 0 ? at::zeros({0, 7}, at::kFloat) : at::from_blob(b.data(), {m, 7}, at::kFloat).clone();
    classes = m == 0 ? at::zeros({0}, at::kLong) : at::from_blob(c.data(), {m}, at::kLong).clone();
  }
  return finish(id, raw, boxes, classes, bin);
}

at::Tensor kitti_fov_mask(const at::Tensor& points, const KittiCalib& calib, int64_t width, int64_t height) {
  const at::Tensor p = points.to(at::kFloat).contiguous();
  const int64_t n = p.size(0), stride = p.size(1);
  at::Tensor mask = at::zeros({n}, at::kBool);
  const float* src = p.data_ptr<float>();
  bool* dst = mask.data_ptr<bool>();
  // rect_to_image(lidar_to_rect(p)) as one 3x4 projection: P2 * [R0 * Tr; 0 0 0 1].
  Eigen::Matrix4d velo_to_rect = Eigen::Matrix4d::Identity();
  velo_to_rect.topRows<3>() = calib.R0_rect * calib.Tr_velo_to_cam;
  const Eigen::Matrix<double, 3, 4> proj = calib.P2 * velo_to_rect;
  for (int64_t i = 0; i < n; ++i) {
    const Eigen::Vector4d v(src[i * stride], src[i * stride + 1], src[i * stride + 2], 1.0);
    const Eigen::Vector3d img = proj * v;
    const double depth = img(2) - calib.P2(2, 3);  // as KittiCalib::rect_to_image and OpenPCDet
    const double u = img(0) / img(2), w = img(1) / img(2);
    dst[i] = depth >= 0 && u >= 0 && u < width && w >= 0 && w < height;
  }
  return mask;
}

}  // namespace stal3d::data
