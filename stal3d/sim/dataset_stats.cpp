#include "stal3d/sim/dataset_stats.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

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

DatasetStats compute_frame_stats(const std::string& name, const std::vector<LidarFrameFiles>& frames,
                                 const LidarFrameLayout& layout, const BeamSource& beams) {
  check_lidar_frame_layout(layout, "dataset-stats");
  TORCH_CHECK(beams.ring_column < layout.features, "dataset-stats: the ring column ", beams.ring_column,
              " is not among the files' ", layout.features, " columns (0-based)");
  DatasetStats s = empty_stats(name);
  const auto& o = layout.sensor_origin;
  for (const LidarFrameFiles& f : frames) {
    TORCH_CHECK(!beams.ring_files || !f.rings.empty(), "dataset-stats: ", f.points, ": no ring file given for it");
    const LidarFrame frame = read_lidar_frame(f, layout, "dataset-stats");
    std::vector<double> flat;
    for (const auto& b : frame.boxes) flat.insert(flat.end(), b.begin(), b.end());
    add_frame(s, frame.points, frame.boxes, flat, frame.names);
    const int ring_column = frame.ring_column >= 0 ? frame.ring_column : beams.ring_column;
    if (beams.any())
      add_beams(s, frame.points, beams, ring_column >= 0 ? frame.raw.select(1, ring_column) : at::Tensor(),
                frame.raw.slice(1, 0, 3) - at::tensor({o[0], o[1], o[2]}, at::kDouble), f.points);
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
