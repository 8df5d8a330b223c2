// `stal3d simulate`: a labelled KITTI-layout dataset from a LiDAR domain preset, and
// `stal3d dataset-stats`: the statistics that compare such datasets with each other and with real
// KITTI frames, and `stal3d beam-dropout` / `intensity-map`: a preset's per-beam dropout and its
// intensity transfer curve fitted from two such statistics.

#include <c10/util/Exception.h>
#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>

#include "stal3d/cli/commands.h"
#include "stal3d/cli/lidar_frame_options.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/sim/beam_stats.h"
#include "stal3d/sim/dataset_stats.h"
#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/simulator.h"

namespace stal3d::cli {
namespace {

struct SimulateCliOptions {
  std::string domain;
  sim::SimulateOptions run;
};

void run_simulate(const SimulateCliOptions& o) {
  const sim::DomainConfig config = sim::load_domain_config(o.domain);
  const sim::SimulateSummary s = sim::simulate_dataset(config, o.run);
  std::string rain = o.run.rain_random ? "random 0-100 mm/h" : fmt::format("{:g} mm/h", o.run.rain_rate);
  if (o.run.fog_visibility > 0) rain += fmt::format(", fog visibility {:g} m", o.run.fog_visibility);
  if (s.replaced)
    std::cout << fmt::format("{}: the preset's settings changed since its frames were simulated; they were deleted\n",
                             o.run.out_dir);
  std::cout << fmt::format("simulated {} frames of {} into {} ({} already complete), rain {}, {:.1f} s, "
                           "{:.0f} points/frame\n",
                           s.written, config.name, o.run.out_dir, s.skipped, rain, s.seconds,
                           s.written ? double(s.points) / s.written : 0.0);
}

struct StatsCliOptions : LidarFrameCliOptions {
  std::string root, json, name;
  std::vector<std::string> rings;
  int ring_column = -1;
  bool rings_from_order = false;
  std::string beams_of;  // a domain preset whose beams the frames come from
};

sim::BeamSource beam_source(const StatsCliOptions& o) {
  TORCH_CHECK(int(o.ring_column >= 0) + int(!o.rings.empty()) + int(o.rings_from_order) + int(!o.beams_of.empty()) <= 1,
              "dataset-stats: one of --ring-column, --ring-files, --rings-from-order and --beams-of, not more");
  sim::BeamSource b;
  b.ring_column = o.ring_column;
  b.ring_files = !o.rings.empty();
  b.rings_from_order = o.rings_from_order;
  if (!o.beams_of.empty()) {
    const sim::DomainConfig d = sim::load_domain_config(o.beams_of);
    b.elevations_deg = d.sensor.elevations_deg();
    if (!d.sensor.beam_origin_height.empty())
      for (size_t k = 0; k < b.elevations_deg.size(); ++k) b.origin_heights.push_back(d.sensor.origin_height(static_cast<int>(k)));
    b.sensor_z = d.sensor.ground_z + d.sensor.mount_height;
  }
  return b;
}

void run_dataset_stats(const StatsCliOptions& o) {
  sim::DatasetStats s;
  if (o.root.empty()) {
    TORCH_CHECK(!o.points.empty(), "dataset-stats: give a KITTI root, or frames with --points and --lidar-labels");
    const sim::LidarFrameLayout layout = lidar_frame_layout(o, "dataset-stats");
    std::vector<sim::LidarFrameFiles> frames;
    TORCH_CHECK(o.rings.empty() || o.rings.size() == o.points.size(), "dataset-stats: ", o.points.size(),
                " --points but ", o.rings.size(), " --ring-files (one ring file per point file)");
    for (size_t k = 0; k < o.points.size(); ++k)
      frames.push_back({o.points[k], o.labels[k], o.rings.empty() ? std::string() : o.rings[k]});
    s = sim::compute_frame_stats(o.name.empty() ? o.points.front() : o.name, frames, layout, beam_source(o));
  } else {
    TORCH_CHECK(o.points.empty() && o.labels.empty() && o.rings.empty(),
                "dataset-stats: a KITTI root or --points frames, not both");
    s = sim::compute_dataset_stats(o.root, beam_source(o));
    TORCH_CHECK(s.frames > 0, "dataset-stats: no complete frame (velodyne + label_2 + calib) under '", o.root, "'");
  }
  std::cout << sim::format_dataset_stats(s);
  if (!o.json.empty()) write_file_atomic(o.json, sim::dataset_stats_json(s).dump(2) + "\n");
}

// The two `dataset-stats --json` files a calibration compares, and where its fit goes.
struct CalibrationFiles {
  std::string real, sim, json;
};

struct BeamDropoutCliOptions : CalibrationFiles {
  double max_elevation_deg = -3;
  bool pair_by_cone = false;
};

// One `dataset-stats --json` file, read for `command`.
nlohmann::json read_stats_json(const std::string& path, const char* command) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), command, ": cannot open '", path, "' (a `stal3d dataset-stats --json` file)");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    TORCH_CHECK(false, command, ": ", path, " is not JSON: ", e.what());
  }
  return {};
}

