#pragma once
// The clutter real streets have and that detectors mistake for objects (ClutterOptions):
// vegetation as scattering volumes (hedges, bushes), railings, bins, signs, parked bicycles,
// mopeds and kick scooters, and dark glass panes and doors on facades. Everything is static scene (owner -1) and unlabelled.

#include <random>
#include <vector>

#include "stal3d/sim/scene.h"
#include "stal3d/sim/street_layout.h"

namespace stal3d::sim {

// Leaves as the HDL-64E reports them: KITTI's vegetation returns have a median intensity near 0.3
// (results/sim_realism.md), which sqrt(reflectivity) gives at 0.1-0.2; 0.15 puts them there.
constexpr float kFoliageReflectivity = 0.15f;

// Adds the preset's street furniture and vegetation on both sides of the street, each footprint
// reserved in `occ` so labelled objects are not placed into it. Draws nothing for a kind whose
// count is 0.
void add_street_clutter(const SceneOptions& s, const Street& st, const Ground& g, std::mt19937_64& rng,
                        Scene& scene, Occupancy& occ);

// The road-facing side of one facade block, as a segment on the ground plan: it runs `length`
// metres from (x0, y0) along the unit vector (ux, uy), and (nx, ny) is its unit normal, pointing
// out of the building towards the street. `bottom` is the block's foot (1 m below the ground) and
// `height` its height. The main street's faces run along x; a cross street's along its axis.
struct FacadeFace {
  double x0 = 0, y0 = 0, ux = 1, uy = 0, nx = 0, ny = 1;
  double length = 0, bottom = 0, height = 0;
  // A main-street face at y = face_y, from x0 on: `side` -1 for the street's right side (the face
  // looks towards +y), +1 for its left.
  static FacadeFace along_x(double x0, double length, double face_y, int side, double bottom, double height) {
    return {x0, face_y, 1, 0, 0, static_cast<double>(-side), length, bottom, height};
  }
};

// Glass panes and doors for one facade face: bays of 2.4 m on the floors below 10 m. A
// ground-floor bay holds a door with probability door_fraction (0.9-1.3 m wide, 2.0-2.4 m high,
// standing on the ground, wood / metal / glass); every other bay is glazed with probability
// window_fraction. No draw for a fraction of 0, so presets without doors keep their scenes.
void add_facade_windows(double window_fraction, double door_fraction, const FacadeFace& face, std::mt19937_64& rng,
                        std::vector<Primitive>& out);

// A street tree standing at (x, y) on `bottom`: a trunk of 0.1-0.25 m radius and 1.8-3.0 m, and a
// crown (a scattering volume when the preset's crowns are volumetric). Returns the trunk's size,
// which the caller reserves.
struct Tree {
  double radius = 0, trunk = 0;
};
Tree add_tree(const ClutterOptions& c, double x, double y, double bottom, std::mt19937_64& rng,
              std::vector<Primitive>& out);

// A foliage extinction coefficient drawn from the preset's range.
float foliage_density(const ClutterOptions& c, std::mt19937_64& rng);

}  // namespace stal3d::sim
