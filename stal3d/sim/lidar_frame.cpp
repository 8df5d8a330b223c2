#include "stal3d/sim/lidar_frame.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cctype>
#include <cmath>
#include <fstream>
#include <iterator>

#include "stal3d/io/input_limits.h"
#include "stal3d/io/point_cloud_io.h"

namespace stal3d::sim {
namespace {

// "class x y z dx dy dz yaw ..." lines; errors name the file, the line and the field.
void read_class_first_boxes(const std::string& path, std::vector<std::array<double, 7>>& boxes,
                            std::vector<std::string>& names, const char* command) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), command, ": cannot open label file '", path,
              "' (expected lines 'class x y z dx dy dz yaw ...')");
  static const char* const kField[7] = {"x", "y", "z", "dx", "dy", "dz", "yaw"};
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const std::vector<std::string> tok = io::split_fields(line);
    TORCH_CHECK(tok.size() >= 8, path, ":", line_no, ": expected at least 8 fields 'class x y z dx dy dz yaw', got ",
                tok.size());
    std::array<double, 7> box{};
    const std::string where = path + ":" + std::to_string(line_no);
    for (int k = 0; k < 7; ++k) box[k] = io::finite_field(tok, k + 1, kField[k], where);
    io::check_box(box.data(), kField, where);
    boxes.push_back(box);
    names.push_back(tok[0]);
  }
}

// One uint8 ring id per point of `points_file` (n points), as a column of doubles.
at::Tensor read_ring_file(const std::string& file, std::int64_t n, const std::string& points_file,
                          const char* command) {
  std::ifstream in(file, std::ios::binary);
  TORCH_CHECK(in, command, ": cannot open the ring file '", file, "'");
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  TORCH_CHECK(static_cast<std::int64_t>(bytes.size()) == n, command, ": ", file, ": ", bytes.size(),
              " ring ids for the ", n, " points of ", points_file, ", expected one uint8 per point");
  return at::from_blob(bytes.data(), {n}, at::kByte).to(at::kDouble).unsqueeze(1);
}

}  // namespace

void check_lidar_frame_layout(const LidarFrameLayout& layout, const char* command) {
  TORCH_CHECK(layout.features >= 4, command, ": --features must be >= 4 (x, y, z, intensity), got ", layout.features);
  TORCH_CHECK(layout.intensity_scale > 0, command, ": --intensity-scale must be > 0, got ", layout.intensity_scale);
  TORCH_CHECK(layout.min_range >= 0, command, ": --min-range must be >= 0, got ", layout.min_range);
  TORCH_CHECK(std::isfinite(layout.yaw_deg), command, ": --yaw-deg must be finite");
}

LidarFrame read_lidar_frame(const LidarFrameFiles& f, const LidarFrameLayout& layout, const char* command) {
  check_lidar_frame_layout(layout, command);
  LidarFrame out;
  const double yaw = layout.yaw_deg * 3.14159265358979323846 / 180, c = std::cos(yaw), sn = std::sin(yaw);
  const auto& o = layout.sensor_origin;
  at::Tensor raw = io::load_points_bin(f.points, layout.features);
  io::check_points(raw.narrow(1, 0, 4), f.points);  // the intensity too: both commands use it
  raw = raw.to(at::kDouble);
  if (!f.rings.empty()) {
    raw = at::cat({raw, read_ring_file(f.rings, raw.size(0), f.points, command)}, 1);
    out.ring_column = layout.features;
  }
  if (layout.min_range > 0) {
    const at::Tensor rel = raw.slice(1, 0, 3) - at::tensor({o[0], o[1], o[2]}, at::kDouble);
    raw = raw.index_select(0, (rel.norm(2, 1) >= layout.min_range).nonzero().squeeze(1));
  }
  const at::Tensor x = raw.select(1, 0) - o[0], y = raw.select(1, 1) - o[1];
  out.points = at::stack({c * x - sn * y, sn * x + c * y, raw.select(1, 2) - o[2],
                          raw.select(1, 3) * layout.intensity_scale},
                         1);
  out.raw = raw;
  read_class_first_boxes(f.labels, out.boxes, out.names, command);
  for (auto& b : out.boxes) {
    const double bx = b[0] - o[0], by = b[1] - o[1];
    b = {c * bx - sn * by, sn * bx + c * by, b[2] - o[2], b[3], b[4], b[5], b[6] + yaw};
  }
  for (auto& n : out.names) n = kitti_class_name(n);
  return out;
}

std::string kitti_class_name(const std::string& name) {
  std::string lower;
  for (const char ch : name) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (lower == "car" || lower == "regular_vehicle") return "Car";
  if (lower == "pedestrian") return "Pedestrian";
  if (lower == "cyclist" || lower == "bicyclist") return "Cyclist";
  return name;
}

}  // namespace stal3d::sim
