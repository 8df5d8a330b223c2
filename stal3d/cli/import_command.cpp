// `stal3d import-frames`: real frames of other layouts (nuScenes, Argoverse 2, SUSTechPOINTS
// samples) as a KITTI-layout dataset seen by a domain preset's synthetic camera, one frame per
// view of each sweep, so that infer, eval and viz run on them as on KITTI.

#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/lidar_frame_options.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/frame_import.h"
#include "stal3d/sim/labels.h"

namespace stal3d::cli {
namespace {

struct ImportCliOptions : LidarFrameCliOptions {
  std::vector<double> views{0};
  std::string camera_of, out;
};

void run_import(const ImportCliOptions& o) {
  const sim::LidarFrameLayout layout = lidar_frame_layout(o, "import-frames");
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
  add_lidar_frame_options(sub, *o, "float32 point files, N x --features");
  sub->add_option("--views", o->views, "yaws (deg, from forward, counter-clockwise) each sweep is seen along")
      ->delimiter(',')
      ->capture_default_str();
  sub->add_option("--camera-of", o->camera_of, "domain preset whose synthetic camera and image size label the frames")
      ->required();
  sub->add_option("--out", o->out, "KITTI object root to write (training/, ImageSets/, sources.txt)")->required();
  sub->callback([o, action] { *action = [o] { run_import(*o); }; });
}

}  // namespace stal3d::cli
