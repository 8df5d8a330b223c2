// The `sim` benchmark group: frames per second of `stal3d simulate` (two worker threads, files
// written) for kitti_like, waymo_like and the urban presets, and the points per frame of every
// preset next to the real sensors' typical figures.

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include "bench_groups.h"
#include "bench_util.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/simulator.h"

namespace stal3d::bench {

void bench_sim(Report& report) {
  namespace fs = std::filesystem;
  const char* env = std::getenv("STAL3D_DOMAINS_DIR");
  const std::string dir = env ? env : "configs/domains";
  struct Preset {
    const char* name;
    bool timed;
    double typical_points;  // real dataset, full 360-degree frame
  };
  // KITTI HDL-64E ~120k, Waymo top LiDAR ~150k, nuScenes HDL-32E ~34k per sweep; no
  // reference figure for Lyft: its target is the number of firings.
  // kitti_like_urban: the same sensor with the clutter and ray drop of issue 24 (more primitives
  // per ray, scattering volumes), timed since clutter is what costs.
  // The other urban presets are timed too (issue 24: every preset at 5 frames/s or more); their
  // typical figures are the real frames' in ../shared/data/real (SUSTechPOINTS 66,781, Argoverse 2's
  // two heads 100,660 points). kitti_like_urban_roundabouts: kitti_like_urban with roundabouts.
  const Preset presets[] = {{"kitti_like", true, 120000},        {"kitti_like_urban", true, 120000},
                            {"waymo_like", true, 150000},        {"nuscenes_like", false, 34000},
                            {"lyft_like", false, 0},             {"nuscenes_like_urban", true, 34000},
                            {"sustech_like_urban", true, 66781}, {"argoverse2_like_urban", true, 100660},
                            {"kitti_like_urban_roundabouts", true, 120000}};
  for (const Preset& p : presets) {
    const sim::DomainConfig config = sim::load_domain_config(dir + "/" + p.name + ".json");
    const fs::path out = fs::temp_directory_path() / ("stal3d_bench_sim_" + std::string(p.name) + "_" +
                                                      std::to_string(::getpid()));
    fs::remove_all(out);
    sim::SimulateOptions o;
    o.frames = p.timed ? 10 : 4;
    o.out_dir = out.string();
    o.seed = 1;
    o.threads = 2;
    const sim::SimulateSummary s = sim::simulate_dataset(config, o);
    fs::remove_all(out);
    const double points = double(s.points) / std::max(1, s.written);
    std::cerr << "# sim " << p.name << ": " << s.written << " frames in " << s.seconds << " s, " << points
              << " points/frame\n";
    if (p.timed) report.add(std::string("sim_") + p.name + "_frames_per_s", s.written / s.seconds, "frames/s", 5);
    double target = p.typical_points;
    if (target == 0) {
      for (const auto& b : config.sensor.blocks) target += b.beams;
      target *= config.sensor.azimuth_steps;
    }
    report.add(std::string("sim_") + p.name + "_points_per_frame", points, "points", target);
  }
}

}  // namespace stal3d::bench
