#include "stal3d/sim/weather.h"

#include <algorithm>
#include <cmath>

namespace stal3d::sim {

double rain_extinction(const RainOptions& o, double R) {
  return R > 0 ? o.extinction_a * std::pow(R, o.extinction_b) : 0.0;
}

double droplet_probability(const RainOptions& o, double R) {
  return R > 0 ? std::min(0.5, o.scatter_s * std::pow(R, o.scatter_b)) : 0.0;
}

double droplet_range(const RainOptions& o, double u) {
  // Inverse CDF of the exponential truncated to [0, r_max].
  const double m = o.scatter_mean_range;
  return -m * std::log(1 - u * (1 - std::exp(-o.scatter_max_range / m)));
}

double fog_extinction(double visibility) { return visibility > 0 ? 3.912 / visibility : 0.0; }

double fog_droplet_probability(const FogOptions& o, double visibility) {
  return std::min(0.5, o.backscatter_length * fog_extinction(visibility));
}

double rain_range_sigma(const RainOptions& o, double clear_sigma, double r, double R) {
  return clear_sigma + (R > 0 ? o.noise_k * r * (1 - std::exp(-R / o.noise_r0)) : 0.0);
}

}  // namespace stal3d::sim
