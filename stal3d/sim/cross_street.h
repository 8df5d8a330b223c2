#pragma once
// An intersection: a cross street meeting the main street at right angles at x = x0, with the same
// lanes and sidewalks. The main street's sidewalks and facades stop at it, its own sidewalks and
// facades run along y, and some of the cars drive on it (heading +-90 degrees).

#include <optional>
#include <random>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/street_layout.h"

namespace stal3d::sim {

struct CrossStreet {
  double x0 = 0;         // the cross street's axis
  double road_half = 0;  // half its road width
  double walk = 0;       // its sidewalks' width
  // The x intervals the main street's sidewalks (road) and facades (road + sidewalks) leave open.
  double road_lo() const { return x0 - road_half; }
  double road_hi() const { return x0 + road_half; }
  double block_lo() const { return x0 - road_half - walk; }
  double block_hi() const { return x0 + road_half + walk; }
};

// Whether this frame has a cross street, and where (within 60 % of the scene's half-length). No
// draw when the preset's intersection_prob is 0, so such presets keep their scenes.
std::optional<CrossStreet> draw_cross_street(const SceneOptions& s, std::mt19937_64& rng);

// [lo, hi) without (cut_lo, cut_hi): the pieces that remain (0, 1 or 2).
std::vector<std::array<double, 2>> cut_interval(double lo, double hi, double cut_lo, double cut_hi);

// Takes the static shapes from index `from` on (the main street's poles, trees and street clutter)
// off the cross street's road and sidewalks, beside the main road.
void clear_cross_street(const Street& st, const CrossStreet& c, std::vector<Primitive>& prims, size_t from);

// Builds the cross street's sidewalks and facade blocks along y, beyond the main street's
// sidewalks, out to `reach` metres on both sides.
void add_cross_street(const SceneOptions& s, const Street& st, const Ground& g, const CrossStreet& c,
                      double reach, std::mt19937_64& rng, Scene& scene, Occupancy& occ);

// A car's pose on the cross street: (x, y, heading), in one of its lanes, driving on the right.
std::array<double, 3> cross_street_car_pose(const Street& st, const CrossStreet& c, double reach, std::mt19937_64& rng);

}  // namespace stal3d::sim
