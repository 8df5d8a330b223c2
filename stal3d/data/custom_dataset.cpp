#include "stal3d/data/custom_dataset.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "stal3d/common/atomic_file.h"
#include "stal3d/data/camera_view.h"
#include "stal3d/data/frame_ids.h"
#include "stal3d/io/input_limits.h"
#include "stal3d/io/point_cloud_io.h"

namespace stal3d::data {
namespace fs = std::filesystem;

std::vector<CustomLabel> load_custom_labels(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open label file '", path, "' (expected lines 'x y z dx dy dz heading class')");
  std::vector<CustomLabel> out;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const std::vector<std::string> tok = io::split_fields(line);
    TORCH_CHECK(tok.size() == 8, path, ":", line_no, ": expected 8 fields 'x y z dx dy dz heading class', got ",
                tok.size());
    CustomLabel l;
    static const char* const kField[7] = {"x", "y", "z", "dx", "dy", "dz", "heading"};
    const std::string where = path + ":" + std::to_string(line_no);
    for (int k = 0; k < 7; ++k) l.box[k] = io::finite_field(tok, k, kField[k], where);
    io::check_box(l.box.data(), kField, where);
    l.name = tok[7];
    out.push_back(std::move(l));
  }
  return out;
}

at::Tensor load_points_npy(const std::string& path, int64_t num_features) {
  TORCH_CHECK(num_features >= 1, "load_points_npy: num_features must be >= 1, got ", num_features);
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  TORCH_CHECK(in.good(), "cannot open point file '", path, "'");
  const std::streamoff bytes = in.tellg();
  in.seekg(0);
  char magic[8] = {};
  in.read(magic, 8);
  TORCH_CHECK(in.good() && std::memcmp(magic, "\x93NUMPY", 6) == 0, "point file '", path,
              "': not a NumPy .npy file (bad magic)");
  const int major = static_cast<unsigned char>(magic[6]);
  uint32_t header_len = 0;
  if (major == 1) {
    unsigned char l[2];
    in.read(reinterpret_cast<char*>(l), 2);
    header_len = l[0] | (l[1] << 8);
  } else {
    unsigned char l[4];
    in.read(reinterpret_cast<char*>(l), 4);
    header_len = l[0] | (l[1] << 8) | (l[2] << 16) | (static_cast<uint32_t>(l[3]) << 24);
  }
  // The length comes from the file: check it against the file before allocating (a 100-byte file
  // must not make the reader allocate gigabytes; found by fuzzing).
  const std::streamoff prefix = in.tellg();
  TORCH_CHECK(in.good() && static_cast<std::streamoff>(header_len) <= bytes - prefix, "point file '", path,
              "': truncated .npy header (", header_len, " header bytes declared, ", bytes - prefix, " in the file)");
  std::string header(header_len, '\0');
  in.read(header.data(), header_len);
  TORCH_CHECK(in.good(), "point file '", path, "': truncated .npy header");
  const bool f4 = header.find("'<f4'") != std::string::npos, f8 = header.find("'<f8'") != std::string::npos;
  TORCH_CHECK(f4 || f8, "point file '", path, "': expected dtype '<f4' or '<f8', header is ", header);
  TORCH_CHECK(header.find("'fortran_order': False") != std::string::npos, "point file '", path,
              "': expected C order (fortran_order False)");
  const auto sp = header.find("'shape':");
  TORCH_CHECK(sp != std::string::npos, "point file '", path, "': no shape in the .npy header");
  const auto open = header.find('(', sp), close = header.find(')', sp);
  TORCH_CHECK(open != std::string::npos && close != std::string::npos && open < close, "point file '", path,
              "': the .npy shape is not a tuple, header is ", header);
  std::vector<int64_t> shape;
  {
    std::string dims = header.substr(open + 1, close - open - 1);
    std::replace(dims.begin(), dims.end(), ',', ' ');
    std::istringstream s(dims);
    for (int64_t d; s >> d;) shape.push_back(d);
  }
  TORCH_CHECK(shape.size() == 2 && shape[1] == num_features, "point file '", path, "': expected shape (N, ",
              num_features, "), got ", c10::IntArrayRef(shape));
  const int64_t item = f4 ? 4 : 8;
  const int64_t data_bytes = bytes - static_cast<int64_t>(in.tellg());
  const int64_t row_bytes = shape[1] * item;
  // Rows checked against the file by division: a fuzzed shape must not overflow the product.
  TORCH_CHECK(shape[0] >= 0 && shape[0] <= data_bytes / row_bytes && data_bytes == shape[0] * row_bytes,
              "point file '", path, "': shape (", shape[0], ", ", shape[1], ") needs ", row_bytes,
              " bytes per point, the file holds ", data_bytes, " data bytes (truncated?)");
  at::Tensor t = at::empty({shape[0], shape[1]}, f4 ? at::kFloat : at::kDouble);
  in.read(reinterpret_cast<char*>(t.data_ptr()), data_bytes);
  TORCH_CHECK(in.good() || data_bytes == 0, "failed reading point file '", path, "'");
  return t.to(at::kFloat);
}

