#include "stal3d/sim/cross_street.h"

#include <algorithm>
#include <cmath>

#include "stal3d/sim/street_clutter.h"

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// How far a static shape reaches along x from its centre.
double x_reach(const Primitive& p) {
  return p.shape == Shape::Box && p.yaw == 0 ? p.half.x : p.footprint_radius();
}

}  // namespace

std::optional<CrossStreet> draw_cross_street(const SceneOptions& s, std::mt19937_64& rng) {
  if (s.intersection_prob <= 0) return std::nullopt;
  const double u = uniform(rng, 0, 1), x0 = uniform(rng, -0.6 * s.extent, 0.6 * s.extent);
  if (u >= s.intersection_prob) return std::nullopt;
  return CrossStreet{x0, s.lanes * s.lane_width / 2, s.sidewalk_width};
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
                               return p.owner < 0 && beside && p.centre.x + x_reach(p) > c.block_lo() &&
                                      p.centre.x - x_reach(p) < c.block_hi();
                             }),
              prims.end());
}

void add_cross_street(const SceneOptions& s, const Street& st, const Ground& g, const CrossStreet& c,
                      double reach, std::mt19937_64& rng, Scene& scene, Occupancy& occ) {
  auto& prims = scene.primitives;
  for (const int side : {-1, 1}) {
    // From the main street's sidewalk edge outwards.
    const double y_in = side < 0 ? st.road_right - st.walk_width : st.road_left + st.walk_width;
    const double y_out = side * reach;
    if ((y_out - y_in) * side <= 0) continue;
    for (const double sx : {-1.0, 1.0}) {
      const double xc = c.x0 + sx * (c.road_half + c.walk / 2);
      for (double y = y_in; (y_out - y) * side > 0; y += side * 10) {
        const double len = std::min(10.0, std::abs(y_out - y)), yc = y + side * len / 2;
        const double top = g.height(xc, yc) + s.kerb_height;
        prims.push_back(make_box({xc, yc, top - 0.25}, {c.walk / 2, len / 2, 0.25}, 0, 0.25f, -1));
      }
      // Facade blocks along y behind the cross street's sidewalk, with gaps as on the main street.
      const double setback = s.building_setback + uniform(rng, 0, 3), depth = 8;
      const double face = c.x0 + sx * (c.road_half + c.walk + setback), xb = face + sx * depth / 2;
      // (No window panes: the facade windows are laid out along x.)
      for (double y = y_in; (y_out - y) * side > 0;) {
        const FacadeBlock block = draw_facade_block(s, rng);
        const double len = std::min(block.length, std::abs(y_out - y)), yc = y + side * len / 2;
        if (block.built) {
          const double bottom = g.height(xb, yc) - 1.0, h = block.height;
          prims.push_back(make_box({xb, yc, bottom + h / 2}, {depth / 2, len / 2, h / 2}, 0, block.reflectivity, -1));
          occ.add({xb, yc, bottom + h / 2, depth, len, h, 0});
        }
        y += side * (len + uniform(rng, 0, 4));
      }
    }
  }
}

std::array<double, 3> cross_street_car_pose(const Street& st, const CrossStreet& c, double reach, std::mt19937_64& rng) {
  const int lanes = std::max(1, st.lanes);
  const int lane = std::uniform_int_distribution<int>(0, lanes - 1)(rng);
  const double x = c.x0 - c.road_half + (lane + 0.5) * st.lane_width + normal(rng, 0, 0.25);
  // Beyond the main street's road (a car in the crossing itself would stand on the main road).
  const double lo = st.road_left + 1.5, y_far = std::max(lo + 1.0, reach - 3);
  const double y = uniform(rng, 0, 1) < 0.5 ? uniform(rng, lo, y_far) : -uniform(rng, -st.road_right + 1.5, y_far);
  // Keep to the right: heading +y (90 degrees) has the road's +x half on its right.
  const double heading = (x > c.x0 ? 0.5 : -0.5) * kPi + normal(rng, 0, 0.04);
  return {x, y, heading};
}

}  // namespace stal3d::sim
