#include "stal3d/sim/street_clutter.h"

#include <algorithm>
#include <cmath>

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Dark plastic and glass return little, sign sheeting is retro-reflective.
constexpr float kFoliage = kFoliageReflectivity, kMetal = 0.5f, kPlastic = 0.2f, kSignPlate = 0.95f,
                kGlass = 0.03f;

struct Spot {
  double x, y, z;  // z: top of the sidewalk there
  int side;
};

// A place on a sidewalk, `lo`..`hi` of its width behind the kerb.
Spot sidewalk_spot(const Street& st, const Ground& g, double kerb, double extent, double lo, double hi,
                   std::mt19937_64& rng) {
  Spot s;
  s.side = random_side(rng);
  s.x = uniform(rng, -extent, extent);
  s.y = st.behind_kerb(s.side, uniform(rng, lo, hi) * st.walk_width);
  s.z = g.height(s.x, s.y) + kerb;
  return s;
}

void hedges(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
            Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const double len = uniform(rng, 3, 15), depth = uniform(rng, 0.6, 1.4), h = uniform(rng, 0.8, 2.0);
    const int side = random_side(rng);
    const double x = uniform(rng, -s.extent, s.extent);
    const double y = st.behind_kerb(side, st.walk_width - depth / 2);
    const double bottom = g.height(x, y) + s.kerb_height;
    Primitive p = make_box({x, y, bottom + h / 2}, {len / 2, depth / 2, h / 2}, 0, kFoliage, -1);
    p.density = foliage_density(s.clutter, rng);
    scene.primitives.push_back(p);
    occ.add({x, y, bottom + h / 2, len, depth, h, 0});
  }
}

void bushes(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
            Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const Spot at = sidewalk_spot(st, g, s.kerb_height, s.extent, 0.55, 0.9, rng);
    const double a = uniform(rng, 0.4, 1.2), b = uniform(rng, 0.4, 1.2), c = uniform(rng, 0.3, 0.9);
    Primitive p = make_ellipsoid({at.x, at.y, at.z + 0.8 * c}, {a, b, c}, uniform(rng, -kPi, kPi), kFoliage, -1);
    p.density = foliage_density(s.clutter, rng);
    scene.primitives.push_back(p);
    const double r = std::max(a, b);
    occ.add({at.x, at.y, at.z + c, 2 * r, 2 * r, 2 * c, 0});
  }
}

// Posts every ~2 m and a top and a middle rail, along the back of the sidewalk.
void railings(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
              Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const double len = uniform(rng, 4, 20), h = uniform(rng, 0.9, 1.5);
    const int side = random_side(rng);
    const double x0 = uniform(rng, -s.extent, s.extent), y = st.behind_kerb(side, st.walk_width - 0.15);
    const double bottom = g.height(x0, y) + s.kerb_height;
    const int posts = std::max(2, static_cast<int>(std::round(len / 2)) + 1);
    for (int k = 0; k < posts; ++k) {
      const double x = x0 - len / 2 + len * k / (posts - 1);
      scene.primitives.push_back(make_box({x, y, bottom + h / 2}, {0.03, 0.03, h / 2}, 0, kMetal, -1));
    }
    for (const double z : {0.45 * h, 0.95 * h})
      scene.primitives.push_back(make_box({x0, y, bottom + z}, {len / 2, 0.02, 0.025}, 0, kMetal, -1));
    occ.add({x0, y, bottom + h / 2, len, 0.1, h, 0});
  }
}

void bins(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
          Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const Spot at = sidewalk_spot(st, g, s.kerb_height, s.extent, 0.1, 0.3, rng);
    const double h = uniform(rng, 0.8, 1.2);
    if (uniform(rng, 0, 1) < 0.5) {
      scene.primitives.push_back(make_cylinder({at.x, at.y, at.z + h / 2}, 0.3, h / 2, kPlastic, -1));
    } else {
      scene.primitives.push_back(
          make_box({at.x, at.y, at.z + h / 2}, {0.35, 0.3, h / 2}, uniform(rng, -kPi, kPi), kPlastic, -1));
    }
    occ.add({at.x, at.y, at.z + h / 2, 0.8, 0.8, h, 0});
  }
}

