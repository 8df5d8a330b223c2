#include "stal3d/sim/sensor_model.h"

#include <algorithm>
#include <cmath>

#include "stal3d/sim/weather.h"

namespace stal3d::sim {

PointCloud returns_from_hits(const CastResult& cast, Vec3 o, const SensorOptions& sensor,
                             const RainOptions& rain, const FogOptions& fog, const Weather& weather,
                             std::mt19937_64& rng) {
  const double rain_rate = weather.rain_rate;
  PointCloud pc;
  pc.xyzi.reserve(cast.hits.size() * 4);
  pc.owner.reserve(cast.hits.size());
  const double alpha = rain_extinction(rain, rain_rate) + fog_extinction(weather.fog_visibility);
  const double p_droplet =
      1 - (1 - droplet_probability(rain, rain_rate)) * (1 - fog_droplet_probability(fog, weather.fog_visibility));
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Vec3 laser = o;  // the beam's own origin (SensorOptions::origin_height)
  auto emit = [&](const Vec3& d, double r, double intensity, std::int32_t owner) {
    const Vec3 p = laser + r * d;
    intensity = std::clamp(intensity, 0.0, 1.0);
    if (!sensor.intensity_map.empty()) intensity = sensor.intensity_map.at(intensity);
    pc.xyzi.insert(pc.xyzi.end(), {static_cast<float>(p.x), static_cast<float>(p.y),
                                   static_cast<float>(p.z), static_cast<float>(intensity)});
    pc.owner.push_back(owner);
  };
  for (int b = 0; b < cast.beams; ++b) {
    laser = o;
    laser.z += sensor.origin_height(b);
    for (int a = 0; a < cast.azimuth_steps; ++a) {
      const RayHit& h = cast.hits[static_cast<size_t>(b) * cast.azimuth_steps + a];
      // Fixed number of draws per firing (see the header).
      const double u_drop = uni(rng), u_droplet = uni(rng), u_droplet_range = uni(rng);
      const double n_range = gauss(rng), n_intensity = gauss(rng);
      if (u_drop < sensor.dropout) continue;
      const Vec3 d = cast.direction(b, a);
      if (u_droplet < p_droplet) {
        const double r = droplet_range(rain, u_droplet_range);
        if (r >= sensor.min_range && (h.owner == kHitNone || r < h.range)) {
          emit(d, r, 0.02 + 0.05 * u_droplet_range, kHitDroplet);
          continue;
        }
      }
      if (h.owner == kHitNone) continue;
      const double r = h.range;
      // The extra ray drop (surface, range, beam) reuses the dropout draw (uniform again above the
      // dropout), so presets without it keep their random stream.
      double p_drop = ray_drop_probability(sensor.ray_drop, h.reflectivity, r, h.owner == kHitGround);
      if (!sensor.beam_dropout.empty()) p_drop = 1 - (1 - p_drop) * (1 - sensor.beam_dropout.at(b));
      if (!sensor.beam_dropout_sectors.empty()) {
        const auto& curve = sensor.beam_dropout_sectors[static_cast<size_t>(SensorOptions::sector_of(std::atan2(d.y, d.x)))];
        if (!curve.empty()) p_drop = 1 - (1 - p_drop) * (1 - curve.at(b));
      }
      if (p_drop > 0 && (u_drop - sensor.dropout) < p_drop * (1 - sensor.dropout)) continue;
      const double attenuation = std::exp(-2 * alpha * r);
      const double power = h.reflectivity * h.cos_incidence / (r * r) * attenuation;
      if (power < sensor.min_power) continue;
      const double noisy = r + n_range * rain_range_sigma(rain, sensor.range_noise, r, rain_rate);
      if (noisy < sensor.min_range || noisy > sensor.max_range) continue;
      // Spinning LiDARs report a calibrated, compressed reflectivity that depends only weakly on
      // the incidence angle (asphalt reads ~0.3 on the HDL-64E), not the raw received power.
      const double w = sensor.incidence_weight;
      double intensity = std::sqrt(h.reflectivity) * ((1 - w) + w * h.cos_incidence) * attenuation *
                         (1 + sensor.intensity_noise * n_intensity);
      if (!sensor.intensity_range.empty()) intensity *= sensor.intensity_range.at(r);
      emit(d, noisy, intensity, h.owner);
    }
  }
  return pc;
}

}  // namespace stal3d::sim
