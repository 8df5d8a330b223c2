// Background suppression weights: the Feature Richness Score, the per-sample top-k mask (exact
// selection on hand-made maps, ties, k = 0 and 1, samples independent, against a brute-force
// reference) and the channel attention of the ablation.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "stal3d/modules/adversarial/feature_richness.h"
#include "support.h"

namespace stal3d::test {
namespace {

using FeatureRichness = SeededTest;

double sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

TEST_F(FeatureRichness, MaxSigmoidOverAnchorClassLogitsDetached) {
  // [1, 3, 1, 2]: location 0 has logits (-1, 2, 0.5), location 1 (-3, -4, -0.25).
  const at::Tensor logits =
      at::tensor({-1.0, -3.0, 2.0, -4.0, 0.5, -0.25}, at::kDouble).view({1, 3, 1, 2}).requires_grad_(true);
  const at::Tensor s = nn::feature_richness(logits);
  ASSERT_EQ(s.sizes(), (at::IntArrayRef{1, 1, 2}));
  EXPECT_FALSE(s.requires_grad());
  EXPECT_NEAR(s[0][0][0].item<double>(), sigmoid(2.0), 1e-15);
  EXPECT_NEAR(s[0][0][1].item<double>(), sigmoid(-0.25), 1e-15);
  // Against the definition on a random map: max over channels of the sigmoid.
  const at::Tensor r = at::randn({2, 6, 4, 5});
  EXPECT_TRUE(at::allclose(nn::feature_richness(r), std::get<0>(at::sigmoid(r).max(1))));
}

TEST_F(FeatureRichness, TopkExactMaskOnHandMadeMap) {
  // 2 x 3 map, scores by location: order of rank 4 > 2 > 5 > 0 > 3 > 1.
  const at::Tensor s = at::tensor({0.3, 0.1, 0.8, 0.2, 0.9, 0.5}).view({1, 2, 3});
  auto mask_of = [&](double k) {
    const at::Tensor m = nn::topk_location_mask(s, k).view(-1);
    std::vector<int> v;
    for (int i = 0; i < 6; ++i) v.push_back(m[i].item<bool>());
    return v;
  };
  EXPECT_EQ(mask_of(0.5), (std::vector<int>{0, 0, 1, 0, 1, 1}));   // 3 locations
  EXPECT_EQ(mask_of(0.2), (std::vector<int>{0, 0, 0, 0, 1, 0}));   // round(1.2) = 1
  EXPECT_EQ(mask_of(0.25), (std::vector<int>{0, 0, 1, 0, 1, 0}));  // round(1.5) = 2 (half away from 0)
  EXPECT_EQ(mask_of(0.0), (std::vector<int>(6, 0)));
  EXPECT_EQ(mask_of(1.0), (std::vector<int>(6, 1)));
  EXPECT_EQ(mask_of(0.01), (std::vector<int>{0, 0, 0, 0, 1, 0})) << "k > 0 keeps at least one location";
}

TEST_F(FeatureRichness, TopkCountRounding) {
  EXPECT_EQ(nn::topk_count(0.2, 250), 50) << "0.2 * 250 = 50.000000000000007 must not become 51";
  EXPECT_EQ(nn::topk_count(0.2, 256), 51);
  EXPECT_EQ(nn::topk_count(0.05, 35344), 1767);
  EXPECT_EQ(nn::topk_count(0.0, 100), 0);
  EXPECT_EQ(nn::topk_count(1.0, 100), 100);
  STAL3D_EXPECT_THROWS_WITH(nn::topk_count(1.5, 10), "k must be in [0, 1], got 1.5");
}

TEST_F(FeatureRichness, TiesBreakByLowerIndex) {
  // Every location ties: the first n locations in row-major order win.
  const at::Tensor flat = at::full({1, 3, 4}, 0.5);
  const at::Tensor m = nn::topk_location_mask(flat, 0.25).view(-1);  // round(3) = 3
  for (int i = 0; i < 12; ++i) EXPECT_EQ(m[i].item<bool>(), i < 3) << i;
  // A tie at the boundary: 0.9 wins, then of the three 0.7s the two lowest indices.
  const at::Tensor s = at::tensor({0.7, 0.1, 0.7, 0.9, 0.7, 0.1}).view({1, 2, 3});
  const at::Tensor m2 = nn::topk_location_mask(s, 0.5).view(-1);
  const std::vector<bool> expected{true, false, true, true, false, false};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(m2[i].item<bool>(), expected[i]) << i;
}

// Brute force: rank every location by (score desc, index asc) with a full sort.
at::Tensor reference_mask(const at::Tensor& score, double k) {
  const int64_t b = score.size(0), n = score.size(1) * score.size(2);
  const int64_t keep = nn::topk_count(k, n);
  at::Tensor out = at::zeros({b, n}, at::kBool);
  for (int64_t i = 0; i < b; ++i) {
    std::vector<std::pair<double, int64_t>> v;
    for (int64_t j = 0; j < n; ++j) v.emplace_back(-score[i].view(-1)[j].item<double>(), j);
    std::sort(v.begin(), v.end());
    for (int64_t j = 0; j < keep; ++j) out[i][v[j].second] = true;
  }
  return out.view(score.sizes());
}

TEST_F(FeatureRichness, PerSampleIndependentAndMatchesBruteForce) {
  // Quantised scores: many ties.
  const at::Tensor s = at::floor(at::rand({3, 7, 9}) * 10) / 10;
  for (const double k : {0.05, 0.1, 0.2, 0.25, 0.5}) {
    const at::Tensor m = nn::topk_location_mask(s, k);
    EXPECT_TRUE(at::equal(m, reference_mask(s, k))) << "k " << k;
    for (int64_t i = 0; i < 3; ++i) {
      EXPECT_TRUE(at::equal(m[i], nn::topk_location_mask(s.narrow(0, i, 1), k)[0])) << "sample " << i;
      EXPECT_EQ(m[i].sum().item<int64_t>(), nn::topk_count(k, 63));
    }
  }
  // Scaling one sample's scores leaves the others' masks unchanged.
  at::Tensor s2 = s.clone();
  s2[1] = s2[1] * 0.01;
  EXPECT_TRUE(at::equal(nn::topk_location_mask(s2, 0.2)[0], nn::topk_location_mask(s, 0.2)[0]));
  EXPECT_TRUE(at::equal(nn::topk_location_mask(s2, 0.2)[2], nn::topk_location_mask(s, 0.2)[2]));
}

TEST_F(FeatureRichness, ChannelAttention) {
  // Location 0: channels (1, -3) -> mean |.| 2; location 1: (0, 0.5) -> 0.25.
  const at::Tensor f = at::tensor({1.0, 0.0, -3.0, 0.5}, at::kDouble).view({1, 2, 1, 2}).requires_grad_(true);
  const at::Tensor a = nn::channel_attention(f, 4.0);
  EXPECT_FALSE(a.requires_grad());
  EXPECT_DOUBLE_EQ(a[0][0][0].item<double>(), 1 + 4 * 2.0);
  EXPECT_DOUBLE_EQ(a[0][0][1].item<double>(), 1 + 4 * 0.25);
  EXPECT_TRUE(at::equal(nn::channel_attention(f, 0.0), at::ones({1, 1, 2}, at::kDouble)));
}

TEST_F(FeatureRichness, RejectsBadShapes) {
  STAL3D_EXPECT_THROWS_WITH(nn::feature_richness(at::zeros({2, 3, 4})), "cls_map must be [B, A * num_class, H, W]");
  STAL3D_EXPECT_THROWS_WITH(nn::topk_location_mask(at::zeros({2, 3}), 0.2), "score must be [B, H, W]");
  STAL3D_EXPECT_THROWS_WITH(nn::topk_location_mask(at::full({1, 2, 2}, NAN), 0.2), "score contains NaN");
}

}  // namespace
}  // namespace stal3d::test