sim::BeamStats read_beam_stats(const std::string& path) {
  const nlohmann::json j = read_stats_json(path, "beam-dropout");
  TORCH_CHECK(j.is_object() && j.contains("beams"), "beam-dropout: ", path, " has no \"beams\" (run dataset-stats ",
              "with --ring-column, --rings-from-order or --beams-of)");
  return sim::beam_stats_from_json(j.at("beams"), path);
}

void run_beam_dropout(const BeamDropoutCliOptions& o) {
  const sim::BeamDropoutFit f =
      sim::fit_beam_dropout(read_beam_stats(o.real), read_beam_stats(o.sim), o.max_elevation_deg, o.pair_by_cone);
  std::cout << fmt::format("beam dropout of {} against {} (beams at or below {:g} deg measured):\n", o.sim, o.real,
                           o.max_elevation_deg)
            << sim::format_beam_dropout(f) << "sensor.beam_dropout: " << sim::beam_dropout_json(f)["beam_dropout"].dump()
            << "\n";
  // Where both sides counted returns by azimuth sector, the same loss placed by sector.
  if (!f.sector_curves.empty())
    std::cout << "sensor.beam_dropout_sectors: " << sim::beam_dropout_json(f)["beam_dropout_sectors"].dump() << "\n";
  if (!o.json.empty()) write_file_atomic(o.json, sim::beam_dropout_json(f).dump(1) + "\n");
}

// The front view's fine intensity histogram of a `dataset-stats --json` file.
std::vector<double> read_fine_intensity(const std::string& path) {
  const nlohmann::json j = read_stats_json(path, "intensity-map");
  try {
    return j.at("realism").at("intensity_share_fine").get<std::vector<double>>();
  } catch (const nlohmann::json::exception& e) {
    TORCH_CHECK(false, "intensity-map: ", path, ": expected realism.intensity_share_fine (dataset-stats --json of ",
                "this version): ", e.what());
  }
  return {};
}

void run_intensity_map(const CalibrationFiles& o) {
  const sim::PiecewiseLinear map = sim::fit_intensity_map(read_fine_intensity(o.real), read_fine_intensity(o.sim));
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& p : map.points) curve.push_back({std::round(p[0] * 1000) / 1000, std::round(p[1] * 1000) / 1000});
  std::cout << fmt::format("intensity map of {} onto {} (quantile matching of the front view's intensities):\n",
                           o.sim, o.real)
            << "sensor.intensity_map: " << curve.dump() << "\n";
  if (!o.json.empty()) write_file_atomic(o.json, nlohmann::json{{"intensity_map", curve}}.dump(1) + "\n");
}

// The calibration commands' two statistics files (with what each must hold) and --json.
void add_calibration_files(CLI::App* sub, CalibrationFiles& f, const std::string& real_holds,
                           const std::string& sim_holds) {
  sub->add_option("real", f.real, "dataset-stats --json of the real frames" + real_holds)->required();
  sub->add_option("sim", f.sim, "dataset-stats --json of the preset's simulated frames" + sim_holds)->required();
  sub->add_option("--json", f.json, "also write the fit as JSON");
}

}  // namespace

