#pragma once
// A roundabout on the main street, ahead of or behind the sensor: a raised central island (grass,
// a planted mound, sometimes a tree), a ring road as wide as the street's lanes around it, and a
// raised sidewalk round the ring, open where the main street comes in and goes out. The main
// street's sidewalks, facades and furniture stop at the ring's sidewalk; some cars drive round the
// ring, counter-clockwise (right-hand traffic).

#include <array>
#include <optional>
#include <random>
#include <vector>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/street_layout.h"

namespace stal3d::sim {

struct Roundabout {
  double x = 0, y = 0;  // the centre: on the main road's centre line
  double island = 0;    // the central island's radius
  double ring = 0;      // the ring road's width
  double walk = 0;      // the width of the sidewalk round the ring
  double outer() const { return island + ring; }
  // The radius within which nothing of the main street stands: the ring's sidewalk included.
  double clear() const { return outer() + walk; }
};

// Whether this frame has a roundabout (drawn only when the preset's roundabout_prob is > 0, so the
// other presets keep their scenes), its island and where (far enough that the ego stands before
// its sidewalk, within 60 % of the scene's half-length when the extent allows).
std::optional<Roundabout> draw_roundabout(const SceneOptions& s, const Street& st, std::mt19937_64& rng);

// Takes the static shapes from index `from` on out of the roundabout's disc (radius clear()):
// boxes along the street's axes (sidewalks, facade blocks) are cut back to its edge along x, every
// other shape that reaches into it is removed.
void clear_roundabout(const Roundabout& r, std::vector<Primitive>& prims, size_t from);

// Adds the island, its planting and the ring's sidewalk. Nothing is reserved (the footprints of
// the shapes cleared out of the disc are forgotten, Occupancy::clear_disc): the scene keeps
// every object but the ring's cars out of the disc (a square reserved round the island would keep
// the ring's cars off its diagonals).
void add_roundabout(const SceneOptions& s, const Street& st, const Ground& g, const Roundabout& r,
                    std::mt19937_64& rng, Scene& scene);

// A car's pose on the ring road, (x, y, heading): centred at least 1.2 m from its edges, heading
// along the ring counter-clockwise.
std::array<double, 3> roundabout_car_pose(const Roundabout& r, std::mt19937_64& rng);

}  // namespace stal3d::sim
