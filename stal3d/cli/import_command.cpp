// `stal3d import-frames`: real frames of other layouts (nuScenes, Argoverse 2, SUSTechPOINTS
// samples) as a KITTI-layout dataset seen by a domain preset's synthetic camera, one frame per
// view of each sweep, so that infer, eval and viz run on them as on KITTI.

#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/frame_import.h"
#include "stal3d/sim/labels.h"

namespace stal3d::cli {
namespace {

struct ImportCliOptions {
  std::vector<std::string> points, labels;
  sim::LidarFrameLayout layout;
  std::vector<double> origin;
  std::vector<double> views{0};
  std::string camera_of, out;
};

void run_import(const ImportCliOptions& o) {
  TORCH_CHECK(o.points.size() == o.labels.size(), "import-frames: ", o.points.size(), " --points but ",
              o.labels.size(), " --lidar-labels (one label file per point file)");
  sim::LidarFrameLayout layout = o.layout;
  if (!o.origin.empty()) {
    TORCH_CHECK(o.origin.size() == 3, "import-frames: --sensor-origin expects x,y,z, got ", o.origin.size(), " values");
    layout.sensor_origin = {o.origin[0], o.origin[1], o.origin[2]};
  }
  std::vector<sim::LidarFrameFiles> frames;
  for (size_t k = 0; k < o.points.size(); ++k) frames.emplace_back(o.points[k], o.labels[k]);
  const sim::DomainConfig camera = sim::load_domain_config(o.camera_of);
  const std::vector<std::string> ids =
      sim::import_lidar_frames(frames, layout, o.views, sim::synthetic_calib(camera),
                               {camera.image_width, camera.image_height}, o.out);
  std::cout << fmt::format("wrote {} KITTI-layout frames ({} sweeps x {} views) into {}, seen by the camera of {}\n",
                           ids.size(), frames.size(), o.views.size(), o.out, o.camera_of);
}

}  // namespace

void register_import_frames(CLI::App& app, Action* action) {
  auto o = std::make_shared<ImportCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "import-frames", "real frames of other layouts as a KITTI-layout dataset (one frame per view of each sweep)");
  sub->add_option("--points", o->points, "float32 point files, N x --features")->required();
  sub->add_option("--lidar-labels", o->labels,
                  "one per --points: lines 'class x y z dx dy dz yaw ...' in the points' frame (box centre)")
      ->required();
  sub->add_option("--features", o->layout.features, "float32 columns per point (x, y, z, intensity, ...)")
      ->capture_default_str();
  sub->add_option("--intensity-scale", o->layout.intensity_scale, "multiplies the intensity (1/255 for 0..255)")
      ->capture_default_str();
  sub->add_option("--sensor-origin", o->origin, "the LiDAR's x,y,z in the files' frame (subtracted)")->delimiter(',');
  sub->add_option("--yaw-deg", o->layout.yaw_deg, "then turn points and boxes about z so that +x is forward")
      ->capture_default_str();
  sub->add_option("--min-range", o->layout.min_range, "leave out points nearer to the sensor (ego body, placeholders)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_option("--views", o->views, "yaws (deg, from forward, counter-clockwise) each sweep is seen along")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_option("--camera-of", o->camera_of, "domain preset whose synthetic camera and image size label the frames")
      ->required();
  sub->add_option("--out", o->out, "KITTI object root to write (training/, ImageSets/, sources.txt)")->required();
  sub->callback([o, action] { *action = [o] { run_import(*o); }; });
}

}  // namespace stal3d::cli
