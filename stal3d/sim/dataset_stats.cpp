#include "stal3d/sim/dataset_stats.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "stal3d/common/string_printf.h"
#include "stal3d/data/kitti_calib.h"
#include "stal3d/data/kitti_label.h"
#include "stal3d/io/input_limits.h"
#include "stal3d/io/point_cloud_io.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::sim {
namespace fs = std::filesystem;

double RunningStats::std() const {
  if (n < 2) return 0;
  const double m = mean();
  return std::sqrt(std::max(0.0, sum_sq / n - m * m));
}

namespace {

// One frame into the statistics: points [N, >= 4] float (x, y, z, intensity in [0, 1]) in the
// sensor frame, every labelled box (what is inside a box is not background), and the boxes the
// per-class figures count with their class names.
void add_frame(DatasetStats& s, const at::Tensor& points, const std::vector<std::array<double, 7>>& all_boxes,
               const std::vector<double>& flat, const std::vector<std::string>& names) {
  ++s.frames;
  s.points_per_frame.add(static_cast<double>(points.size(0)));
  const at::Tensor xyzi = points.slice(1, 0, 4).to(at::kFloat).contiguous();
  add_realism_frame(s.realism, xyzi.data_ptr<float>(), xyzi.size(0), all_boxes);
  std::map<std::string, int> count;
  for (auto& [name, c] : s.classes) count[name] = 0;
  std::vector<long long> inside(names.size(), 0);
  if (!names.empty() && points.size(0) > 0) {
    const at::Tensor boxes = at::tensor(flat, at::kDouble).reshape({(int64_t)names.size(), 7}).to(at::kFloat);
    const at::Tensor idx = ops::points_in_boxes_mask(xyzi.slice(1, 0, 3).contiguous(), boxes).sum(1);
    for (size_t k = 0; k < names.size(); ++k) inside[k] = idx[k].item<int64_t>();
  }
  for (size_t k = 0; k < names.size(); ++k) {
    ClassStats& c = s.classes[names[k]];
    if (c.points_by_distance.empty()) c.points_by_distance.resize(s.distance_edges.size());
    ++count[names[k]];
    c.length.add(flat[k * 7 + 3]);
    c.width.add(flat[k * 7 + 4]);
    c.height.add(flat[k * 7 + 5]);
    const double dist = std::hypot(flat[k * 7], flat[k * 7 + 1]);
    size_t bin = 0;
    while (bin + 1 < s.distance_edges.size() && dist >= s.distance_edges[bin + 1]) ++bin;
    c.points_by_distance[bin].add(static_cast<double>(inside[k]));
    if (inside[k] == 0) ++c.zero_point_boxes;
  }
  for (auto& [name, n] : count) s.classes[name].per_frame.add(n);
}

// The frame's points (x, y, z in the sensor frame, up to sensor_z) into the per-beam statistics;
// `ring` holds the ring ids when the files carry them (a column, or a ring file), `file_xyz` the
// points as the file orders and orients them round the sensor (for rings_from_order). `file` names
// the file in errors.
void add_beams(DatasetStats& s, const at::Tensor& points, const BeamSource& source, const at::Tensor& ring,
               const at::Tensor& file_xyz, const std::string& file) {
  const at::Tensor xyz =
      (points.slice(1, 0, 3).to(at::kDouble) - at::tensor({0.0, 0.0, source.sensor_z}, at::kDouble)).contiguous();
  const double* p = xyz.data_ptr<double>();
  const std::int64_t n = xyz.size(0);
  std::vector<int> beam;
  if (ring.defined()) {
    const at::Tensor r = ring.to(at::kDouble).contiguous();
    const double* v = r.data_ptr<double>();
    beam.resize(static_cast<size_t>(n));
    for (std::int64_t k = 0; k < n; ++k) {
      TORCH_CHECK(v[k] >= 0 && v[k] < 512 && v[k] == std::floor(v[k]), "dataset-stats: ", file, ": point ", k,
                  ": the ring id holds ", v[k], ", expected a beam id 0-511");
      beam[static_cast<size_t>(k)] = static_cast<int>(v[k]);
    }
  } else if (source.rings_from_order) {
    const at::Tensor f = file_xyz.to(at::kDouble).contiguous();
    beam = rings_from_scan_order(f.data_ptr<double>(), n, 3);
    TORCH_CHECK(beam.empty() || beam.back() < 512, "dataset-stats: ", file, ": the point order turns ", beam.back() + 1,
                " times round the sensor, expected one revolution per ring (at most 512): the file does not store ",
                "its points ring by ring");
  } else {
    beam = beams_by_elevation(p, n, 3, source.elevations_deg, source.origin_heights);
  }
  add_beam_frame(s.beams, p, n, 3, beam);
}

DatasetStats empty_stats(const std::string& root) {
  DatasetStats s;
  s.root = root;
  s.distance_edges = {0, 10, 20, 30, 40, 50, 60, 70};
  return s;
}

// Classes first seen after some frames: the earlier frames had none of them.
void finish_stats(DatasetStats& s) {
  for (auto& [name, c] : s.classes)
    while (c.per_frame.n < s.frames) c.per_frame.add(0);
}

// "class x y z dx dy dz yaw ..." lines; errors name the file, the line and the field.
void read_class_first_boxes(const std::string& path, std::vector<std::array<double, 7>>& boxes,
                            std::vector<std::string>& names) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "dataset-stats: cannot open label file '", path, "' (expected lines 'class x y z dx dy dz yaw ...')");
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

}  // namespace

