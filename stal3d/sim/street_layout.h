#pragma once
// What the scene builders share: the lateral layout of the street (y left of the sensor), the
// footprints already taken, and the random draws they make.

#include <array>
#include <mutex>
#include <random>
#include <vector>

#include "stal3d/sim/domain_config.h"

namespace stal3d::sim {

struct Street {
  double road_right = 0, road_left = 0;  // road edges (kerb lines)
  double walk_width = 0;
  double lane_width = 0;
  int lanes = 0;
  // The y of a point `offset` metres behind the kerb line of a side (-1 right, +1 left).
  double behind_kerb(int side, double offset) const {
    return side < 0 ? road_right - offset : road_left + offset;
  }
};
Street street_of(const SceneOptions& s);

// Footprints already taken; a candidate is rejected when its BEV overlap with any is non-zero.
class Occupancy {
 public:
  void add(const std::array<double, 7>& b) { boxes_.insert(boxes_.end(), b.begin(), b.end()); }
  bool free(std::array<double, 7> b, double margin) const;
  // Forgets every footprint that reaches into the disc of radius r round (x, y): the shapes that
  // reserved them were taken out of it (a roundabout).
  void clear_disc(double x, double y, double r);

 private:
  std::vector<double> boxes_;
};

// One block of a street's facade row: 8-30 m long, left open with the preset's gap chance, else
// as high as the preset's building_height range allows, with its paint; the caller draws the gap to
// the next block after the block's windows.
struct FacadeBlock {
  double length = 0;
  bool built = false;
  double height = 0;
  float reflectivity = 0;
};
FacadeBlock draw_facade_block(const SceneOptions& s, std::mt19937_64& rng);

inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}
inline double normal(std::mt19937_64& rng, double mean, double std) {
  return std::normal_distribution<double>(mean, std)(rng);
}
// No draw at all for a zero mean, so a preset that leaves a kind of clutter out keeps its stream.
// libstdc++'s Poisson sampler calls std::lgamma, which writes libm's global `signgam`: frames
// simulated on several threads raced on it (found by ThreadSanitizer). One lock keeps the draws,
// and so every frame, as they were.
inline int poisson(std::mt19937_64& rng, double mean) {
  if (mean <= 0) return 0;
  static std::mutex lgamma_lock;
  const std::lock_guard<std::mutex> hold(lgamma_lock);
  return std::poisson_distribution<int>(mean)(rng);
}
inline int random_side(std::mt19937_64& rng) { return uniform(rng, 0, 1) < 0.5 ? -1 : 1; }

}  // namespace stal3d::sim
