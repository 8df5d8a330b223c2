#pragma once
// One frame's street: a gently sloped, rippled ground plane, a road with lanes, raised sidewalks
// behind kerbs, building facades with gaps, poles and trees, the preset's street clutter and
// ground materials (street_clutter.h), and the labelled objects (Car, Pedestrian, Cyclist) placed
// on road and sidewalks without overlapping each other or the clutter.

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/primitives.h"

namespace stal3d::sim {

struct Ground {
  double z0 = 0;        // height at x = y = 0 in the point frame
  double slope_x = 0;   // dz/dx along the road
  double ripple = 0;    // amplitude of the height ripple (m)
  double phase_x = 0, phase_y = 0;
  // Surface materials: patches of `patch` m whose reflectivity is drawn (hashed from `seed`) in
  // [reflectivity_lo, reflectivity_hi]; patch 0 = one asphalt everywhere.
  double patch = 0;
  float reflectivity_lo = 0, reflectivity_hi = 0;
  std::uint64_t seed = 0;
  double height(double x, double y) const;  // plane only, without the ripple
  double ripple_at(double x, double y) const;
  float reflectivity_at(double x, double y, float asphalt) const;
};

struct SceneObject {
  std::string cls;
  std::array<double, 7> box{};  // x, y, z centre, dx, dy, dz, heading (LiDAR frame)
  CarShape shape = CarShape::kClassic;  // a car's body type
  int open_door = 0;                     // a car's open front door: +1 left, -1 right, 0 none
  double speed = 0;                      // m/s along the heading (box[6]) during the sweep
};

struct Scene {
  Ground ground;
  Vec3 sensor;                       // ray origin
  std::vector<Primitive> primitives; // static clutter and object parts (owner = object index)
  std::vector<SceneObject> objects;
  std::uint64_t volume_seed = 0;     // the scattering volumes' draws (volume_scatter.h)
  // The axis of the cross street (on the straight street, before a bend), when the scene has one:
  // where it crosses y = 0, and its direction (radians from +x; pi / 2 = at right angles).
  double cross_street_x = std::nan("");
  double cross_street_angle = std::nan("");
  double curve_radius = 0;  // the street's bend (road_curve.h); 0 = straight
  // The roundabout (roundabout.h), when the scene has one, on the straight street: its centre, its
  // island's radius and the ring road's outer radius.
  double roundabout_x = std::nan(""), roundabout_y = std::nan("");
  double roundabout_island = std::nan(""), roundabout_outer = std::nan("");
};

// A scene with the ground only (flat when `flat`), for sensor tests.
Scene empty_scene(const DomainConfig& config, bool flat);

// Draws a full scene from `rng` (same rng state -> same scene).
Scene generate_scene(const DomainConfig& config, std::mt19937_64& rng);

// A size (l, w, h) for the class drawn from N(mean, std) per dimension, clipped to 2.5 std (which
// keeps the mean) and to at least 20 % of the mean.
std::array<double, 3> sample_size(const ClassOptions& c, std::mt19937_64& rng);

}  // namespace stal3d::sim
