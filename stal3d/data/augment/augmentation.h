#pragma once
// The interface of one augmentation step, and the random draws all steps share. Every draw goes
// through uniform() on the rng it is given, so a step is deterministic under its rng and identical
// on every standard library (std::uniform_real_distribution is not).

#include <cstdint>
#include <random>
#include <string>

#include "stal3d/data/frame.h"

namespace stal3d::data::augment {

class Augmentation {
 public:
  virtual ~Augmentation() = default;
  virtual void apply(Frame& frame, std::mt19937_64& rng) const = 0;
  // Curriculum update (ST3D's PROG_AUG): multiplies the half-width of the random range about its centre
  // by `factor` relative to the configured range; steps without such a range ignore it.
  virtual void set_intensity(double /*factor*/) {}
  virtual std::string name() const = 0;
};

// U[0, 1) with 53 random bits.
double uniform01(std::mt19937_64& rng);
double uniform(std::mt19937_64& rng, double lo, double hi);

// A [lo, hi] range whose half-width scales about its centre.
struct SymmetricRange {
  double lo = 0, hi = 0;
  double centre() const { return 0.5 * (lo + hi); }
  SymmetricRange scaled(double factor) const {
    const double c = centre(), h = 0.5 * (hi - lo) * factor;
    return {c - h, c + h};
  }
};

}  // namespace stal3d::data::augment
