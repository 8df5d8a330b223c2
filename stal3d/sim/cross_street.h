#pragma once
// An intersection: a cross street meeting the main street at x = x0, at right angles or at an
// angle, with the same lanes and sidewalks. The main street's sidewalks and facades stop at it, its
// own sidewalks and facades run along its axis, and some of the cars drive on it.

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/street_layout.h"

namespace stal3d::sim {

struct CrossStreet {
  double x0 = 0;         // where the cross street's axis crosses y = 0
  double road_half = 0;  // half its road width
  double walk = 0;       // its sidewalks' width
  // The axis direction, (cos, sin) of its angle from +x; exactly (0, 1) at right angles, so those
  // scenes stay what they were.
  double cos_a = 0, sin_a = 1;
  // Signed distance of (x, y) from the axis, positive on its +x side at right angles.
  double across(double x, double y) const { return (x - x0) * sin_a - y * cos_a; }
  // The point `along` metres up the axis (towards +y) and `lateral` metres across it.
  Vec3 at(double along, double lateral, double z = 0) const {
    return {x0 + along * cos_a + lateral * sin_a, along * sin_a - lateral * cos_a, z};
  }
  // Along the axis, where a line `lateral` metres across it meets y.
  double along_at_y(double y, double lateral) const { return (y + lateral * cos_a) / sin_a; }
  double heading() const { return std::atan2(sin_a, cos_a); }
  // The x interval over which a band of the main street (y in [y_lo, y_hi]) meets the cross
  // street's road (`half` = road_half) or its road and sidewalks (road_half + walk).
  std::array<double, 2> x_cut(double y_lo, double y_hi, double half) const {
    const double a = y_lo * cos_a, b = y_hi * cos_a;
    return {x0 + (std::min(a, b) - half) / sin_a, x0 + (std::max(a, b) + half) / sin_a};
  }
};

// Whether this frame has a cross street, where (within 60 % of the scene's half-length) and at which
// angle. No draw when the preset's intersection_prob is 0, so such presets keep their scenes, and no
// angle drawn when its range is [90, 90].
std::optional<CrossStreet> draw_cross_street(const SceneOptions& s, std::mt19937_64& rng);

// [lo, hi) without (cut_lo, cut_hi): the pieces that remain (0, 1 or 2).
std::vector<std::array<double, 2>> cut_interval(double lo, double hi, double cut_lo, double cut_hi);

// Takes the static shapes from index `from` on (the main street's poles, trees and street clutter)
// off the cross street's road and sidewalks, beside the main road.
void clear_cross_street(const Street& st, const CrossStreet& c, std::vector<Primitive>& prims, size_t from);

// Builds the cross street's sidewalks and facade blocks along its axis, beyond the main street's
// sidewalks, out to `reach` metres (in y) on both sides; the blocks' faces towards it get the
// preset's panes and doors as the main street's do.
void add_cross_street(const SceneOptions& s, const Street& st, const Ground& g, const CrossStreet& c,
                      double reach, std::mt19937_64& rng, Scene& scene, Occupancy& occ);

// A car's pose on the cross street: (x, y, heading), in one of its lanes, driving on the right.
std::array<double, 3> cross_street_car_pose(const Street& st, const CrossStreet& c, double reach, std::mt19937_64& rng);

}  // namespace stal3d::sim