void write_custom_frame(const std::string& root, const std::string& id, const at::Tensor& points,
                        const std::vector<CustomLabel>& labels) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "write_custom_frame: points must be [N, C >= 3], got ",
              points.sizes());
  fs::create_directories(fs::path(root) / "points");
  fs::create_directories(fs::path(root) / "labels");
  const at::Tensor p = points.to(at::kFloat).contiguous();
  write_file_atomic((fs::path(root) / "points" / (id + ".bin")).string(), p.data_ptr<float>(),
                    static_cast<size_t>(p.numel()) * sizeof(float));
  std::ostringstream text;
  text.precision(9);
  for (const auto& l : labels) {
    TORCH_CHECK(!l.name.empty() && l.name.find_first_of(" \t\n") == std::string::npos,
                "write_custom_frame: class name '", l.name, "' must be one word");
    for (double v : l.box) text << v << " ";
    text << l.name << "\n";
  }
  write_file_atomic((fs::path(root) / "labels" / (id + ".txt")).string(), text.str());
}

void write_custom_split(const std::string& root, const std::string& split, const std::vector<std::string>& ids) {
  fs::create_directories(fs::path(root) / "ImageSets");
  std::string text;
  for (const auto& id : ids) text += id + "\n";
  write_file_atomic((fs::path(root) / "ImageSets" / (split + ".txt")).string(), text);
}

KittiCalib virtual_front_camera() {
  KittiCalib c;
  // KITTI's P2 intrinsics without the stereo baseline.
  c.P2 << 721.5377, 0, 609.5593, 0, 0, 721.5377, 172.854, 0, 0, 0, 1, 0;
  c.R0_rect.setIdentity();
  c.Tr_velo_to_cam << 0, -1, 0, 0, 0, 0, -1, 0, 1, 0, 0, 0;
  return c;
}