void signs(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
           Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const Spot at = sidewalk_spot(st, g, s.kerb_height, s.extent, 0.05, 0.15, rng);
    const double h = uniform(rng, 2.0, 2.8), plate = uniform(rng, 0.3, 0.45);
    scene.primitives.push_back(make_cylinder({at.x, at.y, at.z + h / 2}, 0.035, h / 2, kMetal, -1));
    // The plate faces along the road, towards the traffic.
    scene.primitives.push_back(make_box({at.x, at.y, at.z + h + plate}, {0.015, plate, plate}, 0, kSignPlate, -1));
    occ.add({at.x, at.y, at.z + h / 2, 0.3, 2 * plate, h, 0});
  }
}

// A point of a parked two-wheeler at `at` with heading (c, s): u metres along it, z above the
// sidewalk's top.
struct AlongHeading {
  Spot at;
  double c, s;
  Vec3 operator()(double u, double z) const { return {at.x + u * c, at.y + u * s, at.z + z}; }
};

// A place on the sidewalk at least `margin` metres from its kerb and from its back, so that a
// vehicle reaching that far from its centre stands wholly on it.
Spot two_wheeler_spot(const Street& st, const Ground& g, const SceneOptions& s, double margin, std::mt19937_64& rng) {
  const double lo = std::min(margin, st.walk_width / 2), hi = std::max(lo, st.walk_width - margin);
  return sidewalk_spot(st, g, s.kerb_height, s.extent, lo / st.walk_width, hi / st.walk_width, rng);
}

// Two wheels, a frame and a saddle, standing along the kerb or against a wall, or across the
// sidewalk (then its wheels reach 0.85 m either way from its centre).
void parked_bicycles(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng,
                     Scene& scene, Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const bool across = uniform(rng, 0, 1) >= 0.5;
    const double yaw = (across ? 0.5 * kPi : 0.0) + normal(rng, 0, 0.1);
    const Spot at = two_wheeler_spot(st, g, s, across ? 1.0 : 0.4, rng);
    const double r = 0.33;
    const AlongHeading at_along{at, std::cos(yaw), std::sin(yaw)};
    for (const double u : {-0.52, 0.52})
      scene.primitives.push_back(make_ellipsoid(at_along(u, r), {r, 0.02, r}, yaw, kMetal, -1));
    scene.primitives.push_back(make_box(at_along(0, 0.62), {0.45, 0.02, 0.03}, yaw, kMetal, -1));
    scene.primitives.push_back(make_box(at_along(-0.25, 0.9), {0.12, 0.06, 0.03}, yaw, kPlastic, -1));
    scene.primitives.push_back(make_box(at_along(0.45, 0.95), {0.03, 0.25, 0.02}, yaw, kMetal, -1));
    occ.add({at.x, at.y, at.z + 0.5, 1.8, 0.6, 1.0, yaw});
  }
}