DatasetStats compute_dataset_stats(const std::string& root, const BeamSource& beams) {
  TORCH_CHECK(beams.ring_column < 0 && !beams.ring_files,
              "dataset-stats: KITTI point files hold x, y, z, intensity and no ring column: tell real KITTI files' ",
              "beams apart by their point order (--rings-from-order), simulated frames' by the preset's elevations ",
              "(--beams-of)");
  fs::path training = fs::path(root) / "training";
  if (!fs::is_directory(training / "velodyne")) training = fs::path(root);
  TORCH_CHECK(fs::is_directory(training / "velodyne") && fs::is_directory(training / "label_2") &&
                  fs::is_directory(training / "calib"),
              "dataset-stats: '", root, "' is not a KITTI object root (expected training/velodyne, ",
              "training/label_2 and training/calib)");
  DatasetStats s = empty_stats(root);
  std::vector<std::string> ids;
  for (const auto& e : fs::directory_iterator(training / "velodyne"))
    if (e.path().extension() == ".bin") ids.push_back(e.path().stem().string());
  std::sort(ids.begin(), ids.end());
  for (const auto& id : ids) {
    const fs::path label = training / "label_2" / (id + ".txt"), calib_path = training / "calib" / (id + ".txt");
    // A listed frame without its label or calib is a broken dataset, not a smaller one.
    TORCH_CHECK(fs::exists(label), "dataset-stats: ", label.string(), " is missing (frame ", id,
                " has a point file; every frame needs label_2/<id>.txt and calib/<id>.txt)");
    TORCH_CHECK(fs::exists(calib_path), "dataset-stats: ", calib_path.string(), " is missing (frame ", id,
                " has a point file; every frame needs label_2/<id>.txt and calib/<id>.txt)");
    const std::string points_file = (training / "velodyne" / (id + ".bin")).string();
    const at::Tensor points = io::load_points_bin(points_file, 4);
    io::check_points(points, points_file);  // the intensity too: the statistics bin it
    const auto calib = data::load_kitti_calib(calib_path.string());
    const auto objects = data::load_kitti_objects(label.string());
    std::vector<double> flat;
    std::vector<std::string> names;
    // Every labelled box, DontCare and the classes nobody trains on included.
    std::vector<std::array<double, 7>> all_boxes;
    for (const auto& o : objects) {
      const auto box = data::camera_box_to_lidar(o.camera_box(), calib);
      all_boxes.push_back({box[0], box[1], box[2], box[3], box[4], box[5], box[6]});
      if (o.type == "DontCare") continue;
      flat.insert(flat.end(), box.begin(), box.end());
      names.push_back(o.type);
    }
    add_frame(s, points, all_boxes, flat, names);
    if (beams.any()) add_beams(s, points, beams, at::Tensor(), points.slice(1, 0, 3), points_file);
  }
  finish_stats(s);
  return s;
}

std::string kitti_class_name(const std::string& name) {
  std::string lower;
  for (const char ch : name) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (lower == "car" || lower == "regular_vehicle") return "Car";
  if (lower == "pedestrian") return "Pedestrian";
  if (lower == "cyclist" || lower == "bicyclist") return "Cyclist";
  return name;
}

// One uint8 ring id per point of `points_file` (n points), as a column of doubles.
at::Tensor read_ring_file(const std::string& file, std::int64_t n, const std::string& points_file) {
  std::ifstream in(file, std::ios::binary);
  TORCH_CHECK(in, "dataset-stats: cannot open the ring file '", file, "'");
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  TORCH_CHECK(static_cast<std::int64_t>(bytes.size()) == n, "dataset-stats: ", file, ": ", bytes.size(),
              " ring ids for the ", n, " points of ", points_file, ", expected one uint8 per point");
  return at::from_blob(bytes.data(), {n}, at::kByte).to(at::kDouble).unsqueeze(1);
}

