// Detector pieces of SECOND-IoU: HeightCompression, BaseBEVBackbone, anchors, the residual box
// coder and direction bins, AnchorHeadSingle.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/utils.h>

#include <cmath>
#include <set>

#include "stal3d/modules/backbones_2d/base_bev_backbone.h"
#include "stal3d/modules/backbones_2d/height_compression.h"
#include "stal3d/modules/backbones_3d/mean_vfe.h"
#include "stal3d/modules/dense_heads/anchor_generator.h"
#include "stal3d/modules/dense_heads/anchor_head_single.h"
#include "stal3d/modules/dense_heads/box_coder.h"
#include "support.h"

namespace stal3d::test {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::vector<double> kDaRange{-75.2, -75.2, -2, 75.2, 75.2, 4};

nn::AnchorClassConfig da_car() {
  nn::AnchorClassConfig c;
  c.name = "Car";
  c.sizes = {{4.2, 2.0, 1.6}};
  c.rotations = {0, 1.57};
  c.bottom_heights = {0};
  c.matched_threshold = 0.55;
  c.unmatched_threshold = 0.40;
  return c;
}

class DetectorPartsTest : public SeededTest {};

TEST_F(DetectorPartsTest, DaAnchorsCoverBothBordersOfTheRange) {
  // Grid 1504 x 1504 at stride 8 -> 188 x 188 locations, 2 rotations: 70 688 anchors.
  at::Tensor cls;
  const at::Tensor a = nn::generate_anchors({da_car()}, {188, 188}, kDaRange, &cls);
  ASSERT_EQ(a.sizes(), (at::IntArrayRef{70688, 7}));
  EXPECT_TRUE((cls == 1).all().item<bool>());
  const double step = 150.4 / 187.0;
  EXPECT_NEAR(a[0][0].item<double>(), -75.2, 1e-5);
  EXPECT_NEAR(a[0][1].item<double>(), -75.2, 1e-5);
  EXPECT_NEAR(a[0][2].item<double>(), 0.8, 1e-6) << "z centre = bottom height + dz / 2";
  EXPECT_NEAR(a[1][6].item<double>(), 1.57, 1e-6) << "second anchor of a location: the other rotation";
  EXPECT_NEAR(a[2][0].item<double>(), -75.2 + step, 1e-5) << "then the next x";
  EXPECT_NEAR(a[2 * 188][1].item<double>(), -75.2 + step, 1e-5) << "then the next y row";
  EXPECT_NEAR(a[70687][0].item<double>(), 75.2, 1e-4);
  EXPECT_NEAR(a[70687][1].item<double>(), 75.2, 1e-4);
  EXPECT_TRUE(at::allclose(a.narrow(1, 3, 3)[5], at::tensor({4.2f, 2.0f, 1.6f})));
}

TEST_F(DetectorPartsTest, KittiThreeClassAnchors) {
  nn::AnchorClassConfig car{"Car", {{3.9, 1.6, 1.56}}, {0, 1.57}, {-1.78}, 0.6, 0.45};
  nn::AnchorClassConfig ped{"Pedestrian", {{0.8, 0.6, 1.73}}, {0, 1.57}, {-0.6}, 0.5, 0.35};
  nn::AnchorClassConfig cyc{"Cyclist", {{1.76, 0.6, 1.73}}, {0, 1.57}, {-0.6}, 0.5, 0.35};
  at::Tensor cls;
  const at::Tensor a = nn::generate_anchors({car, ped, cyc}, {176, 200}, {0, -40, -3, 70.4, 40, 1}, &cls);
  EXPECT_EQ(a.size(0), 200 * 176 * 6);
  EXPECT_TRUE(at::equal(cls.narrow(0, 0, 6), at::tensor({1, 1, 2, 2, 3, 3}, at::kLong)));
  EXPECT_NEAR(a[0][2].item<double>(), -1.78 + 0.78, 1e-5);
  EXPECT_NEAR(a[2][2].item<double>(), -0.6 + 0.865, 1e-5);
  EXPECT_NEAR(a[6][0].item<double>(), 70.4 / 175.0, 1e-5);
}

TEST_F(DetectorPartsTest, ResidualCoderByHandAndRoundTrip) {
  const at::Tensor anchor = at::tensor({0.0, 0.0, 0.0, 3.0, 4.0, 2.0, 0.0}, at::kDouble).reshape({1, 7});
  const at::Tensor box = at::tensor({5.0, 0.0, 1.0, 6.0, 4.0, 1.0, 0.5}, at::kDouble).reshape({1, 7});
  const at::Tensor t = nn::encode_boxes(box, anchor);
  // Diagonal 5: (5/5, 0, 1/2, log 2, 0, log 1/2, 0.5).
  EXPECT_TRUE(at::allclose(t, at::tensor({1.0, 0.0, 0.5, std::log(2.0), 0.0, std::log(0.5), 0.5}, at::kDouble)
                                  .reshape({1, 7})));
  const at::Tensor anchors = at::rand({500, 7}, at::kDouble) * at::tensor({70.0, 80.0, 4.0, 4.0, 2.0, 2.0, 6.28}, at::kDouble) +
                             at::tensor({0.0, -40.0, -3.0, 0.5, 0.3, 0.5, -3.14}, at::kDouble);
  const at::Tensor boxes = at::rand({500, 7}, at::kDouble) * at::tensor({70.0, 80.0, 4.0, 4.0, 2.0, 2.0, 6.28}, at::kDouble) +
                           at::tensor({0.0, -40.0, -3.0, 0.5, 0.3, 0.5, -3.14}, at::kDouble);
  EXPECT_TRUE(at::allclose(nn::decode_boxes(nn::encode_boxes(boxes, anchors), anchors), boxes, 1e-10, 1e-10));
}

TEST_F(DetectorPartsTest, SinDifferenceAndDirectionBins) {
  const at::Tensor p = at::rand({100, 7}) * 6 - 3, t = at::rand({100, 7}) * 6 - 3;
  auto [ps, ts] = nn::add_sin_difference(p, t);
  EXPECT_TRUE(at::allclose(ps.select(1, 6) - ts.select(1, 6), at::sin(p.select(1, 6) - t.select(1, 6)), 1e-5, 1e-5));
  EXPECT_TRUE(at::equal(ps.narrow(1, 0, 6), p.narrow(1, 0, 6)));
  // Bins of 2 pi / 2 starting at the 0.78539 offset.
  const at::Tensor h = at::tensor({0.0, kPi / 2, kPi, -kPi / 2, 0.7854, 0.7853}, at::kDouble);
  EXPECT_TRUE(at::equal(nn::direction_bins(h), at::tensor({1, 0, 0, 1, 0, 1}, at::kLong)));
  // The classifier resolves the pi ambiguity of the regressed heading.
  const at::Tensor theta = at::rand({200}, at::kDouble) * 4 * kPi - 2 * kPi;
  const at::Tensor bins = nn::direction_bins(theta);
  const at::Tensor logits = at::one_hot(bins, 2).to(at::kDouble);
  for (const double shift : {0.0, kPi, -kPi, 2 * kPi}) {
    const at::Tensor r = nn::apply_direction(theta + shift, logits);
    EXPECT_TRUE(at::allclose(at::sin(r), at::sin(theta), 1e-9, 1e-9));
    EXPECT_TRUE(at::allclose(at::cos(r), at::cos(theta), 1e-9, 1e-9));
  }
}

TEST_F(DetectorPartsTest, HeightCompressionFoldsDepthIntoChannels) {
  nn::SparseTensor s;
  s.indices = at::tensor({0, 0, 1, 2, 0, 1, 1, 2, 1, 1, 0, 0}, at::kInt).reshape({3, 4});
  s.features = at::tensor({1.f, 2.f, 3.f, 4.f, 5.f, 6.f}).reshape({3, 2});
  s.spatial_shape = {2, 3, 4};
  s.batch_size = 2;
  const at::Tensor bev = nn::height_compression(s);
  ASSERT_EQ(bev.sizes(), (at::IntArrayRef{2, 4, 3, 4}));
  // channel index = c * D + d
  EXPECT_EQ(bev[0][0][1][2].item<float>(), 1.f);  // c 0, d 0
  EXPECT_EQ(bev[0][2][1][2].item<float>(), 2.f);  // c 1, d 0
  EXPECT_EQ(bev[0][1][1][2].item<float>(), 3.f);  // c 0, d 1
  EXPECT_EQ(bev[0][3][1][2].item<float>(), 4.f);  // c 1, d 1
  EXPECT_EQ(bev[1][1][0][0].item<float>(), 5.f);
  EXPECT_EQ(bev.sum().item<float>(), 21.f);
}

TEST_F(DetectorPartsTest, MeanVfeAndHeightCompressionModules) {
  nn::MeanVFE vfe(nn::MeanVFEOptions(3));
  const at::Tensor voxels = at::tensor({1.f, 2.f, 3.f, 3.f, 4.f, 5.f, 0.f, 0.f, 0.f}).view({1, 3, 3});
  EXPECT_TRUE(at::allclose(vfe->forward(voxels, at::tensor({2}, at::kInt)), at::tensor({2.f, 3.f, 4.f}).view({1, 3})));
  STAL3D_EXPECT_THROWS_WITH(vfe->forward(at::zeros({1, 3, 4}), at::ones({1}, at::kInt)), "MeanVFE: voxels must be [V, P, 3]");
  nn::HeightCompression h(nn::HeightCompressionOptions(2, 2));
  EXPECT_EQ(h->output_channels(), 4);
  nn::SparseTensor s;
  s.indices = at::zeros({1, 4}, at::kInt);
  s.features = at::ones({1, 2});
  s.spatial_shape = {2, 3, 4};
  EXPECT_EQ(h->forward(s).sizes(), (at::IntArrayRef{1, 4, 3, 4}));
  s.spatial_shape = {3, 3, 4};
  STAL3D_EXPECT_THROWS_WITH(h->forward(s), "expected 2 channels over 2 z cells");
}

TEST_F(DetectorPartsTest, DaBevBackboneAndHeadShapes) {
  nn::BaseBEVBackbone bev(nn::BaseBEVBackboneOptions(256));
  EXPECT_EQ(bev->output_channels(), 512);
  std::set<std::string> names;
  for (const auto& p : bev->named_parameters()) names.insert(p.key());
  for (const char* n : {"blocks.0.1.weight", "blocks.0.2.weight", "blocks.1.16.weight", "deblocks.0.0.weight",
                        "deblocks.1.1.bias"})
    EXPECT_TRUE(names.count(n)) << n;
  bev->eval();
  nn::AnchorHeadSingle head(nn::AnchorHeadSingleOptions(512, {da_car()}, {188, 188}, kDaRange));
  EXPECT_EQ(head->num_anchors_per_location(), 2);
  torch::NoGradGuard no_grad;
  const at::Tensor features = bev->forward(at::randn({1, 256, 188, 188}));
  ASSERT_EQ(features.sizes(), (at::IntArrayRef{1, 512, 188, 188}));
  const nn::AnchorHeadOutput out = head->forward(features);
  EXPECT_EQ(out.cls_preds.sizes(), (at::IntArrayRef{1, 70688, 1}));
  EXPECT_EQ(out.box_preds.sizes(), (at::IntArrayRef{1, 70688, 7}));
  EXPECT_EQ(out.dir_preds.sizes(), (at::IntArrayRef{1, 70688, 2}));
  EXPECT_EQ(out.cls_map.sizes(), (at::IntArrayRef{1, 2, 188, 188}));
  // Flattening follows the anchors: location (y, x) anchor a is row (y * W + x) * A + a.
  EXPECT_EQ(out.cls_preds[0][(5 * 188 + 7) * 2 + 1][0].item<float>(), out.cls_map[0][1][5][7].item<float>());
  EXPECT_NEAR(head->conv_cls->bias[0].item<double>(), -std::log(99.0), 1e-6);
  EXPECT_LT(head->conv_box->weight.std().item<double>(), 0.002);
  const at::Tensor boxes = head->decode(out);
  EXPECT_EQ(boxes.sizes(), (at::IntArrayRef{1, 70688, 7}));
  // Tiny initial residuals decode to about the anchors.
  EXPECT_TRUE(at::allclose(boxes[0].narrow(1, 0, 2), head->anchors.narrow(1, 0, 2), 0, 0.5));
}

TEST_F(DetectorPartsTest, BadConfigsAndInputs) {
  STAL3D_EXPECT_THROWS_WITH(nn::BaseBEVBackbone(nn::BaseBEVBackboneOptions(64).layer_strides({1})),
                            "must have the same non-zero length");
  nn::AnchorHeadSingle head(nn::AnchorHeadSingleOptions(16, {da_car()}, {8, 8}, kDaRange));
  STAL3D_EXPECT_THROWS_WITH(head->forward(at::zeros({1, 16, 8, 9})), "anchors were made for 8 x 8");
  STAL3D_EXPECT_THROWS_WITH(head->forward(at::zeros({1, 15, 8, 8})), "expected [B, 16, H, W]");
}

}  // namespace
}  // namespace stal3d::test
