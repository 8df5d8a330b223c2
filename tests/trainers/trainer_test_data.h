#pragma once
// Tiny simulated source / target datasets for the Trainer tests, written once per test process
// into a temporary folder, and the experiment overrides that point the lite configs at them.

#include <filesystem>
#include <string>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/simulator.h"

namespace stal3d::test {

inline std::string source_path(const std::string& relative) { return std::string(STAL3D_SOURCE_DIR) + "/" + relative; }

struct TinyDomains {
  std::string root, source, target;
};

inline const TinyDomains& tiny_domains() {
  static const TinyDomains d = [] {
    TinyDomains t;
    t.root = (std::filesystem::temp_directory_path() / ("stal3d_trainer_data_" + std::to_string(::getpid()))).string();
    t.source = t.root + "/waymo_like";
    t.target = t.root + "/kitti_like";
    for (const auto& [domain, dir, seed] : {std::tuple<std::string, std::string, int>{"waymo_like", t.source, 11},
                                           {"kitti_like", t.target, 12}}) {
      sim::SimulateOptions o;
      o.frames = 12;
      o.out_dir = dir;
      o.seed = static_cast<std::uint64_t>(seed);
      o.threads = 1;
      sim::simulate_dataset(sim::load_domain_config(source_path("configs/domains/" + domain + ".json")), o);
    }
    return t;
  }();
  return d;
}

// Overrides that make an experiment of configs/experiments/ run on the tiny data in seconds.
inline std::vector<std::string> tiny_overrides() {
  const TinyDomains& d = tiny_domains();
  return {"model=" + source_path("configs/models/second_iou_lite.json"),
          "source.dataset=" + source_path("configs/datasets/waymo_like.json"),
          "target.dataset=" + source_path("configs/datasets/kitti_like.json"),
          "source.set.root=" + d.source,
          "target.set.root=" + d.target,
          "source.max_train_frames=4",
          "target.max_train_frames=4",
          "target.max_val_frames=4",
          "log_every=1000"};
}

}  // namespace stal3d::test
