#include "stal3d/sim/street_layout.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>

#include "stal3d/ops/iou3d.h"

namespace stal3d::sim {

Street street_of(const SceneOptions& s) {
  Street st;
  st.road_right = -(s.ego_lane + 0.5) * s.lane_width;
  st.road_left = st.road_right + s.lanes * s.lane_width;
  st.walk_width = s.sidewalk_width;
  st.lane_width = s.lane_width;
  st.lanes = s.lanes;
  return st;
}

FacadeBlock draw_facade_block(const SceneOptions& s, std::mt19937_64& rng) {
  FacadeBlock b;
  b.length = uniform(rng, 8, 30);
  b.built = uniform(rng, 0, 1) >= s.building_gap_prob;
  if (b.built) {
    b.height = uniform(rng, s.building_height[0], s.building_height[1]);
    b.reflectivity = static_cast<float>(uniform(rng, 0.15, 0.6));
  }
  return b;
}

bool Occupancy::free(std::array<double, 7> b, double margin) const {
  if (boxes_.empty()) return true;
  b[3] += margin, b[4] += margin;
  const auto n = static_cast<int64_t>(boxes_.size() / 7);
  const at::Tensor taken = at::from_blob(const_cast<double*>(boxes_.data()), {n, 7}, at::kDouble);
  const at::Tensor cand = at::from_blob(b.data(), {1, 7}, at::kDouble);
  return ops::boxes_iou_bev(cand, taken).max().item<double>() <= 0.0;
}

void Occupancy::clear_disc(double x, double y, double r) {
  std::vector<double> kept;
  for (size_t i = 0; i + 7 <= boxes_.size(); i += 7) {
    const double* b = &boxes_[i];
    // The disc's centre in the box's frame, and its distance to the box's footprint.
    const double c = std::cos(b[6]), s = std::sin(b[6]), dx = x - b[0], dy = y - b[1];
    const double u = std::max(0.0, std::abs(c * dx + s * dy) - b[3] / 2);
    const double v = std::max(0.0, std::abs(-s * dx + c * dy) - b[4] / 2);
    if (std::hypot(u, v) >= r) kept.insert(kept.end(), b, b + 7);
  }
  boxes_ = std::move(kept);
}

}  // namespace stal3d::sim
