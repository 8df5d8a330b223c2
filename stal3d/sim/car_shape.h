#pragma once
// Body types of the simulated Car class. Real "Car" labels cover sedans, hatchbacks, estates and
// SUVs (and, outside KITTI's class list, minivans and pickups), whose LiDAR silhouettes differ
// most at the rear and over the bonnet; one shape for every car teaches a detector one silhouette.

#include <optional>
#include <string>

namespace stal3d::sim {

// kClassic is the one shape every preset had before body types (and still has unless it asks for
// a mix): a body with rounded ends and a cabin set back from the middle.
enum class CarShape { kClassic, kSedan, kHatchback, kWagon, kSuv, kVan, kPickup };

const char* car_shape_name(CarShape s);
std::optional<CarShape> car_shape_from_name(const std::string& name);
// "classic, sedan, ...": for error messages.
std::string car_shape_names();

}  // namespace stal3d::sim
