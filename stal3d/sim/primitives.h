#pragma once
// Analytic shapes the ray caster intersects: yawed boxes, vertical cylinders and yawed ellipsoids.
// A handful of these per object (car body + cabin, pedestrian legs/torso/head, ...) is enough
// for LiDAR-like self-occlusion without meshes or a BVH. A shape with a density is not a surface
// but a scattering volume (foliage: hedges, bushes, tree crowns), see volume_scatter.h.

#include <cmath>
#include <cstdint>

namespace stal3d::sim {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm(Vec3 a) { return std::sqrt(dot(a, a)); }

// An angle in [-pi, pi): the headings of boxes and shapes.
inline double wrap_angle(double a) {
  constexpr double kPi = 3.14159265358979323846;
  return a - 2 * kPi * std::floor((a + kPi) / (2 * kPi));
}

enum class Shape : std::uint8_t { Box, Cylinder, Ellipsoid };

struct Primitive {
  Shape shape = Shape::Box;
  Vec3 centre;
  // Box: half extents; ellipsoid: semi-axes; cylinder (axis = z): (radius, radius, half height).
  Vec3 half;
  double yaw = 0;  // about z, counter-clockwise from +x
  double cos_yaw = 1, sin_yaw = 0;  // cached: the caster tests millions of rays per frame
  float reflectivity = 0.3f;
  // Extinction coefficient (1/m) of a scattering volume; 0 = a solid surface.
  float density = 0.0f;
  int owner = -1;  // object index, or -1 for the static scene

  // The xy radius of a circle around `centre` that holds the whole shape.
  double footprint_radius() const;
};

Primitive make_box(Vec3 centre, Vec3 half, double yaw, float reflectivity, int owner);
Primitive make_cylinder(Vec3 centre, double radius, double half_height, float reflectivity, int owner);
Primitive make_ellipsoid(Vec3 centre, Vec3 semi, double yaw, float reflectivity, int owner);

// Nearest intersection with t in (t_min, t_max) of the ray o + t d (d unit length). On a hit, `t`
// and the unit surface normal `normal` (pointing out of the shape) are set.
bool intersect(const Primitive& p, Vec3 o, Vec3 d, double t_min, double t_max, double& t,
               Vec3& normal);

// The interval (t_in, t_out) where the line o + t d (d unit length) is inside the shape; false when
// it misses it. t_in may be negative (the origin inside or the shape behind it).
bool span(const Primitive& p, Vec3 o, Vec3 d, double& t_in, double& t_out);

// Unsigned distance from `q` to the surface of the shape (exact for boxes and cylinders, a first
// order estimate for ellipsoids that is exact on the surface).
double surface_distance(const Primitive& p, Vec3 q);

}  // namespace stal3d::sim
