#include "stal3d/sim/ray_caster.h"

#include <algorithm>
#include <cmath>

#include "stal3d/sim/volume_scatter.h"

namespace stal3d::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kAzimuthBins = 720;

struct Culling {
  std::vector<std::vector<int>> bins;  // primitive ids per azimuth bin
  std::vector<int> everywhere;         // shapes around the sensor: tested by every ray
  std::vector<float> elev_lo, elev_hi; // radians
};

int bin_of(double azimuth) {
  int b = static_cast<int>(std::floor((azimuth + kPi) / (2 * kPi) * kAzimuthBins));
  return ((b % kAzimuthBins) + kAzimuthBins) % kAzimuthBins;
}

// Every shape kind keeps its vertical half extent in half.z.
double z_extent(const Primitive& p) { return p.half.z; }

// `margin`: how far a firing's origin may lie from the nominal sensor (a moving sweep);
// `object_margin`: how far each object moves away from its labelled place within the sweep.
Culling build_culling(const Scene& scene, double margin, const std::vector<double>& object_margin) {
  Culling c;
  c.bins.resize(kAzimuthBins);
  const auto n = scene.primitives.size();
  c.elev_lo.resize(n);
  c.elev_hi.resize(n);
  const Vec3 s = scene.sensor;
  for (size_t i = 0; i < n; ++i) {
    const Primitive& p = scene.primitives[i];
    const double m = margin + (p.owner >= 0 ? object_margin[static_cast<size_t>(p.owner)] : 0.0);
    const double dx = p.centre.x - s.x, dy = p.centre.y - s.y;
    const double dist = std::hypot(dx, dy), r = p.footprint_radius() + 1e-3 + m;
    const double zlo = p.centre.z - z_extent(p) - s.z - m, zhi = p.centre.z + z_extent(p) - s.z + m;
    if (dist <= r) {
      c.everywhere.push_back(static_cast<int>(i));
      c.elev_lo[i] = -10, c.elev_hi[i] = 10;
      continue;
    }
    const double dmin = dist - r, dmax = dist + r;
    c.elev_hi[i] = static_cast<float>(std::atan2(zhi, zhi > 0 ? dmin : dmax)) + 1e-4f;
    c.elev_lo[i] = static_cast<float>(std::atan2(zlo, zlo < 0 ? dmin : dmax)) - 1e-4f;
    const double centre = std::atan2(dy, dx), half = std::asin(std::min(1.0, r / dist));
    const int b0 = bin_of(centre - half), span = static_cast<int>(std::ceil(2 * half / (2 * kPi) * kAzimuthBins)) + 1;
    for (int k = 0; k <= std::min(span, kAzimuthBins - 1); ++k)
      c.bins[(b0 + k) % kAzimuthBins].push_back(static_cast<int>(i));
  }
  return c;
}

}  // namespace

Vec3 CastResult::direction(int beam, int step) const {
  const double e = elevation_rad[beam];
  const double a = azimuth_rad.empty() ? -kPi + 2 * kPi * (step + 0.5) / azimuth_steps
                                       : azimuth_rad[static_cast<size_t>(beam) * azimuth_steps + step];
  return {std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)};
}

double firing_time(double az, double period) { return -az / (2 * kPi) * period; }