// A motor scooter (moped): two small wheels, the body and leg shield, a seat and the handlebar,
// 1.7-1.9 m long. Parked on the sidewalk along the kerb or across it, as bicycles are.
void parked_mopeds(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene,
                   Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const bool across = uniform(rng, 0, 1) < 0.5;
    const double yaw = (across ? 0.5 * kPi : 0.0) + normal(rng, 0, 0.1);
    const double len = uniform(rng, 1.7, 1.9), r = 0.23, paint = uniform(rng, 0.1, 0.6);
    const Spot at = two_wheeler_spot(st, g, s, across ? len / 2 + 0.15 : 0.5, rng);
    const AlongHeading at_along{at, std::cos(yaw), std::sin(yaw)};
    const double axle = len / 2 - r;
    for (const double u : {-axle, axle})
      scene.primitives.push_back(make_ellipsoid(at_along(u, r), {r, 0.06, r}, yaw, kPlastic, -1));
    scene.primitives.push_back(make_box(at_along(-0.15, 0.48), {0.5, 0.18, 0.22}, yaw, static_cast<float>(paint), -1));
    scene.primitives.push_back(make_box(at_along(-0.3, 0.8), {0.32, 0.14, 0.06}, yaw, kPlastic, -1));
    scene.primitives.push_back(make_box(at_along(axle - 0.12, 0.7), {0.05, 0.22, 0.3}, yaw, static_cast<float>(paint), -1));
    scene.primitives.push_back(make_box(at_along(axle - 0.15, 1.05), {0.03, 0.33, 0.03}, yaw, kMetal, -1));
    occ.add({at.x, at.y, at.z + 0.55, len + 0.1, 0.8, 1.1, yaw});
  }
}

// A stand-up kick scooter: a low deck on two small wheels and a 1.1 m stem with its handlebar.
void parked_kick_scooters(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng,
                          Scene& scene, Occupancy& occ, int count) {
  for (int i = 0; i < count; ++i) {
    const Spot at = two_wheeler_spot(st, g, s, 0.7, rng);
    const double yaw = uniform(rng, -kPi, kPi), r = 0.1;
    const AlongHeading at_along{at, std::cos(yaw), std::sin(yaw)};
    for (const double u : {-0.48, 0.48})
      scene.primitives.push_back(make_ellipsoid(at_along(u, r), {r, 0.03, r}, yaw, kPlastic, -1));
    scene.primitives.push_back(make_box(at_along(0, 0.14), {0.42, 0.08, 0.03}, yaw, kMetal, -1));
    scene.primitives.push_back(make_box(at_along(0.46, 0.68), {0.02, 0.02, 0.52}, yaw, kMetal, -1));
    scene.primitives.push_back(make_box(at_along(0.46, 1.2), {0.02, 0.24, 0.015}, yaw, kMetal, -1));
    occ.add({at.x, at.y, at.z + 0.6, 1.3, 0.6, 1.2, yaw});
  }
}

}  // namespace

float foliage_density(const ClutterOptions& c, std::mt19937_64& rng) {
  return static_cast<float>(uniform(rng, c.foliage_density[0], c.foliage_density[1]));
}

void add_facade_windows(double window_fraction, double door_fraction, const FacadeFace& face, std::mt19937_64& rng,
                        std::vector<Primitive>& out) {
  if (window_fraction <= 0 && door_fraction <= 0) return;
  constexpr double kBay = 2.4, kFloor = 3.0;
  const int bays = static_cast<int>(face.length / kBay);
  // The first bay's centre on the face, then bay by bay. Summed in this order so that a face along
  // x gives the coordinates the main street has always had, to the last bit.
  const double first_x = face.x0 + face.ux * ((face.length - bays * kBay) / 2) + face.ux * (kBay / 2);
  const double first_y = face.y0 + face.uy * ((face.length - bays * kBay) / 2) + face.uy * (kBay / 2);
  // Just in front of the face (1 cm gap), so the pane is what a ray meets.
  const double off_x = face.nx * 0.03, off_y = face.ny * 0.03;
  const double yaw = std::atan2(face.uy, face.ux);
  const double ground = face.bottom + 1.0;
  int floor = 0;
  for (double z = ground + 1.2; z + 0.75 < std::min(face.bottom + face.height, face.bottom + 10.0);
       z += kFloor, ++floor) {
    for (int b = 0; b < bays; ++b) {
      const Vec3 at{first_x + face.ux * (b * kBay) + off_x, first_y + face.uy * (b * kBay) + off_y, 0};
      if (floor == 0 && door_fraction > 0 && uniform(rng, 0, 1) < door_fraction) {
        const double w = uniform(rng, 0.9, 1.3), h = uniform(rng, 2.0, 2.4);
        const auto paint = static_cast<float>(uniform(rng, kGlass, 0.3));
        out.push_back(make_box({at.x, at.y, ground + h / 2}, {w / 2, 0.02, h / 2}, yaw, paint, -1));
        continue;
      }
      if (window_fraction <= 0 || uniform(rng, 0, 1) >= window_fraction) continue;
      out.push_back(make_box({at.x, at.y, z}, {0.6, 0.02, 0.75}, yaw, kGlass, -1));
    }
  }
}

