// Augmentations: boxes and their points stay consistent, the ranges and sizes of ROS / SN / object
// rotation are respected, the conflict test holds, gt_sampling pastes non-overlapping objects with
// their points, curriculum intensities compound, and everything is deterministic under its rng.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "data_fixtures.h"
#include "stal3d/data/augment/gt_sampling.h"
#include "stal3d/data/augment/object_rotation.h"
#include "stal3d/data/augment/object_scaling.h"
#include "stal3d/data/augment/object_size_normalization.h"
#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/augment/world_flip.h"
#include "stal3d/data/augment/world_rotation.h"
#include "stal3d/data/augment/world_scaling.h"
#include "stal3d/data/dataset.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/points_in_boxes.h"

namespace stal3d::test {
namespace {
using namespace stal3d::data;
using namespace stal3d::data::augment;

at::Tensor in_boxes(const Frame& f) {
  return ops::points_in_boxes_mask(f.points.narrow(1, 0, 3).contiguous(), f.gt_boxes);
}
at::Tensor counts(const Frame& f) { return in_boxes(f).sum(1); }

Frame clone(const Frame& f) { return {f.id, f.points.clone(), f.gt_boxes.clone(), f.gt_classes.clone(), f.gt_scores.clone()}; }

void expect_same(const Frame& a, const Frame& b) {
  ASSERT_TRUE(a.points.sizes() == b.points.sizes());
  EXPECT_TRUE(a.points.equal(b.points));
  EXPECT_TRUE(a.gt_boxes.equal(b.gt_boxes));
  EXPECT_TRUE(a.gt_classes.equal(b.gt_classes));
}

TEST(Augment, WorldTransformsKeepEveryPointInItsBox) {
  const Frame base = synthetic_frame(1);
  const at::Tensor before = in_boxes(base);
  ASSERT_TRUE(before.sum(1).ge(200).all().item<bool>());
  std::vector<std::unique_ptr<Augmentation>> steps;
  steps.push_back(std::make_unique<WorldFlip>(std::vector<char>{'x', 'y'}));
  steps.push_back(std::make_unique<WorldRotation>(SymmetricRange{-M_PI, M_PI}));
  steps.push_back(std::make_unique<WorldScaling>(SymmetricRange{0.9, 1.1}));
  for (const auto& step : steps) {
    for (uint64_t seed = 0; seed < 8; ++seed) {
      Frame f = clone(base);
      std::mt19937_64 rng(seed);
      step->apply(f, rng);
      wrap_headings(f);
      ASSERT_EQ(f.points.size(0), base.points.size(0));
      // Membership is per point index: nothing enters or leaves any box.
      EXPECT_TRUE(in_boxes(f).equal(before)) << step->name() << " seed " << seed;
      // Headings wrap into [-pi, pi).
      const at::Tensor h = f.gt_boxes.select(1, 6);
      EXPECT_TRUE(h.ge(-M_PI - 1e-6).logical_and(h.lt(M_PI + 1e-6)).all().item<bool>());
    }
  }
}

TEST(Augment, WorldRotationAndScalingMatchTheFormulas) {
  Frame f = synthetic_frame(2, 1, 10, 0);
  const Frame base = clone(f);
  rotate_world(f, 0.3);
  const double c = std::cos(0.3), s = std::sin(0.3);
  const at::Tensor x = base.points.select(1, 0), y = base.points.select(1, 1);
  EXPECT_TRUE(at::allclose(f.points.select(1, 0), x * c - y * s, 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(f.points.select(1, 1), x * s + y * c, 1e-5, 1e-5));
  EXPECT_NEAR(f.gt_boxes[0][6].item<float>(), base.gt_boxes[0][6].item<float>() + 0.3, 1e-6);
  scale_world(f, 2.0);
  EXPECT_NEAR(f.gt_boxes[0][3].item<float>(), 2 * base.gt_boxes[0][3].item<float>(), 1e-5);
  EXPECT_TRUE(at::allclose(f.points.select(1, 3), base.points.select(1, 3)));  // features untouched
  Frame g = clone(base);
  flip_along_y(g);
  EXPECT_NEAR(g.gt_boxes[0][6].item<float>(), -(base.gt_boxes[0][6].item<float>() + M_PI), 1e-5);
}

TEST(Augment, RosFactorsStayInRangeAndKeepBottomsAndPoints) {
  for (const SymmetricRange r : {SymmetricRange{0.7, 0.95}, SymmetricRange{1.05, 1.2}}) {
    ObjectScaling ros(r, 50);
    for (uint64_t seed = 0; seed < 6; ++seed) {
      const Frame base = synthetic_frame(10 + seed);
      Frame f = clone(base);
      std::mt19937_64 rng(seed);
      ros.apply(f, rng);
      ASSERT_EQ(f.gt_boxes.size(0), base.gt_boxes.size(0));
      const at::Tensor ratio = f.gt_boxes.narrow(1, 3, 3) / base.gt_boxes.narrow(1, 3, 3);
      for (int64_t k = 0; k < ratio.size(0); ++k) {
        const double s = ratio[k][0].item<float>();
        EXPECT_GE(s, r.lo - 1e-6);
        EXPECT_LE(s, r.hi + 1e-6);
        EXPECT_NEAR(ratio[k][1].item<float>(), s, 1e-5);  // isotropic
        EXPECT_NEAR(ratio[k][2].item<float>(), s, 1e-5);
      }
      const at::Tensor bottom0 = base.gt_boxes.select(1, 2) - base.gt_boxes.select(1, 5) / 2;
      const at::Tensor bottom1 = f.gt_boxes.select(1, 2) - f.gt_boxes.select(1, 5) / 2;
      EXPECT_TRUE(at::allclose(bottom0, bottom1, 1e-5, 1e-5));
      EXPECT_TRUE(at::allclose(f.gt_boxes.narrow(1, 0, 2), base.gt_boxes.narrow(1, 0, 2)));
      // Every object point moves into the scaled box; enlarged boxes swallow no background.
      EXPECT_TRUE(counts(f).equal(counts(base))) << "range " << r.lo << " seed " << seed;
      if (r.hi < 1) {
        EXPECT_EQ(f.points.size(0), base.points.size(0));
      }
    }
  }
}

TEST(Augment, EnlargedBoxesSwallowBackgroundPoints) {
  // One box of length 4 heading 0.5; points given in its frame: object points at local x = +-1.6
  // (inside), background at local x = 2.4 (outside; inside once the box is 1.5x larger or 0.9 m
  // longer) and 3.5 (outside either way).
  const float c = std::cos(0.5f), s = std::sin(0.5f);
  auto at_local = [&](float lx) { return std::vector<float>{5 + lx * c, 2 + lx * s, -0.8f, 0.5f}; };
  std::vector<float> pts;
  for (float lx : {-1.6f, 1.6f, 2.4f, 3.5f}) {
    const auto p = at_local(lx);
    pts.insert(pts.end(), p.begin(), p.end());
  }
  Frame base;
  base.points = at::tensor(pts).view({4, 4});
  base.gt_boxes = at::tensor({5.f, 2.f, -0.8f, 4.f, 1.8f, 1.6f, 0.5f}).view({1, 7});
  base.gt_classes = at::ones({1}, at::kLong);
  base.gt_scores = at::ones({1});
  Frame f = clone(base);
  std::mt19937_64 rng(0);
  ObjectScaling(SymmetricRange{1.5, 1.5}, 50).apply(f, rng);
  ASSERT_EQ(f.points.size(0), 3);  // the point at 2.4 is gone; 3.5 stays outside
  // The object points moved to local x = +-2.4, the far background point did not move.
  const at::Tensor local_x = (f.points.select(1, 0) - 5) * c + (f.points.select(1, 1) - 2) * s;
  EXPECT_TRUE(at::allclose(local_x, at::tensor({-2.4f, 2.4f, 3.5f}), 1e-4, 1e-4));
  EXPECT_NEAR(f.gt_boxes[0][3].item<float>(), 6.0f, 1e-5);
  // SN lengthening by 0.9 m: the same background point is swallowed and removed.
  Frame g = clone(base);
  ObjectSizeNormalization({{1, {0.9, 0, 0}}}).apply(g, rng);
  ASSERT_EQ(g.points.size(0), 3);
  const at::Tensor gx = (g.points.select(1, 0) - 5) * c + (g.points.select(1, 1) - 2) * s;
  EXPECT_TRUE(at::allclose(gx, at::tensor({-1.6f * 4.9f / 4, 1.6f * 4.9f / 4, 3.5f}), 1e-4, 1e-4));
  // Shrinking removes nothing.
  Frame h = clone(base);
  ObjectScaling(SymmetricRange{0.8, 0.8}, 50).apply(h, rng);
  EXPECT_EQ(h.points.size(0), 4);
}

TEST(Augment, RosConflictTestLeavesCrowdedBoxesAlone) {
  Frame f = synthetic_frame(3, 2, 50, 0);
  // Two parallel cars 0.1 m apart side by side: any enlargement by >= 1.2 overlaps in BEV.
  f.gt_boxes = at::tensor({0.f, 0.f, -0.8f, 4.f, 1.8f, 1.6f, 0.f, 0.f, 1.9f, -0.8f, 4.f, 1.8f, 1.6f, 0.f}).view({2, 7});
  const Frame base = clone(f);
  std::mt19937_64 rng(0);
  ObjectScaling(SymmetricRange{1.2, 1.3}, 50).apply(f, rng);
  EXPECT_TRUE(f.gt_boxes.equal(base.gt_boxes));
  ObjectScaling(SymmetricRange{0.8, 0.9}, 50).apply(f, rng);
  EXPECT_TRUE(f.gt_boxes.narrow(1, 3, 3).lt(base.gt_boxes.narrow(1, 3, 3)).all().item<bool>());
  EXPECT_EQ(ops::boxes_iou_bev(f.gt_boxes.narrow(0, 0, 1), f.gt_boxes.narrow(0, 1, 1)).item<float>(), 0.f);
}

TEST(Augment, SizeNormalizationSizesAreExact) {
  Frame base = synthetic_frame(4, 4);
  base.gt_classes = at::tensor({1, 2, 1, -2}, at::kLong);
  base.gt_boxes[3][3] = 0.5f;  // class 2 with l = 0.5: -0.9 would make it negative
  const std::array<double, 3> car{-0.91, -0.49, -0.26}, ped{-0.9, 0.2, 0.1};
  ObjectSizeNormalization sn({{1, car}, {2, ped}});
  Frame f = clone(base);
  std::mt19937_64 rng(0);
  sn.apply(f, rng);
  ASSERT_EQ(f.gt_boxes.size(0), 3);  // the negative-size box is dropped
  for (int64_t k = 0; k < 3; ++k) {
    const auto& r = base.gt_classes[k].item<int64_t>() == 1 ? car : ped;
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(f.gt_boxes[k][3 + d].item<float>(), base.gt_boxes[k][3 + d].item<float>() + r[d], 1e-5);
    EXPECT_NEAR(f.gt_boxes[k][2].item<float>(), base.gt_boxes[k][2].item<float>() + r[2] / 2, 1e-5);
  }
  Frame kept = clone(base);
  select_boxes(kept, at::tensor({1, 1, 1, 0}, at::kLong).to(at::kBool));
  EXPECT_TRUE(counts(f).equal(counts(kept)));
}

TEST(Augment, ObjectRotationRotatesBoxesWithTheirPoints) {
  const Frame base = synthetic_frame(5);
  ObjectRotation rot(SymmetricRange{-M_PI / 4, M_PI / 4}, 1.0, 50);
  Frame f = clone(base);
  std::mt19937_64 rng(3);
  rot.apply(f, rng);
  const at::Tensor d = f.gt_boxes.select(1, 6) - base.gt_boxes.select(1, 6);
  EXPECT_TRUE(d.abs().le(M_PI / 4 + 1e-5).all().item<bool>());
  EXPECT_TRUE(d.abs().gt(0).any().item<bool>());
  EXPECT_TRUE(at::allclose(f.gt_boxes.narrow(1, 0, 6), base.gt_boxes.narrow(1, 0, 6)));
  EXPECT_TRUE(counts(f).equal(counts(base)));
  // prob 0: nothing happens.
  Frame g = clone(base);
  ObjectRotation(SymmetricRange{-1, 1}, 0.0, 50).apply(g, rng);
  expect_same(g, base);
}

TEST(Augment, GtSamplingPastesNonOverlappingObjectsWithTheirPoints) {
  auto db = std::make_shared<GtDatabase>();
  for (uint64_t s = 0; s < 3; ++s) {
    const Frame src = synthetic_frame(100 + s, 4, 60, 0);
    for (int64_t k = 0; k < 4; ++k) {
      GtDatabaseEntry e;
      e.box = src.gt_boxes[k].clone();
      e.box[0] = e.box[0] + 3.0f * static_cast<float>(s);  // spread the objects over the scene
      e.box[1] = e.box[1] * (1.0f + 2.0f * s);
      const at::Tensor idx = in_boxes(src)[k].nonzero().view({-1});
      e.points = src.points.index_select(0, idx).clone();
      e.points.narrow(1, 0, 3).sub_(src.gt_boxes[k].narrow(0, 0, 3));
      e.class_id = 1 + (k % 2);
      db->add(e);
    }
  }
  GtSampling sampling(db, {{1, 6}, {2, 6}}, true);
  const Frame base = synthetic_frame(7, 2, 100, 500);
  Frame f = clone(base);
  std::mt19937_64 rng(11);
  sampling.apply(f, rng);
  const int64_t m = f.gt_boxes.size(0);
  ASSERT_GT(m, base.gt_boxes.size(0));
  at::Tensor iou = ops::boxes_iou_bev(f.gt_boxes, f.gt_boxes);
  iou.fill_diagonal_(0);
  EXPECT_EQ(iou.max().item<float>(), 0.f);
  // Every pasted box holds exactly its database points (the frame's own points there were removed).
  const at::Tensor n = counts(f);
  for (int64_t k = base.gt_boxes.size(0); k < m; ++k) EXPECT_EQ(n[k].item<int64_t>(), 60) << k;
  EXPECT_TRUE(f.gt_scores.eq(1).all().item<bool>());
  Frame again = clone(base);
  std::mt19937_64 rng2(11);
  sampling.apply(again, rng2);
  expect_same(again, f);
}

TEST(Augment, GtDatabaseFromTheRealKittiFrames) {
  STAL3D_REQUIRE_REAL_DATA("kitti_object");
  auto cfg = kitti_config(real_kitti_root("augment_db"));
  auto ds = make_dataset(cfg, "train");
  const auto db = GtDatabase::build(*ds, {{1, 5}, {2, 5}, {3, 5}});
  // Pedestrian 376 pts, Cyclist 18, Car 9 and 67 (README table): all 4 have >= 5 points.
  EXPECT_EQ(db.entries(1).size(), 2u);
  EXPECT_EQ(db.entries(2).size(), 1u);
  EXPECT_EQ(db.entries(3).size(), 1u);
  for (const auto& e : db.entries(1)) {
    // Points are relative to the centre: all within the box half-diagonal.
    const double half = 0.5 * std::sqrt(std::pow(e.box[3].item<float>(), 2) + std::pow(e.box[4].item<float>(), 2) +
                                         std::pow(e.box[5].item<float>(), 2));
    EXPECT_LE(e.points.narrow(1, 0, 3).norm(2, 1).max().item<float>(), half + 1e-4);
  }
}

TEST(Augment, PipelineIsDeterministicAndCurriculumCompounds) {
  const nlohmann::json list = nlohmann::json::parse(R"([
    {"name": "random_object_scaling", "scale": [0.95, 1.05]},
    {"name": "random_object_rotation", "prob": 0.8, "angle": [-0.38539816, 0.38539816]},
    {"name": "random_world_flip", "axes": ["x", "y"]},
    {"name": "random_world_rotation", "angle": [-0.78539816, 0.78539816]},
    {"name": "random_world_scaling", "scale": [0.97, 1.03]},
    {"name": "normalize_object_size", "size_res": [-0.1, 0, 0], "enabled": false},
    {"name": "curriculum", "update_epochs": [5, 10, 20, 25], "scale": 1.1}])");
  AugmentationPipeline p(parse_augmentations(list, "test", {"Car"}), std::vector<std::string>{"Car"});
  EXPECT_EQ(p.step_names().size(), 5u);
  const Frame base = synthetic_frame(8);
  Frame a = clone(base), b = clone(base), c = clone(base);
  std::mt19937_64 r1(42), r2(42), r3(43);
  p.apply(a, r1);
  p.apply(b, r2);
  p.apply(c, r3);
  expect_same(a, b);
  EXPECT_FALSE(a.points.equal(c.points));
  const auto& world_rot = dynamic_cast<const WorldRotation&>(p.step(3));
  for (const auto& [epoch, k] : std::vector<std::pair<int64_t, int>>{{0, 0}, {5, 1}, {9, 1}, {10, 2}, {30, 4}}) {
    p.set_epoch(epoch);
    EXPECT_NEAR(p.intensity(), std::pow(1.1, k), 1e-12);
    EXPECT_NEAR(world_rot.range().hi, 0.78539816 * std::pow(1.1, k), 1e-9) << epoch;
    EXPECT_NEAR(world_rot.range().lo, -0.78539816 * std::pow(1.1, k), 1e-9);
    const auto& ros = dynamic_cast<const ObjectScaling&>(p.step(0));
    EXPECT_NEAR(ros.range().hi - 1, 0.05 * std::pow(1.1, k), 1e-9);
  }
  // A range not centred on the step's neutral value is left alone.
  ObjectScaling shrink(SymmetricRange{0.7, 0.95}, 50);
  shrink.set_intensity(1.5);
  EXPECT_EQ(shrink.range().lo, 0.7);
}

TEST(Augment, ZeroBoxFramesPassEveryStep) {
  const nlohmann::json list = nlohmann::json::parse(R"([
    {"name": "random_object_scaling", "scale": [0.9, 1.1]},
    {"name": "normalize_object_size", "size_res": {"Car": [-0.9, -0.5, -0.3]}},
    {"name": "random_object_rotation", "angle": [-0.7, 0.7]},
    {"name": "random_world_flip"},
    {"name": "random_world_rotation", "angle": [-0.7, 0.7]},
    {"name": "random_world_scaling", "scale": [0.95, 1.05]}])");
  AugmentationPipeline p(parse_augmentations(list, "test", {"Car"}), std::vector<std::string>{"Car"});
  Frame f = synthetic_frame(9, 0, 0, 100);
  std::mt19937_64 rng(0);
  p.apply(f, rng);
  EXPECT_EQ(f.gt_boxes.size(0), 0);
  EXPECT_EQ(f.points.size(0), 100);
  STAL3D_EXPECT_THROWS_WITH(parse_augmentations(nlohmann::json::parse(R"([{"name": "mixup"}])"), "cfg", {"Car"}),
                            "cfg[0].name: unknown augmentation 'mixup'");
  STAL3D_EXPECT_THROWS_WITH(
      parse_augmentations(nlohmann::json::parse(R"([{"name": "normalize_object_size", "size_res": {"Bus": [0, 0, 0]}}])"),
                          "cfg", {"Car"}),
      "cfg[0].size_res.Bus: unknown class 'Bus'");
}

}  // namespace
}  // namespace stal3d::test
