// Object geometry and placement: returns lie on the object's parts, inside its label box; sizes
// follow the configured statistics; objects do not overlap.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <random>

#include "sim_support.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/sim/ray_caster.h"
#include "stal3d/sim/scene.h"
#include "stal3d/sim/sensor_model.h"

namespace stal3d::test {

TEST(SimObjects, PointsLieOnTheirObjectSurface) {
  sim::DomainConfig c = preset("kitti_like");
  c.sensor.range_noise = 0;
  c.sensor.dropout = 0;
  long checked = 0;
  for (std::uint64_t seed = 0; seed < 2; ++seed) {
    std::mt19937_64 rng(seed);
    const sim::Scene scene = sim::generate_scene(c, rng);
    const sim::CastResult cast = sim::cast_rays(scene, c.sensor);
    std::mt19937_64 noise(seed);
    const sim::PointCloud pc = sim::returns_from_hits(cast, scene.sensor, c.sensor, c.rain, c.fog, {}, noise);
    for (size_t i = 0; i < pc.size(); ++i) {
      const int owner = pc.owner[i];
      if (owner < 0) continue;
      const sim::Vec3 q{pc.xyzi[4 * i], pc.xyzi[4 * i + 1], pc.xyzi[4 * i + 2]};
      double best = 1e9;
      for (const auto& p : scene.primitives)
        if (p.owner == owner) best = std::min(best, sim::surface_distance(p, q));
      ASSERT_LE(best, 0.02) << "point " << i << " of object " << owner;
      // ... and inside the label box (2 cm tolerance).
      const auto& b = scene.objects[owner].box;
      const double dx = q.x - b[0], dy = q.y - b[1], cs = std::cos(b[6]), sn = std::sin(b[6]);
      EXPECT_LE(std::abs(cs * dx + sn * dy), b[3] / 2 + 0.02);
      EXPECT_LE(std::abs(-sn * dx + cs * dy), b[4] / 2 + 0.02);
      EXPECT_LE(std::abs(q.z - b[2]), b[5] / 2 + 0.02);
      ++checked;
    }
  }
  EXPECT_GT(checked, 500);
}

TEST(SimObjects, SampledSizesMatchConfiguredMeans) {
  for (const char* name : {"kitti_like", "waymo_like", "nuscenes_like", "lyft_like"}) {
    const sim::DomainConfig c = preset(name);
    std::mt19937_64 rng(11);
    for (const auto& cls : c.classes) {
      double sum[3] = {0, 0, 0};
      const int n = 2000;
      for (int i = 0; i < n; ++i) {
        const auto s = sim::sample_size(cls, rng);
        for (int k = 0; k < 3; ++k) sum[k] += s[k];
      }
      EXPECT_NEAR(sum[0] / n, cls.length.mean, 0.03 * cls.length.mean) << name << " " << cls.name;
      EXPECT_NEAR(sum[1] / n, cls.width.mean, 0.03 * cls.width.mean) << name << " " << cls.name;
      EXPECT_NEAR(sum[2] / n, cls.height.mean, 0.03 * cls.height.mean) << name << " " << cls.name;
    }
  }
}

TEST(SimObjects, PlacedWithoutCollisions) {
  const sim::DomainConfig c = preset("waymo_like");
  std::mt19937_64 rng(5);
  const sim::Scene scene = sim::generate_scene(c, rng);
  ASSERT_GT(scene.objects.size(), 20u);
  std::vector<double> flat;
  for (const auto& o : scene.objects) flat.insert(flat.end(), o.box.begin(), o.box.end());
  const auto n = static_cast<int64_t>(scene.objects.size());
  const at::Tensor boxes = at::tensor(flat, at::kDouble).reshape({n, 7});
  const at::Tensor iou = ops::boxes_iou_bev(boxes, boxes) - at::eye(n, at::kDouble);
  EXPECT_LE(iou.max().item<double>(), 1e-9);
}

}  // namespace stal3d::test