void register_simulate(CLI::App& app, Action* action) {
  auto o = std::make_shared<SimulateCliOptions>();
  o->run.progress = true;
  o->run.threads = 0;
  CLI::App* sub = app.add_subcommand("simulate", "simulate a labelled LiDAR dataset (KITTI layout) of a domain");
  sub->add_option("--domain", o->domain, "domain preset, e.g. configs/domains/kitti_like.json")->required();
  sub->add_option("--frames", o->run.frames, "number of frames")->check(CLI::NonNegativeNumber)->capture_default_str();
  sub->add_option("--out", o->run.out_dir, "output folder (KITTI object root)")->required();
  sub->add_option("--seed", o->run.seed, "random seed")->capture_default_str();
  auto* rate = sub->add_option("--rain-rate", o->run.rain_rate, "rain rate in mm/h for every frame")
                   ->check(CLI::Range(0.0, 100.0));
  auto* random = sub->add_flag("--rain-random", o->run.rain_random, "rain rate drawn per frame from 0-100 mm/h");
  rate->excludes(random);
  sub->add_option("--fog-visibility", o->run.fog_visibility, "fog with this visibility in m (0 = none)")
      ->check(CLI::Range(0.0, 100000.0));
  sub->add_option("--threads", o->run.threads, "worker threads over frames (0 = all cores)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub->add_flag("--no-progress", [o](int64_t) { o->run.progress = false; }, "no progress line on stderr");
  sub->add_flag("--replace-changed", o->run.replace_changed,
                "a folder simulated from other settings of the same preset (same seed and weather): delete its "
                "frames and simulate anew instead of refusing");
  sub->callback([o, action] { *action = [o] { run_simulate(*o); }; });
}

void register_dataset_stats(CLI::App& app, Action* action) {
  auto o = std::make_shared<StatsCliOptions>();
  CLI::App* sub = app.add_subcommand("dataset-stats", "statistics of a KITTI-layout dataset (simulated or real)");
  sub->add_option("root", o->root, "KITTI object root (holds training/) or its training/ folder");
  sub->add_option("--json", o->json, "also write the statistics as JSON");
  // Frames of other layouts (nuScenes, Argoverse 2, SUSTechPOINTS samples).
  add_lidar_frame_options(sub, *o, "instead of a KITTI root: float32 point files, N x --features");
  sub->add_option("--name", o->name, "name of these frames in the output");
  // Per-beam statistics (returns per firing, measured elevations).
  sub->add_option("--ring-column", o->ring_column, "with --points: the column (0-based) holding each point's ring id")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--ring-files", o->rings,
                  "one per --points: each point's ring id as one uint8, in the points' order (Argoverse 2)");
  sub->add_flag("--rings-from-order", o->rings_from_order,
               "rings recovered from the point order: files stored ring by ring, one revolution each (real KITTI)");
  sub->add_option("--beams-of", o->beams_of, "the domain preset whose sensor took the frames: beams by elevation");
  sub->callback([o, action] { *action = [o] { run_dataset_stats(*o); }; });
}

void register_intensity_map(CLI::App& app, Action* action) {
  auto o = std::make_shared<CalibrationFiles>();
  CLI::App* sub = app.add_subcommand(
      "intensity-map", "fit a preset's sensor.intensity_map: real vs simulated intensity histograms (dataset-stats JSON)");
  add_calibration_files(sub, *o, "", " (simulated without a map)");
  sub->callback([o, action] { *action = [o] { run_intensity_map(*o); }; });
}

void register_beam_dropout(CLI::App& app, Action* action) {
  auto o = std::make_shared<BeamDropoutCliOptions>();
  CLI::App* sub = app.add_subcommand(
      "beam-dropout", "calibrate a preset's sensor.beam_dropout: real vs simulated returns per beam (dataset-stats JSON)");
  add_calibration_files(sub, *o, " (with beams)", " (with beams)");
  sub->add_option("--max-elevation-deg", o->max_elevation_deg,
                  "only beams at or below this elevation are measured (higher ones miss into the sky)")
      ->capture_default_str();
  sub->add_flag("--pair-by-cone", o->pair_by_cone,
                "pair real and simulated beams by their cone fits (own elevation, origin height), not by elevation "
                "rank: for heads stacked at heights far apart (Argoverse 2)");
  sub->callback([o, action] { *action = [o] { run_beam_dropout(*o); }; });
}

}  // namespace stal3d::cli