CastResult cast_rays(const Scene& scene, const SensorOptions& sensor, const SweepMotion& motion) {
  CastResult out;
  const std::vector<double> elev_deg = sensor.elevations_deg();
  out.beams = static_cast<int>(elev_deg.size());
  out.azimuth_steps = sensor.azimuth_steps;
  for (const double e : elev_deg) out.elevation_rad.push_back(static_cast<float>(e * kPi / 180));
  out.hits.resize(static_cast<size_t>(out.beams) * out.azimuth_steps);
  const auto num_objects = scene.objects.size();
  out.expected_rays.assign(num_objects, 0);
  out.visible_rays.assign(num_objects, 0);
  std::vector<std::int64_t> last_ray(num_objects, -1);

  // The culling margin covers both the sweep's travel and the lasers' own origins.
  double max_shift = std::abs(motion.ego_speed) * sensor.sweep_period / 2;
  // A laser may sit below the frame's origin too (a second head stacked under the first).
  double farthest_origin = 0;
  for (int b = 0; b < out.beams; ++b) farthest_origin = std::max(farthest_origin, std::abs(sensor.origin_height(b)));
  max_shift += farthest_origin;
  // Travelling objects: each firing meets an object where it is at the firing's moment, so the
  // ray is tested from the origin moved back by the object's own displacement since the labels'
  // moment (the same as moving the object).
  std::vector<Vec3> velocity(num_objects, Vec3{0, 0, 0});
  std::vector<double> object_margin(num_objects, 0.0);
  bool objects_move = false;
  for (size_t i = 0; i < num_objects; ++i) {
    const SceneObject& obj = scene.objects[i];
    if (obj.speed == 0) continue;
    velocity[i] = {obj.speed * std::cos(obj.box[6]), obj.speed * std::sin(obj.box[6]), 0};
    object_margin[i] = std::abs(obj.speed) * sensor.sweep_period / 2;
    objects_move = true;
  }
  const Culling cull = build_culling(scene, max_shift, object_margin);
  const bool jitter = sensor.azimuth_jitter_deg > 0;
  if (jitter) out.azimuth_rad.resize(out.hits.size());
  const Ground& g = scene.ground;
  const double t_min = 1e-3, t_max = sensor.max_range;
  std::vector<double> grid_az(out.azimuth_steps), cos_az(out.azimuth_steps), sin_az(out.azimuth_steps);
  std::vector<int> az_bin(out.azimuth_steps);
  for (int a = 0; a < out.azimuth_steps; ++a) {
    const double az = -kPi + 2 * kPi * (a + 0.5) / out.azimuth_steps;
    grid_az[a] = az;
    cos_az[a] = std::cos(az), sin_az[a] = std::sin(az);
    az_bin[a] = bin_of(az);
  }
  for (int b = 0; b < out.beams; ++b) {
    const double e = out.elevation_rad[b], ce = std::cos(e), se = std::sin(e);
    const double laser_dz = sensor.origin_height(b);
    for (int a = 0; a < out.azimuth_steps; ++a) {
      const std::int64_t ray = static_cast<std::int64_t>(b) * out.azimuth_steps + a;
      double ca = cos_az[a], sa = sin_az[a];
      int bin = az_bin[a];
      double az = grid_az[a];
      if (jitter) {
        // Box-Muller from two hashed uniforms: the scene's streams stay as they are.
        const double u1 = hash_uniform(hash_key(motion.jitter_seed, static_cast<std::uint64_t>(ray), 1));
        const double u2 = hash_uniform(hash_key(motion.jitter_seed, static_cast<std::uint64_t>(ray), 2));
        az += sensor.azimuth_jitter_deg * kPi / 180 * std::sqrt(-2 * std::log(1 - u1)) * std::cos(2 * kPi * u2);
        // Cast along exactly the direction direction() reports (from the stored float).
        out.azimuth_rad[ray] = static_cast<float>(az);
        az = out.azimuth_rad[ray];
        ca = std::cos(az), sa = std::sin(az);
        bin = bin_of(az);
      }
      Vec3 d{ce * ca, ce * sa, se};
      // Where the head is at this firing; its point is still reported from the nominal sensor,
      // along the direction the head had in its own frame (direction()).
      Vec3 o = scene.sensor;
      o.z += laser_dz;
      if (motion.yaw_rate != 0) {
        // Turned by psi since the forward-facing moment, along an arc of speed v.
        const double t = firing_time(az, sensor.sweep_period), psi = motion.yaw_rate * t;
        const double world = az + psi;
        d = {ce * std::cos(world), ce * std::sin(world), se};
        bin = bin_of(world);
        o.x += motion.ego_speed * std::sin(psi) / motion.yaw_rate;
        o.y += motion.ego_speed * (1 - std::cos(psi)) / motion.yaw_rate;
      } else if (motion.ego_speed != 0) {
        o.x += motion.ego_speed * firing_time(az, sensor.sweep_period);
      }
      const double t_fire = objects_move ? firing_time(az, sensor.sweep_period) : 0.0;
      double best = t_max;
      RayHit hit;
      // Ground plane z = z0 + slope_x x, lowered/raised by the ripple along the ray.
      const double denom = d.z - g.slope_x * d.x;
      if (denom < -1e-9) {
        double t = (g.z0 + g.slope_x * o.x - o.z) / denom;
        if (t > t_min) {
          const Vec3 p = o + t * d;
          t -= g.ripple_at(p.x, p.y) / -denom;
          if (t > t_min && t < best) {
            best = t;
            const double nz = 1 / std::sqrt(1 + g.slope_x * g.slope_x);
            hit.owner = kHitGround;
            hit.reflectivity = g.reflectivity_at(p.x, p.y, kGroundReflectivity);
            hit.cos_incidence = static_cast<float>(std::abs(-g.slope_x * nz * d.x + nz * d.z));
          }
        }
      }
      auto test = [&](int id) {
        if (e < cull.elev_lo[id] || e > cull.elev_hi[id]) return;
        const Primitive& p = scene.primitives[id];
        double t;
        float cos_incidence;
        // Objects behind the first surface still count as "expected" for the occlusion level.
        const double limit = p.owner >= 0 ? t_max : best;
        const Vec3 from = p.owner >= 0 && objects_move ? o - t_fire * velocity[static_cast<size_t>(p.owner)] : o;
        if (p.density > 0) {
          const auto key = hash_key(scene.volume_seed, static_cast<std::uint64_t>(ray), static_cast<std::uint64_t>(id));
          if (!scatter_in_volume(p, from, d, t_min, limit, key, t, cos_incidence)) return;
        } else {
          Vec3 n;
          if (!intersect(p, from, d, t_min, limit, t, n)) return;
          cos_incidence = static_cast<float>(std::abs(dot(n, d)));
        }
        if (p.owner >= 0 && last_ray[p.owner] != ray) {
          last_ray[p.owner] = ray;
          ++out.expected_rays[p.owner];
        }
        if (t < best) {
          best = t;
          hit.owner = p.owner >= 0 ? p.owner : kHitStatic;
          hit.reflectivity = p.reflectivity;
          hit.cos_incidence = cos_incidence;
        }
      };
      for (const int id : cull.everywhere) test(id);
      for (const int id : cull.bins[bin]) test(id);
      if (hit.owner != kHitNone) {
        hit.range = static_cast<float>(best);
        if (hit.owner >= 0) ++out.visible_rays[hit.owner];
      }
      out.hits[ray] = hit;
    }
  }
  return out;
}

}  // namespace stal3d::sim
