#include "stal3d/sim/cross_street.h"

#include <algorithm>
#include <cmath>

#include "stal3d/sim/street_clutter.h"

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// How far a static shape reaches across the cross street from its centre: a box along the main
// street's axes by its half length at right angles, anything else by its footprint.
double x_reach(const Primitive& p, const CrossStreet& c) {
  return p.shape == Shape::Box && p.yaw == 0 && c.cos_a == 0 ? p.half.x : p.footprint_radius();
}

}  // namespace

std::optional<CrossStreet> draw_cross_street(const SceneOptions& s, std::mt19937_64& rng) {
  if (s.intersection_prob <= 0) return std::nullopt;
  const double u = uniform(rng, 0, 1), x0 = uniform(rng, -0.6 * s.extent, 0.6 * s.extent);
  if (u >= s.intersection_prob) return std::nullopt;
  CrossStreet c{x0, s.lanes * s.lane_width / 2, s.sidewalk_width};
  const auto& range = s.intersection_angle_deg;
  if (range[0] != 90 || range[1] != 90) {
    const double angle = uniform(rng, range[0], range[1]) * kPi / 180;
    c.cos_a = std::cos(angle);
    c.sin_a = std::sin(angle);
  }
  return c;
}

std::vector<std::array<double, 2>> cut_interval(double lo, double hi, double cut_lo, double cut_hi) {
  if (cut_hi <= lo || cut_lo >= hi) return {{lo, hi}};
  std::vector<std::array<double, 2>> out;
  if (cut_lo > lo) out.push_back({lo, cut_lo});
  if (cut_hi < hi) out.push_back({cut_hi, hi});
  return out;
}

void clear_cross_street(const Street& st, const CrossStreet& c, std::vector<Primitive>& prims, size_t from) {
  prims.erase(std::remove_if(prims.begin() + static_cast<std::ptrdiff_t>(from), prims.end(),
                             [&](const Primitive& p) {
                               const bool beside = p.centre.y < st.road_right || p.centre.y > st.road_left;
                               return p.owner < 0 && beside &&
                                      std::abs(c.across(p.centre.x, p.centre.y)) - x_reach(p, c) <
                                          c.road_half + c.walk;
                             }),
              prims.end());
}

void add_cross_street(const SceneOptions& s, const Street& st, const Ground& g, const CrossStreet& c,
                      double reach, std::mt19937_64& rng, Scene& scene, Occupancy& occ) {
  auto& prims = scene.primitives;
  // The cross street's boxes have their length along its axis (their local y).
  const double yaw = c.heading() - kPi / 2;
  for (const int side : {-1, 1}) {
    // From the main street's sidewalk edge outwards.
    const double y_in = side < 0 ? st.road_right - st.walk_width : st.road_left + st.walk_width;
    const double y_out = side * reach;
    if ((y_out - y_in) * side <= 0) continue;
    for (const double sx : {-1.0, 1.0}) {
      // Along the axis from where this line leaves the main street's sidewalk to where it reaches y_out.
      const double walk_line = sx * (c.road_half + c.walk / 2);
      const double a_in = c.along_at_y(y_in, walk_line), a_out = c.along_at_y(y_out, walk_line);
      for (double a = a_in; (a_out - a) * side > 0; a += side * 10) {
        const double len = std::min(10.0, std::abs(a_out - a));
        Vec3 centre = c.at(a + side * len / 2, walk_line);
        centre.z = g.height(centre.x, centre.y) + s.kerb_height - 0.25;
        prims.push_back(make_box(centre, {c.walk / 2, len / 2, 0.25}, yaw, 0.25f, -1));
      }
      // Facade blocks along the axis behind the cross street's sidewalk, with gaps as on the main street.
      const double setback = s.building_setback + uniform(rng, 0, 3), depth = 8;
      const double block_line = sx * (c.road_half + c.walk + setback + depth / 2);
      const double b_in = c.along_at_y(y_in, block_line), b_out = c.along_at_y(y_out, block_line);
      for (double a = b_in; (b_out - a) * side > 0;) {
        const FacadeBlock block = draw_facade_block(s, rng);
        const double len = std::min(block.length, std::abs(b_out - a));
        if (block.built) {
          Vec3 centre = c.at(a + side * len / 2, block_line);
          const double bottom = g.height(centre.x, centre.y) - 1.0, h = block.height;
          centre.z = bottom + h / 2;
          prims.push_back(make_box(centre, {depth / 2, len / 2, h / 2}, yaw, block.reflectivity, -1));
          occ.add({centre.x, centre.y, centre.z, depth, len, h, yaw});
          // Its panes and doors on the face towards the cross street, bay by bay up the axis.
          const double face_line = sx * (c.road_half + c.walk + setback);
          const Vec3 start = c.at(std::min(a, a + side * len), face_line);
          const FacadeFace face{start.x, start.y, c.cos_a, c.sin_a, -sx * c.sin_a, sx * c.cos_a, len, bottom, h};
          add_facade_windows(s.clutter.window_fraction, s.clutter.door_fraction, face, rng, prims);
        }
        a += side * (len + uniform(rng, 0, 4));
      }
    }
  }
}

std::array<double, 3> cross_street_car_pose(const Street& st, const CrossStreet& c, double reach, std::mt19937_64& rng) {
  const int lanes = std::max(1, st.lanes);
  const int lane = std::uniform_int_distribution<int>(0, lanes - 1)(rng);
  const double lateral = -c.road_half + (lane + 0.5) * st.lane_width + normal(rng, 0, 0.25);
  // Beyond the main street's road (a car in the crossing itself would stand on the main road).
  const double lo = st.road_left + 1.5, y_far = std::max(lo + 1.0, reach - 3);
  const double y = uniform(rng, 0, 1) < 0.5 ? uniform(rng, lo, y_far) : -uniform(rng, -st.road_right + 1.5, y_far);
  const Vec3 p = c.at(c.along_at_y(y, lateral), lateral);
  // Keep to the right: up the axis on its +x side (at right angles: heading +y with the road's +x
  // half on its right), down it on the other.
  const double heading = (lateral > 0 ? c.heading() : c.heading() - kPi) + normal(rng, 0, 0.04);
  return {p.x, p.y, heading};
}

}  // namespace stal3d::sim
