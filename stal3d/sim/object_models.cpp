#include "stal3d/sim/object_models.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>

namespace stal3d::sim {
namespace {

// Places parts given in the object's own frame (x forward, y left, z up from the box bottom).
struct Frame {
  const std::array<double, 7>& box;
  double c, s;
  Vec3 world(double x, double y, double z_from_bottom) const {
    return {box[0] + c * x - s * y, box[1] + s * x + c * y, box[2] - box[5] / 2 + z_from_bottom};
  }
};

float uniform(std::mt19937_64& rng, double lo, double hi) {
  return static_cast<float>(std::uniform_real_distribution<double>(lo, hi)(rng));
}

void car(const Frame& f, int id, std::mt19937_64& rng, std::vector<Primitive>& out) {
  const double l = f.box[3], w = f.box[4], h = f.box[5], yaw = f.box[6];
  const float paint = uniform(rng, 0.15, 0.9), glass = 0.08f, tyre = 0.05f;
  const double wheel_r = std::min(0.36, 0.23 * h), wheel_w = std::min(0.12, 0.08 * w);
  for (const double sx : {-1.0, 1.0})
    for (const double sy : {-1.0, 1.0})
      out.push_back(make_ellipsoid(f.world(sx * 0.31 * l, sy * (w / 2 - wheel_w), wheel_r),
                                   {wheel_r, wheel_w, wheel_r}, yaw, tyre, id));
  // Body between 15 % and 55 % of the height; its ends are half-ellipsoids (bumpers, bonnet).
  const double end = 0.09 * l, body_lo = 0.15 * h, body_hi = 0.55 * h;
  const double body_zc = (body_lo + body_hi) / 2, body_hh = (body_hi - body_lo) / 2;
  out.push_back(make_box(f.world(0, 0, body_zc), {l / 2 - end, w / 2, body_hh}, yaw, paint, id));
  for (const double sx : {-1.0, 1.0})
    out.push_back(make_ellipsoid(f.world(sx * (l / 2 - end), 0, body_zc), {end, w / 2, body_hh},
                                 yaw, paint, id));
  // Cabin: narrower, set back, glass-dark; its top is the box top.
  const double cabin_hh = (h - body_hi) / 2;
  out.push_back(make_box(f.world(-0.06 * l, 0, body_hi + cabin_hh), {0.25 * l, 0.42 * w, cabin_hh},
                         yaw, glass, id));
}

void pedestrian(const Frame& f, int id, std::mt19937_64& rng, std::vector<Primitive>& out) {
  const double l = f.box[3], w = f.box[4], h = f.box[5], yaw = f.box[6];
  const float cloth = uniform(rng, 0.1, 0.6), skin = 0.3f;
  const double leg_r = std::min(0.09, 0.18 * std::min(l, w)), leg_hh = 0.225 * h;
  const double stride = uniform(rng, 0.0, 0.15) * l;
  out.push_back(make_cylinder(f.world(stride, 0.22 * w, leg_hh), leg_r, leg_hh, cloth, id));
  out.push_back(make_cylinder(f.world(-stride, -0.22 * w, leg_hh), leg_r, leg_hh, cloth, id));
  const double torso_zc = 0.63 * h, torso_sz = 0.18 * h;
  out.push_back(make_ellipsoid(f.world(0, 0, torso_zc), {0.22 * l, 0.36 * w, torso_sz}, yaw, cloth, id));
  const double arm_r = std::min(0.045, 0.08 * w);
  for (const double sy : {-1.0, 1.0})
    out.push_back(make_cylinder(f.world(0, sy * (w / 2 - arm_r), 0.6 * h), arm_r, 0.15 * h, cloth, id));
  const double head = 0.065 * h;
  out.push_back(make_ellipsoid(f.world(0, 0, h - head), {std::min(head, 0.3 * l), std::min(head, 0.3 * w), head},
                               yaw, skin, id));
}

void cyclist(const Frame& f, int id, std::mt19937_64& rng, std::vector<Primitive>& out) {
  const double l = f.box[3], w = f.box[4], h = f.box[5], yaw = f.box[6];
  const float cloth = uniform(rng, 0.1, 0.6), metal = 0.5f, tyre = 0.05f, skin = 0.3f;
  const double wheel_r = std::min(0.34, 0.2 * l), wheel_w = std::min(0.03, 0.1 * w);
  for (const double sx : {-1.0, 1.0})
    out.push_back(make_ellipsoid(f.world(sx * (l / 2 - wheel_r), 0, wheel_r), {wheel_r, wheel_w, wheel_r},
                                 yaw, tyre, id));
  out.push_back(make_box(f.world(0, 0, 1.6 * wheel_r), {l / 2 - wheel_r, wheel_w, 0.05}, yaw, metal, id));
  // Rider: legs down to the pedals, torso leaning forward, head on top.
  const double leg_r = std::min(0.07, 0.15 * w), leg_lo = 0.25 * h, leg_hi = 0.55 * h;
  for (const double sy : {-1.0, 1.0})
    out.push_back(make_cylinder(f.world(0, sy * 0.2 * w, (leg_lo + leg_hi) / 2), leg_r, (leg_hi - leg_lo) / 2,
                                cloth, id));
  const double torso_sz = 0.15 * h;
  out.push_back(make_ellipsoid(f.world(0.05 * l, 0, 0.55 * h + torso_sz), {0.12 * l, 0.35 * w, torso_sz},
                               yaw, cloth, id));
  const double head = 0.06 * h;
  out.push_back(make_ellipsoid(f.world(0.1 * l, 0, h - head), {head, std::min(head, 0.3 * w), head}, yaw,
                               skin, id));
}

}  // namespace

void append_object_parts(const std::string& cls, const std::array<double, 7>& box, int owner,
                         std::mt19937_64& rng, std::vector<Primitive>& out) {
  const Frame f{box, std::cos(box[6]), std::sin(box[6])};
  if (cls == "Car") return car(f, owner, rng, out);
  if (cls == "Pedestrian") return pedestrian(f, owner, rng, out);
  if (cls == "Cyclist") return cyclist(f, owner, rng, out);
  TORCH_CHECK(false, "append_object_parts: unknown class '", cls, "' (expected Car, Pedestrian or Cyclist)");
}

}  // namespace stal3d::sim
