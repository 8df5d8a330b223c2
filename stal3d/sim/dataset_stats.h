#pragma once
// Summary statistics of a KITTI-layout dataset (simulated or real), so domains can be compared
// side by side: points per frame, labelled objects per frame and class, mean/std box sizes,
// LiDAR points per object in BEV distance bins, and the realism statistics (realism_stats.h).

#include <array>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "stal3d/sim/beam_stats.h"
#include "stal3d/sim/lidar_frame.h"
#include "stal3d/sim/realism_stats.h"

namespace stal3d::sim {

struct RunningStats {
  long long n = 0;
  double sum = 0, sum_sq = 0;
  void add(double v) { ++n, sum += v, sum_sq += v * v; }
  double mean() const { return n ? sum / n : 0; }
  double std() const;
};

struct ClassStats {
  RunningStats per_frame;  // objects of the class per frame
  RunningStats length, width, height;
  std::vector<RunningStats> points_by_distance;  // one per distance bin
  long long zero_point_boxes = 0;
};

struct DatasetStats {
  std::string root;
  int frames = 0;
  RunningStats points_per_frame;
  std::vector<double> distance_edges;  // bin k is [edges[k], edges[k+1]); the last is open
  std::map<std::string, ClassStats> classes;
  RealismStats realism = make_realism_stats();  // ground, background and intensity (realism_stats.h)
  BeamStats beams;                              // per beam (beam_stats.h), when a BeamSource was given
};

// How to tell the beams apart, if at all: a column of the point files that holds each point's ring
// id (real nuScenes / SUSTechPOINTS files), the files' point order (real KITTI files store their
// points ring by ring: rings_from_scan_order), or the elevations of a simulated sensor's beams
// (simulated frames: the nearest configured beam).
struct BeamSource {
  int ring_column = -1;
  // Each frame's ring ids in a file of their own (LidarFrameFiles::rings): Argoverse 2's sweeps
  // keep theirs in a column the derived point files dropped (scripts/lib/av2_points.mjs).
  bool ring_files = false;
  bool rings_from_order = false;
  std::vector<double> elevations_deg;
  std::vector<double> origin_heights;  // per beam: its laser's origin above the sensor (m); empty = 0
  double sensor_z = 0;  // the sensor's height in the point frame, for the elevations
  bool any() const { return ring_column >= 0 || ring_files || rings_from_order || !elevations_deg.empty(); }
};

// ROOT is a KITTI object root (holding training/) or its training/ folder itself. Frames are the
// velodyne files that have a label and calib file; DontCare labels are ignored.
DatasetStats compute_dataset_stats(const std::string& root, const BeamSource& beams = {});

// Frames of other layouts (lidar_frame.h). The statistics are taken in the sensor's frame with +x
// forward, as KITTI's.
// A ring column counts in the files' columns (0-based, below `features`).
DatasetStats compute_frame_stats(const std::string& name, const std::vector<LidarFrameFiles>& frames,
                                 const LidarFrameLayout& layout, const BeamSource& beams = {});

std::string format_dataset_stats(const DatasetStats& s);
nlohmann::json dataset_stats_json(const DatasetStats& s);

}  // namespace stal3d::sim
