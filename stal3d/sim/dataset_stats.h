#pragma once
// Summary statistics of a KITTI-layout dataset (simulated or real), so domains can be compared
// side by side: points per frame, labelled objects per frame and class, mean/std box sizes,
// LiDAR points per object in BEV distance bins, and the realism statistics (realism_stats.h).

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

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
};

// ROOT is a KITTI object root (holding training/) or its training/ folder itself. Frames are the
// velodyne files that have a label and calib file; DontCare labels are ignored.
DatasetStats compute_dataset_stats(const std::string& root);

std::string format_dataset_stats(const DatasetStats& s);
nlohmann::json dataset_stats_json(const DatasetStats& s);

}  // namespace stal3d::sim
