#include "stal3d/cli/lidar_frame_options.h"

#include <c10/util/Exception.h>

namespace stal3d::cli {

void add_lidar_frame_options(CLI::App* sub, LidarFrameCliOptions& o, const std::string& points_help) {
  sub->add_option("--points", o.points, points_help);
  sub->add_option("--lidar-labels", o.labels,
                  "one per --points: lines 'class x y z dx dy dz yaw ...' in the points' frame (box centre)");
  sub->add_option("--features", o.layout.features, "float32 columns per point (x, y, z, intensity, ...)")
      ->capture_default_str();
  sub->add_option("--intensity-scale", o.layout.intensity_scale, "multiplies the intensity (1/255 for 0..255)")
      ->capture_default_str();
  sub->add_option("--sensor-origin", o.origin, "the LiDAR's x,y,z in the files' frame (subtracted)")->delimiter(',');
  sub->add_option("--yaw-deg", o.layout.yaw_deg, "then turn points and boxes about z so that +x is forward")
      ->capture_default_str();
  sub->add_option("--min-range", o.layout.min_range,
                  "with --points: leave out points nearer to the sensor (ego body, no-return placeholders)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

sim::LidarFrameLayout lidar_frame_layout(const LidarFrameCliOptions& o, const char* command) {
  TORCH_CHECK(o.points.size() == o.labels.size(), command, ": ", o.points.size(), " --points but ", o.labels.size(),
              " --lidar-labels (one label file per point file)");
  sim::LidarFrameLayout layout = o.layout;
  if (!o.origin.empty()) {
    TORCH_CHECK(o.origin.size() == 3, command, ": --sensor-origin expects x,y,z, got ", o.origin.size(), " values");
    layout.sensor_origin = {o.origin[0], o.origin[1], o.origin[2]};
  }
  return layout;
}

}  // namespace stal3d::cli
