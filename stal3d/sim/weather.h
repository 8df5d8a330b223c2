#pragma once
// Rain as a post-process of the LiDAR returns, after Kilic et al. 2021 ("Lidar light scattering
// augmentation (LISA)", the KITTI-rain of the STAL3D paper), which follows the single-scattering
// lidar equation. With rain rate R (mm/h) and a return from range r:
//
//   extinction      alpha(R) = a R^b        (1/m; a = 0.01, b = 0.6 after Goodin et al. 2019)
//   received power  P = rho cos(theta) / r^2 * exp(-2 alpha r)   (rho: reflectivity)
//   detection       the return is lost when P < P_min (the sensor's threshold, as in clear air)
//   droplets        with probability p(R) = min(0.5, s R^b) a firing is answered by a droplet
//                   first: its range is drawn from an exponential of mean m truncated at r_max
//                   (most backscatter comes from close to the sensor), it is kept only when
//                   nearer than the true surface, and its intensity is low
//   range noise     sigma(r, R) = sigma_0 + k r (1 - exp(-R / R0))   (Gaussian)
//
// Fog of visibility V (m) adds the Koschmieder extinction alpha_fog = 3.912 / V (2 % contrast at
// V) to alpha and droplet returns with probability p_fog = min(0.5, L alpha_fog) (L: the preset's
// fog.backscatter_length); the two droplet chances combine as 1 - (1 - p)(1 - p_fog).
//
// The coefficients (a, b, s, m, r_max, k, R0) are per domain in the preset's "rain" block; with
// the defaults a kitti_like frame loses ~2 % of its points at 10 mm/h and ~11 % at 100 mm/h
// (mostly far, grazing and dark returns) and gains thousands of droplet returns within 10 m.
// LISA itself integrates Mie scattering over a Marshall-Palmer drop size distribution; the
// closed forms above keep its qualitative effects (range-dependent loss, near-range clutter,
// noisier ranges) without the numerical integration.

#include "stal3d/sim/domain_config.h"

namespace stal3d::sim {

double rain_extinction(const RainOptions& o, double rain_rate);
double droplet_probability(const RainOptions& o, double rain_rate);
// Range of a droplet return for a uniform draw u in [0, 1).
double droplet_range(const RainOptions& o, double u);
double fog_extinction(double visibility);
double fog_droplet_probability(const FogOptions& o, double visibility);
double rain_range_sigma(const RainOptions& o, double clear_sigma, double range, double rain_rate);

}  // namespace stal3d::sim