CustomDataset::CustomDataset(const DatasetConfig& config, const std::string& split) : Dataset(config, split) {
  const fs::path root(config_.root);
  TORCH_CHECK(fs::is_directory(root / "points"), "dataset '", config_.name, "': '", (root / "points").string(),
              "' is not a directory (expected a custom root with points/ and labels/)");
  root_ = root.string();
  has_labels_ = fs::is_directory(root / "labels");
  const fs::path split_file = root / "ImageSets" / (split + ".txt");
  std::vector<std::string> ids;
  if (fs::exists(split_file)) {
    ids = data::read_frame_ids(split_file.string());
    TORCH_CHECK(!ids.empty(), "dataset '", config_.name, "': split file '", split_file.string(),
                "' is empty (expected one frame id per line)");
  } else {
    for (const auto& e : fs::directory_iterator(root / "points")) {
      const auto ext = e.path().extension().string();
      if (ext == ".bin" || ext == ".npy") ids.push_back(e.path().stem().string());
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    TORCH_CHECK(!ids.empty(), "dataset '", config_.name, "': no .bin or .npy point file in '",
                (root / "points").string(), "'");
  }
  for (const auto& id : ids) {
    std::string missing;
    if (points_path(id).empty()) missing = (root / "points" / (id + ".bin")).string() + " (or .npy)";
    else if (has_labels_ && !fs::exists(label_path(id))) missing = label_path(id);
    if (missing.empty()) ids_.push_back(id);
    else bad_frame("frame '" + id + "' of dataset '" + config_.name + "': missing file '" + missing + "'");
  }
  TORCH_CHECK(!ids_.empty(), "dataset '", config_.name, "': no usable frame in split '", split, "'");
}

std::string CustomDataset::points_path(const std::string& id) const {
  for (const char* ext : {".bin", ".npy"}) {
    const fs::path p = fs::path(root_) / "points" / (id + ext);
    if (fs::exists(p)) return p.string();
  }
  return {};
}

std::string CustomDataset::label_path(const std::string& id) const {
  return (fs::path(root_) / "labels" / (id + ".txt")).string();
}

std::vector<CustomDataset::Box> CustomDataset::read_labels(const std::string& id) const {
  std::vector<Box> out;
  for (auto& l : load_custom_labels(label_path(id))) out.push_back({l.box, l.name});
  return out;
}

Frame CustomDataset::load(int64_t i) const {
  const std::string& id = frame_id(i);
  const std::string file = points_path(id);
  TORCH_CHECK(!file.empty(), "dataset '", config_.name, "': point file of frame '", id, "' is missing");
  const int64_t c = static_cast<int64_t>(config_.raw_point_features.size());
  at::Tensor raw = fs::path(file).extension() == ".npy" ? load_points_npy(file, c) : io::load_points_bin(file, c);
  at::Tensor boxes, classes;
  if (has_labels_ && !pseudo_labels()) {
    const std::string path = label_path(id);
    const auto labels = load_custom_labels(path);
    std::vector<float> b;
    std::vector<int64_t> cls;
    // Line numbers for class errors: count the non-comment lines again.
    std::ifstream in(path);
    std::string line;
    size_t next = 0;
    for (int line_no = 1; std::getline(in, line) && next < labels.size(); ++line_no) {
      const auto p = line.find_first_not_of(" \t\r");
      if (p == std::string::npos || line[p] == '#') continue;
      const auto& l = labels[next++];
      const int64_t id_cls = config_.class_id(l.name, path + ":" + std::to_string(line_no));
      if (id_cls == 0) continue;
      b.insert(b.end(), l.box.begin(), l.box.end());
      cls.push_back(id_cls);
    }
    const int64_t m = static_cast<int64_t>(cls.size());
    boxes = m == 0 ? at::zeros({0, 7}, at::kFloat) : at::from_blob(b.data(), {m, 7}, at::kFloat).clone();
    classes = m == 0 ? at::zeros({0}, at::kLong) : at::from_blob(cls.data(), {m}, at::kLong).clone();
  }
  return finish(id, raw, boxes, classes, file);
}

KittiCalib CustomDataset::calib(int64_t) const { return virtual_front_camera(); }

data::FrameAnnotations CustomDataset::annotations(int64_t i) const {
  const std::string& id = frame_id(i);
  data::FrameAnnotations a{id, {}};
  if (!has_labels_) return a;
  const KittiCalib cal = virtual_front_camera();
  const data::ImageSize image{static_cast<int>(config_.image_width), static_cast<int>(config_.image_height)};
  const std::string path = label_path(id);
  for (const auto& l : load_custom_labels(path)) {
    KittiObject o;
    const int64_t cls = config_.class_id(l.name, path);
    o.type = cls > 0 ? config_.class_names[cls - 1] : l.name;
    const auto cam = lidar_box_to_camera(l.box, cal);
    o.set_camera_box(cam);
    const Eigen::Vector3d centre = cal.lidar_to_rect({l.box[0], l.box[1], l.box[2]});
    if (centre.z() > 0) {
      o.bbox = data::project_camera_box(cam, cal, image);
    } else {
      o.bbox = {0, 0, 0, 0};  // behind the camera: no image box, outside every difficulty
    }
    o.alpha = -std::atan2(-l.box[1], l.box[0]) + o.ry;
    a.objects.push_back(o);
  }
  return a;
}

}  // namespace stal3d::data
