// Label attributes of the synthetic camera: occlusion levels, truncation, the camera geometry.
#include <gtest/gtest.h>

#include "sim_support.h"
#include "stal3d/eval/prediction_export.h"
#include "stal3d/sim/labels.h"

namespace stal3d::test {

TEST(SimLabels, OcclusionLevels) {
  EXPECT_EQ(sim::occlusion_level(100, 100), 0);
  EXPECT_EQ(sim::occlusion_level(100, 91), 0);
  EXPECT_EQ(sim::occlusion_level(100, 60), 1);
  EXPECT_EQ(sim::occlusion_level(100, 10), 2);
  EXPECT_EQ(sim::occlusion_level(0, 0), 2);  // no ray reaches it: as good as hidden
}

TEST(SimLabels, TruncationAndCamera) {
  const sim::DomainConfig c = preset("kitti_like");
  const data::KittiCalib calib = sim::synthetic_calib(c);
  const double bottom = c.sensor.ground_z;
  const std::array<double, 7> ahead{20, 0, bottom + 0.75, 4, 1.6, 1.5, 0};
  const std::array<double, 7> behind{-20, 0, bottom + 0.75, 4, 1.6, 1.5, 0};
  const std::array<double, 7> edge{10, 9.5, bottom + 0.75, 4, 1.6, 1.5, 0};  // at the image border
  EXPECT_EQ(sim::truncation(ahead, calib, c.image_width, c.image_height), 0.0);
  EXPECT_EQ(sim::truncation(behind, calib, c.image_width, c.image_height), 1.0);
  const double t = sim::truncation(edge, calib, c.image_width, c.image_height);
  EXPECT_GT(t, 0.05);
  EXPECT_LT(t, 0.95);
  // The camera looks along +x: a point ahead projects near the principal point.
  const data::ImageSize image{c.image_width, c.image_height};
  EXPECT_TRUE(data::in_camera_view({30, 0, 0}, calib, image, 0));
  EXPECT_FALSE(data::in_camera_view({-30, 0, 0}, calib, image, 0));
  const auto uv = calib.rect_to_image(calib.lidar_to_rect({30, 0, c.sensor.ground_z + c.sensor.mount_height - 0.08}));
  EXPECT_NEAR(uv.x(), c.image_width / 2.0, 1e-6);
  EXPECT_NEAR(uv.y(), c.image_height / 2.0, 1e-6);
}

}  // namespace stal3d::test
