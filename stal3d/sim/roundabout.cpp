#include "stal3d/sim/roundabout.h"

#include <algorithm>
#include <cmath>

#include "stal3d/sim/cross_street.h"
#include "stal3d/sim/street_clutter.h"

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Sidewalk pieces round the ring are at most this long, so their chords stay within 4 cm of the
// circle on the smallest ring (island 2 m + one 2 m lane).
constexpr double kPieceLength = 3.0;
// The cap of an ellipsoid whose centre lies h below the ground plane is h high and covers 0.866 of
// the ellipsoid's footprint (the verges' mound, street_clutter.cpp).
constexpr double kCapFootprint = 0.8660254037844386;

}  // namespace

std::optional<Roundabout> draw_roundabout(const SceneOptions& s, const Street& st, std::mt19937_64& rng) {
  if (s.roundabout_prob <= 0) return std::nullopt;
  const double u = uniform(rng, 0, 1);
  const double island = uniform(rng, s.roundabout_island_radius[0], s.roundabout_island_radius[1]);
  const double where = uniform(rng, 0, 1);
  const int side = random_side(rng);
  if (u >= s.roundabout_prob) return std::nullopt;
  Roundabout r{0, (st.road_right + st.road_left) / 2, island, st.road_left - st.road_right, st.walk_width};
  // The ego's own 2.3 m half-length plus a car's length before the ring's sidewalk.
  const double lo = r.clear() + 8, hi = std::max(lo, 0.6 * s.extent);
  r.x = side * (lo + where * (hi - lo));
  return r;
}

void clear_roundabout(const Roundabout& r, std::vector<Primitive>& prims, size_t from) {
  const double R = r.clear();
  std::vector<Primitive> kept(prims.begin(), prims.begin() + static_cast<std::ptrdiff_t>(from));
  for (size_t i = from; i < prims.size(); ++i) {
    const Primitive& p = prims[i];
    if (p.owner >= 0) {
      kept.push_back(p);
      continue;
    }
    if (p.shape == Shape::Box && p.yaw == 0) {
      // The disc meets the box's band [y - half.y, y + half.y] over a chord along x.
      const double d = std::max(0.0, std::abs(p.centre.y - r.y) - p.half.y);
      if (d >= R) {
        kept.push_back(p);
        continue;
      }
      const double chord = std::sqrt(R * R - d * d);
      for (const auto& [lo, hi] : cut_interval(p.centre.x - p.half.x, p.centre.x + p.half.x, r.x - chord, r.x + chord)) {
        Primitive piece = p;
        piece.centre.x = (lo + hi) / 2;
        piece.half.x = (hi - lo) / 2;
        kept.push_back(piece);
      }
      continue;
    }
    if (std::hypot(p.centre.x - r.x, p.centre.y - r.y) - p.footprint_radius() >= R) kept.push_back(p);
  }
  prims = std::move(kept);
}

void add_roundabout(const SceneOptions& s, const Street& st, const Ground& g, const Roundabout& r,
                    std::mt19937_64& rng, Scene& scene) {
  auto& prims = scene.primitives;
  const double ground = g.height(r.x, r.y), top = ground + s.kerb_height;
  // The island: a kerbed disc 0.2 m deep in the ground, its top at kerb height.
  prims.push_back(make_cylinder({r.x, r.y, (top + ground - 0.2) / 2}, r.island, (top - ground + 0.2) / 2, 0.25f, -1));
  // Most islands are planted: a grass mound over 60-85 % of the island, 0.3-1.2 m high.
  const double mound = uniform(rng, 0, 1), h = uniform(rng, 0.3, 1.2), cover = uniform(rng, 0.6, 0.85);
  if (mound < 0.7) {
    const double a = cover * r.island / kCapFootprint;
    prims.push_back(make_ellipsoid({r.x, r.y, top - h}, {a, a, 2 * h}, 0, kFoliageReflectivity, -1));
  }
  // Sometimes a tree in the middle.
  if (uniform(rng, 0, 1) < 0.5) add_tree(s.clutter, r.x, r.y, top + (mound < 0.7 ? h : 0) - 0.05, rng, prims);
  // The sidewalk round the ring, piece by piece along the circle, open where the main street's road
  // meets the ring.
  const double mid = r.outer() + r.walk / 2, road_half = (st.road_left - st.road_right) / 2;
  const int pieces = static_cast<int>(std::ceil(2 * kPi * mid / kPieceLength));
  const double step = 2 * kPi / pieces, len = 2 * mid * std::sin(step / 2);
  for (int k = 0; k < pieces; ++k) {
    const double theta = (k + 0.5) * step, c = std::cos(theta), sn = std::sin(theta);
    if (std::abs(mid * sn) - len / 2 * std::abs(c) - r.walk / 2 * std::abs(sn) < road_half) continue;
    const double x = r.x + mid * c, y = r.y + mid * sn;
    const double piece_top = g.height(x, y) + s.kerb_height;
    // Its length along the ring's tangent (local x), its width across.
    prims.push_back(make_box({x, y, piece_top - 0.25}, {len / 2, r.walk / 2, 0.25}, theta + kPi / 2, 0.25f, -1));
  }
}

std::array<double, 3> roundabout_car_pose(const Roundabout& r, std::mt19937_64& rng) {
  const double lo = r.island + 1.2, hi = std::max(lo, r.outer() - 1.2);
  const double radius = uniform(rng, lo, hi), theta = uniform(rng, -kPi, kPi);
  // Counter-clockwise: the tangent a quarter turn ahead of the radius.
  return {r.x + radius * std::cos(theta), r.y + radius * std::sin(theta), theta + kPi / 2 + normal(rng, 0, 0.04)};
}

}  // namespace stal3d::sim
