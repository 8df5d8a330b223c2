#include "stal3d/data/kitti_label.h"

#include <c10/util/Exception.h>

#include <cmath>
#include <fstream>

#include "stal3d/io/input_limits.h"

namespace stal3d::data {
namespace {

const char* const kFieldNames[16] = {"type", "truncated", "occluded", "alpha", "x1", "y1",
                                     "x2",   "y2",        "h",        "w",     "l",  "x",
                                     "y",    "z",         "ry",       "score"};

}  // namespace

KittiObject parse_kitti_object(const std::string& line, const std::string& file, int line_no) {
  const std::vector<std::string> tokens = io::split_fields(line);
  TORCH_CHECK(tokens.size() == 15 || tokens.size() == 16, file, ":", line_no,
              ": a KITTI object line has 15 fields (16 with a score), got ", tokens.size());
  double v[16] = {};
  const std::string where = file + ":" + std::to_string(line_no);
  for (size_t i = 1; i < tokens.size(); ++i) v[i] = io::finite_field(tokens, i, kFieldNames[i], where);
  KittiObject o;
  o.type = tokens[0];
  o.truncated = v[1];
  o.occluded = static_cast<int>(std::lround(v[2]));
  o.alpha = v[3];
  o.bbox = {v[4], v[5], v[6], v[7]};
  o.h = v[8];
  o.w = v[9];
  o.l = v[10];
  o.x = v[11];
  o.y = v[12];
  o.z = v[13];
  o.ry = v[14];
  if (tokens.size() == 16) {
    o.score = v[15];
    o.has_score = true;
  }
  return o;
}

namespace {

std::vector<KittiObject> read_objects(const std::string& path, bool ground_truth) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open KITTI label file '", path, "'");
  std::vector<KittiObject> objects;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    objects.push_back(parse_kitti_object(line, path, line_no));
    if (ground_truth) check_label_object(objects.back(), path, line_no);
  }
  return objects;
}

}  // namespace

std::vector<KittiObject> load_kitti_objects(const std::string& path) { return read_objects(path, false); }

std::vector<KittiObject> load_kitti_labels(const std::string& path) { return read_objects(path, true); }

void check_label_object(const KittiObject& o, const std::string& file, int line_no) {
  if (o.type == "DontCare") return;
  static const char* const kNames[7] = {"x", "y", "z", "h", "w", "l", "ry"};
  const double box[7] = {o.x, o.y, o.z, o.h, o.w, o.l, o.ry};
  io::check_box(box, kNames, file + ":" + std::to_string(line_no) + " (" + o.type + ")");
}

}  // namespace stal3d::data
