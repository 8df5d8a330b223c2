// PV-RCNN's voxel set abstraction: keypoint sampling per frame, voxel centres and the bilinear BEV
// read against analytic values, then the module's names, shapes, per-frame independence and
// gradients on hand-made backbone outputs.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <set>
#include <string>

#include "stal3d/modules/pfe/keypoints.h"
#include "stal3d/modules/pfe/voxel_set_abstraction.h"
#include "stal3d/ops/point_sampling.h"
#include "support.h"

namespace stal3d::test {
namespace {

using namespace stal3d::nn;

class VoxelSetAbstractionTest : public SeededTest {};

TEST_F(VoxelSetAbstractionTest, KeypointsComeFromTheirOwnFrameAndRepeatWhenFew) {
  const at::Tensor f0 = at::rand({50, 4}) * 10, f1 = at::rand({3, 4}) * 10 + 100;  // frame 1: 3 points, far away
  const at::Tensor points = at::cat({at::cat({at::zeros({50, 1}), f0}, 1), at::cat({at::ones({3, 1}), f1}, 1)});
  const at::Tensor kp = sample_keypoints(points.index_select(0, at::randperm(53, at::kLong)), 2, 8);
  ASSERT_EQ(kp.sizes(), (at::IntArrayRef{16, 4}));
  EXPECT_TRUE(at::equal(kp.narrow(0, 0, 8).select(1, 0), at::zeros({8})));
  EXPECT_TRUE((kp.narrow(0, 0, 8).narrow(1, 1, 3) < 20).all().item<bool>());
  EXPECT_TRUE((kp.narrow(0, 8, 8).narrow(1, 1, 3) > 50).all().item<bool>());
  // Three points, eight keypoints: the FPS order of the three, repeated.
  const at::Tensor three = kp.narrow(0, 8, 3);
  EXPECT_TRUE(at::equal(kp.narrow(0, 11, 3), three));
  EXPECT_TRUE(at::equal(kp.narrow(0, 14, 2), three.narrow(0, 0, 2)));
  EXPECT_EQ(std::get<0>(at::_unique(three.select(1, 1))).numel(), 3);
  STAL3D_EXPECT_THROWS_WITH(sample_keypoints(points, 3, 8), "frame 2 of the batch has no points");
}

TEST_F(VoxelSetAbstractionTest, VoxelCentersInMetres) {
  const at::Tensor idx = at::tensor({0, 0, 0, 0, 1, 2, 3, 4}, at::kInt).view({2, 4});  // (b, z, y, x)
  const at::Tensor c = voxel_centers(idx, 2, {0.05, 0.05, 0.1}, {0, -40, -3, 70.4, 40, 1});
  const at::Tensor expected = at::tensor({0.05f, -39.95f, -2.9f, 0.45f, -39.65f, -2.5f}).view({2, 3});
  EXPECT_TRUE(at::allclose(c, expected, 1e-5, 1e-5)) << c;
}

TEST_F(VoxelSetAbstractionTest, BilinearReadIsExactOnALinearMapAndClampsAtTheBorder) {
  // f(x, y) = 2 x - 3 y + 1 per channel 0 and 5 for channel 1, on a 6 x 8 map.
  const at::Tensor xs = at::arange(8, at::kDouble).view({1, 8}).expand({6, 8});
  const at::Tensor ys = at::arange(6, at::kDouble).view({6, 1}).expand({6, 8});
  const at::Tensor map = at::stack({2 * xs - 3 * ys + 1, at::full({6, 8}, 5.0, at::kDouble)}, 2);
  const at::Tensor x = at::tensor({0.0, 3.25, 6.9, 1.5}, at::kDouble), y = at::tensor({0.0, 2.5, 4.1, 0.75}, at::kDouble);
  const at::Tensor v = bilinear_interpolate(map, x, y);
  EXPECT_TRUE(at::allclose(v.select(1, 0), 2 * x - 3 * y + 1, 1e-12, 1e-12)) << v;
  EXPECT_TRUE(at::allclose(v.select(1, 1), at::full({4}, 5.0, at::kDouble), 1e-12, 1e-12));
  // Past the last column (x = 7.5): corners 7 and 8 clamp to 7 and 7; with the clamped corners
  // the weights (7 - 7.5) and (7.5 - 7) cancel, so the read is 0 (OpenPCDet's behaviour).
  const at::Tensor edge = bilinear_interpolate(map, at::tensor({7.5}, at::kDouble), at::tensor({1.0}, at::kDouble));
  EXPECT_NEAR(edge[0][1].item<double>(), 0.0, 1e-12);
}

// Hand-made backbone outputs over a 2-frame batch: random sparse sites per stage.
SparseTensor random_stage(int64_t channels, std::vector<int64_t> shape, int64_t per_frame, int64_t batch) {
  std::vector<at::Tensor> idx;
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t cells = shape[0] * shape[1] * shape[2];
    const at::Tensor flat = at::randperm(cells, at::kLong).narrow(0, 0, per_frame);
    idx.push_back(at::stack({at::full({per_frame}, b, at::kLong), flat / (shape[1] * shape[2]),
                             (flat / shape[2]) % shape[1], flat % shape[2]}, 1));
  }
  const at::Tensor indices = at::cat(idx).to(at::kInt);
  return SparseTensor::from_unsorted(at::randn({indices.size(0), channels}), indices, shape, batch);
}

struct SmallScene {
  // Grid 0.1 m over [0, 6.4] x [-3.2, 3.2] x [-2, 2]: 64 x 64 x 40 voxels.
  std::vector<double> vs{0.1, 0.1, 0.1}, range{0, -3.2, -2, 6.4, 3.2, 2};
  VoxelBackBone8xFeatures voxels;
  at::Tensor points, bev;
  explicit SmallScene(int64_t batch) {
    voxels.x_conv1 = random_stage(16, {40, 64, 64}, 300, batch);
    voxels.x_conv2 = random_stage(32, {20, 32, 32}, 150, batch);
    voxels.x_conv3 = random_stage(64, {10, 16, 16}, 80, batch);
    voxels.x_conv4 = random_stage(64, {5, 8, 8}, 40, batch);
    std::vector<at::Tensor> p;
    for (int64_t b = 0; b < batch; ++b) {
      const at::Tensor xyz = at::rand({400, 3}) * at::tensor({6.4f, 6.4f, 4.0f}) + at::tensor({0.0f, -3.2f, -2.0f});
      p.push_back(at::cat({at::full({400, 1}, static_cast<float>(b)), xyz, at::rand({400, 1})}, 1));
    }
    points = at::cat(p);
    bev = at::randn({batch, 24, 8, 8});
  }
};

VoxelSetAbstractionOptions small_options() {
  auto o = VoxelSetAbstractionOptions({0.1, 0.1, 0.1}, {0, -3.2, -2, 6.4, 3.2, 2});
  o.num_keypoints(32).num_output_features(20).bev_channels(24).bev_stride(8);
  // Radii for the 0.1 m grid (the defaults are for 0.05 m).
  auto sources = VoxelSetAbstractionOptions::default_voxel_sources();
  for (auto& s : sources) s.sa.radii({s.sa.radii()[0] * 2, s.sa.radii()[1] * 2});
  o.voxel_sources(sources);
  o.raw_points(StackSAModuleOptions().in_channels(1).radii({0.8, 1.6}).nsamples({16, 16}).mlps({{16, 16}, {16, 16}}));
  return o;
}

TEST_F(VoxelSetAbstractionTest, NamesShapesAndOpenPCDetChannels) {
  VoxelSetAbstraction vsa(small_options());
  std::set<std::string> names;
  for (const auto& p : vsa->named_parameters()) names.insert(p.key());
  for (const char* n : {"SA_layers.0.mlps.0.0.weight", "SA_layers.3.mlps.1.4.bias", "SA_rawpoints.mlps.1.0.weight",
                        "vsa_point_feature_fusion.0.weight", "vsa_point_feature_fusion.1.weight"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
  // pv_rcnn.yaml: bev + raw (32) + conv1 (32) + conv2 (64) + conv3 (128) + conv4 (128).
  EXPECT_EQ(vsa->fused_input_channels(), 24 + 32 + 32 + 64 + 128 + 128);
  VoxelSetAbstraction full(VoxelSetAbstractionOptions({0.05, 0.05, 0.1}, {0, -40, -3, 70.4, 40, 1}));
  EXPECT_EQ(full->fused_input_channels(), 640);
  SmallScene scene(2);
  const VsaOutput out = vsa->forward({scene.points, 2, &scene.voxels, scene.bev});
  EXPECT_EQ(out.point_coords.sizes(), (at::IntArrayRef{64, 4}));
  EXPECT_EQ(out.point_features_before_fusion.sizes(), (at::IntArrayRef{64, 408}));
  EXPECT_EQ(out.point_features.sizes(), (at::IntArrayRef{64, 20}));
}

TEST_F(VoxelSetAbstractionTest, FramesDoNotSeeEachOtherInEvalMode) {
  VoxelSetAbstraction vsa(small_options());
  vsa->eval();
  SmallScene scene(2);
  const VsaOutput both = vsa->forward({scene.points, 2, &scene.voxels, scene.bev});
  // Frame 0 alone: its rows of every input.
  auto frame0 = [](const SparseTensor& s) {
    const at::Tensor keep = s.indices.select(1, 0) == 0;
    return SparseTensor::from_unsorted(s.features.index({keep}), s.indices.index({keep}), s.spatial_shape, 1);
  };
  VoxelBackBone8xFeatures alone{frame0(scene.voxels.x_conv1), frame0(scene.voxels.x_conv2),
                                frame0(scene.voxels.x_conv3), frame0(scene.voxels.x_conv4), {}};
  const at::Tensor pts0 = scene.points.index({scene.points.select(1, 0) == 0});
  const VsaOutput one = vsa->forward({pts0, 1, &alone, scene.bev.narrow(0, 0, 1)});
  EXPECT_TRUE(at::equal(one.point_coords, both.point_coords.narrow(0, 0, 32)));
  EXPECT_TRUE(at::allclose(one.point_features, both.point_features.narrow(0, 0, 32), 1e-6, 1e-6));
  EXPECT_TRUE(at::allclose(one.point_features_before_fusion, both.point_features_before_fusion.narrow(0, 0, 32), 1e-6,
                           1e-6));
}

TEST_F(VoxelSetAbstractionTest, GradientsReachEverySource) {
  VoxelSetAbstraction vsa(small_options());
  SmallScene scene(2);
  scene.bev.requires_grad_(true);
  for (SparseTensor* s : {&scene.voxels.x_conv1, &scene.voxels.x_conv2, &scene.voxels.x_conv3, &scene.voxels.x_conv4})
    s->features.requires_grad_(true);
  const VsaOutput out = vsa->forward({scene.points, 2, &scene.voxels, scene.bev});
  out.point_features.pow(2).sum().backward();
  EXPECT_GT(scene.bev.grad().abs().sum().item<double>(), 0.0);
  for (SparseTensor* s : {&scene.voxels.x_conv1, &scene.voxels.x_conv2, &scene.voxels.x_conv3, &scene.voxels.x_conv4}) {
    ASSERT_TRUE(s->features.grad().defined());
    EXPECT_GT(s->features.grad().abs().sum().item<double>(), 0.0);
  }
  EXPECT_GT(vsa->named_parameters()["SA_rawpoints.mlps.0.0.weight"].grad().abs().sum().item<double>(), 0.0);
}

TEST_F(VoxelSetAbstractionTest, BadOptionsAndInputsAreNamed) {
  auto o = small_options();
  STAL3D_EXPECT_THROWS_WITH(VoxelSetAbstraction(VoxelSetAbstractionOptions({0.1, 0.1}, {0, 0, 0, 1, 1, 1})),
                            "voxel_size needs 3 values");
  auto bad_stage = o;
  auto sources = o.voxel_sources();
  sources[1].stage = 5;
  bad_stage.voxel_sources(sources);
  STAL3D_EXPECT_THROWS_WITH(VoxelSetAbstraction{bad_stage}, "voxel_sources[1].stage must be 1..4");
  auto none = o;
  none.bev_channels(0).use_raw_points(false).voxel_sources({});
  STAL3D_EXPECT_THROWS_WITH(VoxelSetAbstraction{none}, "no feature source");
  VoxelSetAbstraction vsa(o);
  SmallScene scene(2);
  STAL3D_EXPECT_THROWS_WITH(vsa->forward({scene.points, 2, &scene.voxels, at::randn({2, 8, 8, 8})}),
                            "bev must be [2, 24, H, W]");
  STAL3D_EXPECT_THROWS_WITH(vsa->forward({scene.points, 2, nullptr, scene.bev}), "need the backbone's stage outputs");
}

}  // namespace
}  // namespace stal3d::test
