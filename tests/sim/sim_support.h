#pragma once
// Shared helpers of the simulator tests: the presets of configs/domains, a per-test temp dir and the
// first static surface along a ray.

#include <filesystem>
#include <string>
#include <unistd.h>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/primitives.h"
#include "stal3d/sim/scene.h"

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

// The first static surface (owner < 0) along a ray and its distance, or nullptr.
inline const sim::Primitive* first_static_hit(const sim::Scene& scene, sim::Vec3 o, sim::Vec3 d, double t_max,
                                              double& dist) {
  const sim::Primitive* first = nullptr;
  dist = t_max;
  for (const auto& p : scene.primitives) {
    if (p.owner >= 0) continue;
    double t;
    sim::Vec3 n;
    if (sim::intersect(p, o, d, 1e-6, dist, t, n)) dist = t, first = &p;
  }
  return first;
}

// The distance to the first static surface along a ray, or -1.
inline double first_static(const sim::Scene& scene, sim::Vec3 o, sim::Vec3 d, double t_max) {
  double dist;
  return first_static_hit(scene, o, d, t_max, dist) ? dist : -1;
}

}  // namespace stal3d::test
