#include "stal3d/sim/primitives.h"

#include <algorithm>

namespace stal3d::sim {
namespace {

// World -> shape frame (translate, then rotate by -yaw).
inline Vec3 to_local(const Primitive& p, Vec3 v, bool is_direction) {
  if (!is_direction) v = v - p.centre;
  const double c = p.cos_yaw, s = p.sin_yaw;
  return {c * v.x + s * v.y, -s * v.x + c * v.y, v.z};
}

inline Vec3 to_world_direction(const Primitive& p, Vec3 v) {
  const double c = p.cos_yaw, s = p.sin_yaw;
  return {c * v.x - s * v.y, s * v.x + c * v.y, v.z};
}

bool hit_box(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, double& t, Vec3& n) {
  const double oo[3] = {o.x, o.y, o.z}, dd[3] = {d.x, d.y, d.z}, hh[3] = {p.half.x, p.half.y, p.half.z};
  double enter = -1e300, exit = 1e300;
  int axis = 0;
  double sign = 1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(dd[k]) < 1e-15) {
      if (std::abs(oo[k]) > hh[k]) return false;
      continue;
    }
    const double inv = 1.0 / dd[k];
    double t0 = (-hh[k] - oo[k]) * inv, t1 = (hh[k] - oo[k]) * inv;
    double s = -1;
    if (t0 > t1) std::swap(t0, t1), s = 1;
    if (t0 > enter) enter = t0, axis = k, sign = s;
    exit = std::min(exit, t1);
    if (enter > exit) return false;
  }
  // Rays starting inside a shape see nothing of it: the sensor is never inside an object.
  if (enter <= t_min || enter >= t_max) return false;
  t = enter;
  Vec3 local{0, 0, 0};
  (axis == 0 ? local.x : axis == 1 ? local.y : local.z) = sign;
  n = local;
  return true;
}

bool hit_cylinder(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, double& t, Vec3& n) {
  const double r = p.half.x, hz = p.half.z;
  double best = t_max;
  bool found = false;
  const double a = d.x * d.x + d.y * d.y;
  if (a > 1e-15) {
    const double b = o.x * d.x + o.y * d.y, c = o.x * o.x + o.y * o.y - r * r;
    const double disc = b * b - a * c;
    if (disc >= 0) {
      const double tt = (-b - std::sqrt(disc)) / a;
      const double z = o.z + tt * d.z;
      if (tt > t_min && tt < best && std::abs(z) <= hz) {
        best = tt, found = true;
        const double x = o.x + tt * d.x, y = o.y + tt * d.y, inv = 1.0 / std::max(1e-12, std::hypot(x, y));
        n = {x * inv, y * inv, 0};
      }
    }
  }
  if (std::abs(d.z) > 1e-15) {
    for (const double cap : {-hz, hz}) {
      const double tt = (cap - o.z) / d.z;
      if (tt <= t_min || tt >= best) continue;
      const double x = o.x + tt * d.x, y = o.y + tt * d.y;
      if (x * x + y * y > r * r) continue;
      // Only the cap facing the ray can be its first hit from outside.
      if ((cap > 0) != (d.z < 0)) continue;
      best = tt, found = true;
      n = {0, 0, cap > 0 ? 1.0 : -1.0};
    }
  }
  if (found) t = best;
  return found;
}

bool hit_ellipsoid(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, double& t, Vec3& n) {
  const Vec3 s = p.half;
  const Vec3 os{o.x / s.x, o.y / s.y, o.z / s.z}, ds{d.x / s.x, d.y / s.y, d.z / s.z};
  const double a = dot(ds, ds), b = dot(os, ds), c = dot(os, os) - 1;
  const double disc = b * b - a * c;
  if (disc < 0 || c < 0) return false;
  const double tt = (-b - std::sqrt(disc)) / a;
  if (tt <= t_min || tt >= t_max) return false;
  t = tt;
  const Vec3 q = o + tt * d;
  Vec3 g{q.x / (s.x * s.x), q.y / (s.y * s.y), q.z / (s.z * s.z)};
  n = (1.0 / norm(g)) * g;
  return true;
}

// Entry and exit of the line o + t d through [-h, h] along one axis, intersected into (lo, hi).
bool clip_slab(double o, double d, double h, double& lo, double& hi) {
  if (std::abs(d) < 1e-15) return std::abs(o) <= h;
  double t0 = (-h - o) / d, t1 = (h - o) / d;
  if (t0 > t1) std::swap(t0, t1);
  lo = std::max(lo, t0), hi = std::min(hi, t1);
  return lo < hi;
}

// The two roots of a t^2 + 2 b t + c = 0 (a > 0) narrowed into (lo, hi).
bool clip_quadric(double a, double b, double c, double& lo, double& hi) {
  const double disc = b * b - a * c;
  if (disc <= 0) return false;
  const double r = std::sqrt(disc);
  lo = std::max(lo, (-b - r) / a), hi = std::min(hi, (-b + r) / a);
  return lo < hi;
}

}  // namespace

