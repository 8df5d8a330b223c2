#pragma once
// The options that read frames of other layouts (sim/lidar_frame.h), shared by `dataset-stats` and
// `import-frames` so that both take the same flags and check them the same way.
#include <CLI/App.hpp>

#include <string>
#include <vector>

#include "stal3d/sim/lidar_frame.h"

namespace stal3d::cli {

struct LidarFrameCliOptions {
  std::vector<std::string> points, labels;
  sim::LidarFrameLayout layout;
  std::vector<double> origin;
};

// --points, --lidar-labels, --features, --intensity-scale, --sensor-origin, --yaw-deg, --min-range.
void add_lidar_frame_options(CLI::App* sub, LidarFrameCliOptions& o, const std::string& points_help);

// The layout with --sensor-origin in it; errors (prefixed with `command`) when the counts of
// --points and --lidar-labels differ or the origin is not x,y,z.
sim::LidarFrameLayout lidar_frame_layout(const LidarFrameCliOptions& o, const char* command);

}  // namespace stal3d::cli