namespace {

// Grass verges and embankments: the cap of a buried ellipsoid, 0.3-1.5 m high, 4-16 m long and
// 2-7 m wide at the ground, rising from just behind the sidewalk. Terrain, not furniture: nothing
// is kept off it, and a facade may stand in it.
void verges(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng, Scene& scene, int count) {
  // The cap of an ellipsoid whose centre lies `c - h` below the ground is h high and its footprint
  // is sqrt(1 - ((c - h) / c)^2) of the ellipsoid's: with c = 2 h, 0.866.
  constexpr double kFootprint = 0.8660254037844386;
  for (int i = 0; i < count; ++i) {
    const double h = uniform(rng, 0.3, 1.5), len = uniform(rng, 4, 16), width = uniform(rng, 2, 7);
    const double a = len / 2 / kFootprint, b = width / 2 / kFootprint, c = 2 * h;
    const int side = random_side(rng);
    const double x = uniform(rng, -s.extent, s.extent);
    const double y = st.behind_kerb(side, st.walk_width + width / 2 + 0.05);
    const double ground = g.height(x, y);
    scene.primitives.push_back(make_ellipsoid({x, y, ground + h - c}, {a, b, c}, 0, kFoliage, -1));
  }
}

}  // namespace

Tree add_tree(const ClutterOptions& c, double x, double y, double bottom, std::mt19937_64& rng,
              std::vector<Primitive>& out) {
  const double r = uniform(rng, 0.1, 0.25), trunk = uniform(rng, 1.8, 3.0);
  out.push_back(make_cylinder({x, y, bottom + trunk / 2}, r, trunk / 2, 0.2f, -1));
  const double sxy = uniform(rng, 1.0, 2.5), sz = uniform(rng, 1.0, 2.0);
  Primitive crown = make_ellipsoid({x, y, bottom + trunk + 0.7 * sz}, {sxy, sxy, sz}, uniform(rng, -kPi, kPi),
                                   0.15f, -1);
  if (c.volumetric_crowns) {
    crown.reflectivity = kFoliageReflectivity;
    crown.density = foliage_density(c, rng);
  }
  out.push_back(crown);
  return {r, trunk};
}

void add_street_clutter(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng,
                        Scene& scene, Occupancy& occ) {
  const ClutterOptions& c = s.clutter;
  const double per = 2 * s.extent / 100;  // hundreds of metres of street in the scene
  hedges(s, st, g, rng, scene, occ, poisson(rng, c.hedges_per_100m * per));
  bushes(s, st, g, rng, scene, occ, poisson(rng, c.bushes_per_100m * per));
  railings(s, st, g, rng, scene, occ, poisson(rng, c.fences_per_100m * per));
  bins(s, st, g, rng, scene, occ, poisson(rng, c.bins_per_100m * per));
  signs(s, st, g, rng, scene, occ, poisson(rng, c.signs_per_100m * per));
  parked_bicycles(s, st, g, rng, scene, occ, poisson(rng, c.parked_bicycles_per_100m * per));
  parked_mopeds(s, st, g, rng, scene, occ, poisson(rng, c.parked_mopeds_per_100m * per));
  parked_kick_scooters(s, st, g, rng, scene, occ, poisson(rng, c.parked_kick_scooters_per_100m * per));
  verges(s, st, g, rng, scene, poisson(rng, c.verges_per_100m * per));
}

}  // namespace stal3d::sim