DatasetStats compute_frame_stats(const std::string& name, const std::vector<LidarFrameFiles>& frames,
                                 const LidarFrameLayout& layout, const BeamSource& beams) {
  TORCH_CHECK(layout.features >= 4, "dataset-stats: --features must be >= 4 (x, y, z, intensity), got ",
              layout.features);
  TORCH_CHECK(beams.ring_column < layout.features, "dataset-stats: the ring column ", beams.ring_column,
              " is not among the files' ", layout.features, " columns (0-based)");
  TORCH_CHECK(layout.intensity_scale > 0, "dataset-stats: --intensity-scale must be > 0, got ", layout.intensity_scale);
  TORCH_CHECK(layout.min_range >= 0, "dataset-stats: --min-range must be >= 0, got ", layout.min_range);
  DatasetStats s = empty_stats(name);
  const double yaw = layout.yaw_deg * 3.14159265358979323846 / 180, c = std::cos(yaw), sn = std::sin(yaw);
  const auto& o = layout.sensor_origin;
  for (const LidarFrameFiles& f : frames) {
    at::Tensor raw = io::load_points_bin(f.points, layout.features);
    io::check_points(raw.narrow(1, 0, 4), f.points);  // the intensity too: the statistics bin it
    raw = raw.to(at::kDouble);
    int ring_column = beams.ring_column;
    if (beams.ring_files) {
      TORCH_CHECK(!f.rings.empty(), "dataset-stats: ", f.points, ": no ring file given for it");
      raw = at::cat({raw, read_ring_file(f.rings, raw.size(0), f.points)}, 1);
      ring_column = layout.features;
    }
    if (layout.min_range > 0) {
      const at::Tensor rel = raw.slice(1, 0, 3) - at::tensor({o[0], o[1], o[2]}, at::kDouble);
      raw = raw.index_select(0, (rel.norm(2, 1) >= layout.min_range).nonzero().squeeze(1));
    }
    const at::Tensor x = raw.select(1, 0) - o[0], y = raw.select(1, 1) - o[1];
    const at::Tensor points = at::stack({c * x - sn * y, sn * x + c * y, raw.select(1, 2) - o[2],
                                         raw.select(1, 3) * layout.intensity_scale},
                                        1);
    std::vector<std::array<double, 7>> boxes;
    std::vector<std::string> names;
    read_class_first_boxes(f.labels, boxes, names);
    std::vector<double> flat;
    for (auto& b : boxes) {
      const double bx = b[0] - o[0], by = b[1] - o[1];
      b = {c * bx - sn * by, sn * bx + c * by, b[2] - o[2], b[3], b[4], b[5], b[6] + yaw};
      flat.insert(flat.end(), b.begin(), b.end());
    }
    for (auto& n : names) n = kitti_class_name(n);
    add_frame(s, points, boxes, flat, names);
    if (beams.any())
      add_beams(s, points, beams, ring_column >= 0 ? raw.select(1, ring_column) : at::Tensor(),
                raw.slice(1, 0, 3) - at::tensor({o[0], o[1], o[2]}, at::kDouble), f.points);
  }
  finish_stats(s);
  return s;
}

std::string format_dataset_stats(const DatasetStats& s) {
  std::string out = string_printf("dataset %s: %d frames, points/frame %.0f +- %.0f\n", s.root.c_str(), s.frames,
                                  s.points_per_frame.mean(), s.points_per_frame.std());
  for (const auto& [name, c] : s.classes) {
    out += string_printf("%-11s %.2f objects/frame, l %.2f+-%.2f  w %.2f+-%.2f  h %.2f+-%.2f, %lld with 0 points\n",
                         name.c_str(), c.per_frame.mean(), c.length.mean(), c.length.std(), c.width.mean(),
                         c.width.std(), c.height.mean(), c.height.std(), c.zero_point_boxes);
    out += "            points/object by distance:";
    for (size_t k = 0; k < c.points_by_distance.size(); ++k) {
      if (c.points_by_distance[k].n == 0) continue;
      const std::string hi = k + 1 < s.distance_edges.size() ? string_printf("%.0f", s.distance_edges[k + 1]) : "";
      out += string_printf(" [%.0f,%s) %.0f (n=%lld)", s.distance_edges[k], hi.c_str(),
                           c.points_by_distance[k].mean(), c.points_by_distance[k].n);
    }
    out += "\n";
  }
  out += format_realism(s.realism);
  if (!s.beams.empty()) out += format_beam_stats(s.beams);
  return out;
}

nlohmann::json dataset_stats_json(const DatasetStats& s) {
  auto rs = [](const RunningStats& r) { return nlohmann::json{{"mean", r.mean()}, {"std", r.std()}, {"n", r.n}}; };
  nlohmann::json j{{"root", s.root}, {"frames", s.frames}, {"points_per_frame", rs(s.points_per_frame)},
                   {"distance_edges", s.distance_edges}};
  for (const auto& [name, c] : s.classes) {
    nlohmann::json bins = nlohmann::json::array();
    for (const auto& b : c.points_by_distance) bins.push_back(rs(b));
    j["classes"][name] = {{"objects_per_frame", rs(c.per_frame)}, {"length", rs(c.length)},
                          {"width", rs(c.width)},  {"height", rs(c.height)},
                          {"points_by_distance", bins}, {"zero_point_boxes", c.zero_point_boxes}};
  }
  j["realism"] = realism_json(s.realism);
  if (!s.beams.empty()) j["beams"] = beam_stats_json(s.beams);
  return j;
}

}  // namespace stal3d::sim
