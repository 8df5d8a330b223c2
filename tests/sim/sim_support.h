#pragma once
// Shared helpers of the simulator tests: the presets of configs/domains and a per-test temp dir.

#include <filesystem>
#include <string>
#include <unistd.h>

#include "stal3d/sim/domain_config.h"

namespace stal3d::test {

inline sim::DomainConfig preset(const std::string& name) {
  return sim::load_domain_config(std::string(STAL3D_SOURCE_DIR) + "/configs/domains/" + name + ".json");
}

// A fresh, empty folder under the temp dir, unique per process and tag.
inline std::string fresh_dir(const std::string& tag) {
  namespace fs = std::filesystem;
  const fs::path p = fs::temp_directory_path() / ("stal3d_sim_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

}  // namespace stal3d::test