bool span(const Primitive& p, Vec3 world_o, Vec3 world_d, double& t_in, double& t_out) {
  const Vec3 o = to_local(p, world_o, false), d = to_local(p, world_d, true);
  double lo = -1e300, hi = 1e300;
  bool inside = false;
  switch (p.shape) {
    case Shape::Box:
      inside = clip_slab(o.x, d.x, p.half.x, lo, hi) && clip_slab(o.y, d.y, p.half.y, lo, hi) &&
               clip_slab(o.z, d.z, p.half.z, lo, hi);
      break;
    case Shape::Cylinder: {
      const double a = d.x * d.x + d.y * d.y, c = o.x * o.x + o.y * o.y - p.half.x * p.half.x;
      const bool side = a < 1e-15 ? c <= 0 : clip_quadric(a, o.x * d.x + o.y * d.y, c, lo, hi);
      inside = side && clip_slab(o.z, d.z, p.half.z, lo, hi);
      break;
    }
    case Shape::Ellipsoid: {
      const Vec3 s = p.half;
      const Vec3 os{o.x / s.x, o.y / s.y, o.z / s.z}, ds{d.x / s.x, d.y / s.y, d.z / s.z};
      inside = clip_quadric(dot(ds, ds), dot(os, ds), dot(os, os) - 1, lo, hi);
      break;
    }
  }
  if (!inside) return false;
  t_in = lo, t_out = hi;
  return true;
}

double Primitive::footprint_radius() const {
  switch (shape) {
    case Shape::Box:
      return std::hypot(half.x, half.y);
    case Shape::Cylinder:
      return half.x;
    case Shape::Ellipsoid:
      return std::max(half.x, half.y);
  }
  return 0;
}

Primitive make_box(Vec3 centre, Vec3 half, double yaw, float reflectivity, int owner) {
  Primitive p;
  p.shape = Shape::Box, p.centre = centre, p.half = half, p.yaw = yaw;
  p.cos_yaw = std::cos(yaw), p.sin_yaw = std::sin(yaw);
  p.reflectivity = reflectivity, p.owner = owner;
  return p;
}

Primitive make_cylinder(Vec3 centre, double radius, double half_height, float reflectivity, int owner) {
  Primitive p;
  p.shape = Shape::Cylinder, p.centre = centre, p.half = {radius, radius, half_height};
  p.reflectivity = reflectivity, p.owner = owner;
  return p;
}

Primitive make_ellipsoid(Vec3 centre, Vec3 semi, double yaw, float reflectivity, int owner) {
  Primitive p;
  p.shape = Shape::Ellipsoid, p.centre = centre, p.half = semi, p.yaw = yaw;
  p.cos_yaw = std::cos(yaw), p.sin_yaw = std::sin(yaw);
  p.reflectivity = reflectivity, p.owner = owner;
  return p;
}

bool intersect(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, double& t, Vec3& normal) {
  const Vec3 lo = to_local(p, o, false), ld = to_local(p, d, true);
  Vec3 ln;
  bool hit = false;
  switch (p.shape) {
    case Shape::Box:
      hit = hit_box(p, lo, ld, t_min, t_max, t, ln);
      break;
    case Shape::Cylinder:
      hit = hit_cylinder(p, lo, ld, t_min, t_max, t, ln);
      break;
    case Shape::Ellipsoid:
      hit = hit_ellipsoid(p, lo, ld, t_min, t_max, t, ln);
      break;
  }
  if (hit) normal = to_world_direction(p, ln);
  return hit;
}

double surface_distance(const Primitive& p, Vec3 q) {
  const Vec3 l = to_local(p, q, false);
  switch (p.shape) {
    case Shape::Box: {
      const double dx = std::abs(l.x) - p.half.x, dy = std::abs(l.y) - p.half.y,
                   dz = std::abs(l.z) - p.half.z;
      const double outside = std::sqrt(std::pow(std::max(dx, 0.0), 2) + std::pow(std::max(dy, 0.0), 2) +
                                       std::pow(std::max(dz, 0.0), 2));
      return outside > 0 ? outside : -std::max({dx, dy, dz});
    }
    case Shape::Cylinder: {
      const double dr = std::hypot(l.x, l.y) - p.half.x, dz = std::abs(l.z) - p.half.z;
      const double outside = std::hypot(std::max(dr, 0.0), std::max(dz, 0.0));
      return outside > 0 ? outside : -std::max(dr, dz);
    }
    case Shape::Ellipsoid: {
      const Vec3 s{l.x / p.half.x, l.y / p.half.y, l.z / p.half.z};
      const double k = norm(s);
      if (k < 1e-12) return std::min({p.half.x, p.half.y, p.half.z});
      // |q| (1 - 1/k) is the distance along the ray from the centre to the scaled surface point.
      return std::abs(norm(l) * (1 - 1 / k));
    }
  }
  return 0;
}

}  // namespace stal3d::sim
