#pragma once
// A street that bends: the scene builders place everything on a straight street (x along the
// road, y to its left), and a curved frame lays that street onto an arc of radius R through the
// sensor, tangent to +x there (curving left for R > 0, right for R < 0). Static shapes follow the
// arc piece by piece (long boxes are cut into pieces of at most 10 m first); an object moves
// rigidly with its label box, so its parts stay inside it.

#include <array>
#include <optional>
#include <random>

#include "stal3d/sim/domain_config.h"
#include "stal3d/sim/scene.h"

namespace stal3d::sim {

struct RoadCurve {
  double radius = 0;  // signed: > 0 curves left
  // Where the straight street's (x, y) lies on the arc, and how much its direction turns there.
  std::array<double, 2> point(double x, double y) const;
  double turn(double x) const { return x / radius; }
};

// Whether this frame's street bends, and how much; no draw when the preset's curve_prob is 0.
std::optional<RoadCurve> draw_road_curve(const SceneOptions& s, std::mt19937_64& rng);

void bend_scene(const RoadCurve& curve, Scene& scene);

}  // namespace stal3d::sim
