#include "stal3d/sim/road_curve.h"

#include <cmath>
#include <vector>

#include "stal3d/sim/street_layout.h"

namespace stal3d::sim {
namespace {

constexpr double kMaxPiece = 10.0;  // m: a 10 m chord of a 150 m arc misses it by 8 cm

void set_yaw(Primitive& p, double yaw) {
  p.yaw = wrap_angle(yaw);
  p.cos_yaw = std::cos(p.yaw);
  p.sin_yaw = std::sin(p.yaw);
}

}  // namespace

std::array<double, 2> RoadCurve::point(double x, double y) const {
  const double t = turn(x);
  return {(radius - y) * std::sin(t), radius - (radius - y) * std::cos(t)};
}

std::optional<RoadCurve> draw_road_curve(const SceneOptions& s, std::mt19937_64& rng) {
  if (s.curve_prob <= 0) return std::nullopt;
  const double u = uniform(rng, 0, 1), r = uniform(rng, s.curve_radius[0], s.curve_radius[1]);
  const int side = random_side(rng);
  if (u >= s.curve_prob) return std::nullopt;
  return RoadCurve{side * r};
}

void bend_scene(const RoadCurve& curve, Scene& scene) {
  std::vector<Primitive> bent;
  bent.reserve(scene.primitives.size());
  // Objects first: each part moves with its object's box (turned about the box centre).
  std::vector<std::array<double, 3>> moves(scene.objects.size());  // new x, y, turn
  for (size_t k = 0; k < scene.objects.size(); ++k) {
    auto& box = scene.objects[k].box;
    const auto xy = curve.point(box[0], box[1]);
    moves[k] = {xy[0], xy[1], curve.turn(box[0])};
  }
  for (const Primitive& p : scene.primitives) {
    if (p.owner >= 0) {
      const auto& box = scene.objects[static_cast<size_t>(p.owner)].box;
      const auto& [nx, ny, t] = moves[static_cast<size_t>(p.owner)];
      const double dx = p.centre.x - box[0], dy = p.centre.y - box[1];
      Primitive q = p;
      q.centre.x = nx + std::cos(t) * dx - std::sin(t) * dy;
      q.centre.y = ny + std::sin(t) * dx + std::cos(t) * dy;
      set_yaw(q, p.yaw + t);
      bent.push_back(q);
      continue;
    }
    // A long box along the street (sidewalks, facades, hedges) follows the arc in pieces.
    const int pieces = p.shape == Shape::Box && p.yaw == 0 ? static_cast<int>(std::ceil(2 * p.half.x / kMaxPiece)) : 1;
    for (int i = 0; i < pieces; ++i) {
      Primitive q = p;
      if (pieces > 1) {
        q.half.x = p.half.x / pieces;
        q.centre.x = p.centre.x - p.half.x + (2 * i + 1) * q.half.x;
      }
      const auto xy = curve.point(q.centre.x, q.centre.y);
      const double t = curve.turn(q.centre.x);
      q.centre.x = xy[0], q.centre.y = xy[1];
      set_yaw(q, p.yaw + t);
      bent.push_back(q);
    }
  }
  for (size_t k = 0; k < scene.objects.size(); ++k) {
    auto& box = scene.objects[k].box;
    box[0] = moves[k][0], box[1] = moves[k][1];
    box[6] = wrap_angle(box[6] + moves[k][2]);
  }
  scene.primitives = std::move(bent);
}

}  // namespace stal3d::sim
