// BS-AL: the loss is the weighted per-location BCE (source = 1, target = 0) normalised per domain,
// the weights follow the configured variant, and through the GRL the backbone receives exactly the
// reversed gradient of the same network without it (the classifier's own gradient unchanged).
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/csrc/autograd/autograd.h>
#include <torch/nn/modules/conv.h>

#include <cmath>

#include "stal3d/modules/adversarial/adversarial_alignment.h"
#include "stal3d/modules/adversarial/feature_richness.h"
#include "support.h"

namespace stal3d::test {
namespace {

using AdversarialAlignment = SeededTest;

// is_target flags (at::tensor has no bool overload).
at::Tensor flags(std::vector<int64_t> v) { return at::tensor(v).to(at::kBool); }

nn::AdversarialAlignmentOptions small_options(int64_t channels) {
  nn::AdversarialAlignmentOptions o{nn::DomainClassifierOptions(channels).hidden_channels({6}).kernel_sizes({3, 1})};
  return o;
}

// Independent expectation: BCE written as softplus, per-domain sums over the given normaliser.
double expected_loss(const at::Tensor& logits, const at::Tensor& w, const std::vector<bool>& target,
                     nn::AlignmentNormaliser norm, double* source_part = nullptr, double* target_part = nullptr) {
  double parts[2] = {0, 0}, z[2] = {0, 0};
  for (size_t b = 0; b < target.size(); ++b) {
    const int d = target[b] ? 1 : 0;
    // label 1 (source): -log sigmoid(x) = softplus(-x); label 0: softplus(x).
    const at::Tensor l = target[b] ? at::softplus(logits[b].to(at::kDouble)) : at::softplus(-logits[b].to(at::kDouble));
    parts[d] += (w[b].to(at::kDouble) * l).sum().item<double>();
    z[d] += norm == nn::AlignmentNormaliser::kWeightSum ? w[b].sum().item<double>()
            : norm == nn::AlignmentNormaliser::kLocations ? static_cast<double>(w[b].numel())
                                                          : 0.0;
  }
  double total = 0;
  for (int d = 0; d < 2; ++d) {
    if (norm != nn::AlignmentNormaliser::kNone) parts[d] = z[d] > 0 ? parts[d] / z[d] : 0.0;
    total += parts[d];
  }
  if (source_part) *source_part = parts[0];
  if (target_part) *target_part = parts[1];
  return total;
}

TEST_F(AdversarialAlignment, LossIsNormalisedWeightedBcePerDomain) {
  const at::Tensor features = at::randn({3, 5, 6, 7});
  const at::Tensor cls_map = at::randn({3, 4, 6, 7});
  const at::Tensor is_target = flags({0, 1, 1});
  const std::vector<bool> target{false, true, true};
  for (const auto weighting : {nn::AlignmentWeighting::kFrs, nn::AlignmentWeighting::kUniform,
                               nn::AlignmentWeighting::kChannelAttention}) {
    for (const auto norm : {nn::AlignmentNormaliser::kWeightSum, nn::AlignmentNormaliser::kLocations,
                            nn::AlignmentNormaliser::kNone}) {
      nn::AdversarialAlignment align(small_options(5).weighting(weighting).normaliser(norm).topk(0.25).beta(4.0));
      const nn::AlignmentOutput out = align->forward(features, cls_map, is_target, 0.5);
      ASSERT_EQ(out.logits.sizes(), (at::IntArrayRef{3, 6, 7}));
      ASSERT_EQ(out.weights.sizes(), (at::IntArrayRef{3, 6, 7}));
      double src = 0, tgt = 0;
      const double expected = expected_loss(out.logits.detach(), out.weights, target, norm, &src, &tgt);
      EXPECT_NEAR(out.loss.item<double>(), expected, 1e-5 * (1 + expected)) << "unweighted: the composer weighs it";
      EXPECT_NEAR(out.source_loss.item<double>(), src, 1e-5 * (1 + src));
      EXPECT_NEAR(out.target_loss.item<double>(), tgt, 1e-5 * (1 + tgt));
    }
  }
}

TEST_F(AdversarialAlignment, WeightMapsOfTheVariants) {
  const at::Tensor features = at::randn({2, 5, 4, 5});
  const at::Tensor cls_map = at::randn({2, 6, 4, 5});
  const at::Tensor is_target = flags({0, 1});
  nn::AdversarialAlignment frs(small_options(5).topk(0.2));
  const at::Tensor w = frs->forward(features, cls_map, is_target, 0).weights;
  const at::Tensor score = at::sigmoid(std::get<0>(cls_map.max(1)));
  for (int64_t b = 0; b < 2; ++b) {
    EXPECT_EQ((w[b] > 0).sum().item<int64_t>(), 4) << "round(0.2 * 20) locations per sample";
    // The kept locations carry their own score, and no dropped one scores higher than a kept one.
    const at::Tensor kept = w[b] > 0;
    EXPECT_TRUE(at::allclose(w[b].masked_select(kept), score[b].masked_select(kept)));
    EXPECT_GE(score[b].masked_select(kept).min().item<double>(),
              score[b].masked_select(at::logical_not(kept)).max().item<double>());
  }
  nn::AdversarialAlignment uniform(small_options(5).weighting(nn::AlignmentWeighting::kUniform));
  EXPECT_TRUE(at::equal(uniform->forward(features, at::Tensor(), is_target, 0).weights, at::ones({2, 4, 5})));
  nn::AdversarialAlignment ca(small_options(5).weighting(nn::AlignmentWeighting::kChannelAttention).beta(2.0));
  EXPECT_TRUE(at::allclose(ca->forward(features, at::Tensor(), is_target, 0).weights, 1 + 2 * features.abs().mean(1)));
}

// With per-domain normalisation one mixed batch and two single-domain batches give the same loss
// (the trainer may forward the domains separately, e.g. with DSNorm).
TEST_F(AdversarialAlignment, MixedBatchEqualsSeparateDomainBatches) {
  const at::Tensor features = at::randn({4, 5, 6, 6});
  const at::Tensor cls_map = at::randn({4, 2, 6, 6});
  nn::AdversarialAlignment align(small_options(5));
  const at::Tensor is_target = flags({0, 0, 1, 1});
  const double mixed = align->forward(features, cls_map, is_target, 0).loss.item<double>();
  const double src = align->forward(features.narrow(0, 0, 2), cls_map.narrow(0, 0, 2), is_target.narrow(0, 0, 2), 0)
                         .loss.item<double>();
  const double tgt = align->forward(features.narrow(0, 2, 2), cls_map.narrow(0, 2, 2), is_target.narrow(0, 2, 2), 0)
                         .loss.item<double>();
  EXPECT_NEAR(mixed, src + tgt, 1e-5);
}

TEST_F(AdversarialAlignment, BackboneGradientIsReversedClassifierGradientUnchanged) {
  for (const double lambda : {1.0, 0.3}) {
    torch::nn::Conv2d backbone(torch::nn::Conv2dOptions(3, 5, 3).padding(1));
    nn::AdversarialAlignmentOptions o = small_options(5).weighting(nn::AlignmentWeighting::kUniform);
    o.grl(nn::GrlScheduleOptions().lambda(lambda));
    nn::AdversarialAlignment align(o);
    const at::Tensor x = at::randn({2, 3, 5, 5});
    const at::Tensor is_target = flags({0, 1});
    std::vector<at::Tensor> params = backbone->parameters();
    const size_t nb = params.size();
    for (const auto& p : align->classifier->parameters()) params.push_back(p);

    const nn::AlignmentOutput out = align->forward(backbone->forward(x), at::Tensor(), is_target, 0.0);
    EXPECT_EQ(out.lambda, lambda);
    const auto with_grl = torch::autograd::grad({out.loss}, params);

    // The same network without the GRL and the loss written out: BCE, source 1, target 0, means.
    const at::Tensor logits = align->classifier->forward(backbone->forward(x)).squeeze(1);
    const at::Tensor plain = at::softplus(-logits[0]).mean() + at::softplus(logits[1]).mean();
    EXPECT_NEAR(plain.item<double>(), out.loss.item<double>(), 1e-6);
    const auto without = torch::autograd::grad({plain}, params);

    double dot = 0;
    for (size_t i = 0; i < params.size(); ++i) {
      if (i < nb) {
        EXPECT_TRUE(at::allclose(with_grl[i], -lambda * without[i], 1e-5, 1e-7)) << "backbone parameter " << i;
        dot += (with_grl[i] * without[i]).sum().item<double>();
      } else {
        EXPECT_TRUE(at::allclose(with_grl[i], without[i], 1e-5, 1e-7)) << "classifier parameter " << i - nb;
      }
    }
    EXPECT_LT(dot, 0) << "the backbone must be pushed against the classifier";
  }
}

TEST_F(AdversarialAlignment, DannScheduleAndAccuracy) {
  nn::AdversarialAlignmentOptions o = small_options(5);
  o.grl(nn::GrlScheduleOptions().schedule(nn::GrlSchedule::kDann).lambda(1.0));
  nn::AdversarialAlignment align(o);
  const at::Tensor f = at::randn({2, 5, 3, 3}), c = at::randn({2, 2, 3, 3});
  const at::Tensor is_target = flags({1, 0});
  EXPECT_EQ(align->forward(f, c, is_target, 0.0).lambda, 0.0);
  const nn::AlignmentOutput out = align->forward(f, c, is_target, 0.4);
  EXPECT_DOUBLE_EQ(out.lambda, nn::dann_lambda(0.4));
  EXPECT_DOUBLE_EQ(align->grl->lambda(), nn::dann_lambda(0.4));
  const double right = (out.logits[0] <= 0).sum().item<double>() + (out.logits[1] > 0).sum().item<double>();
  EXPECT_DOUBLE_EQ(out.domain_accuracy.item<double>(), right / 18.0);
}

TEST_F(AdversarialAlignment, ZeroWeightsGiveZeroLossAndBadInputsThrow) {
  nn::AdversarialAlignment align(small_options(5).topk(0.0));
  const at::Tensor f = at::randn({2, 5, 3, 3}), c = at::randn({2, 2, 3, 3});
  const nn::AlignmentOutput out = align->forward(f, c, flags({0, 1}), 0.0);
  EXPECT_EQ(out.loss.item<double>(), 0.0);
  EXPECT_TRUE(std::isfinite(out.loss.item<double>()));
  nn::AdversarialAlignment frs(small_options(5));
  STAL3D_EXPECT_THROWS_WITH(frs->forward(f, at::Tensor(), flags({0, 1}), 0.0),
                            "FRS weighting needs cls_map");
  STAL3D_EXPECT_THROWS_WITH(frs->forward(f, c, flags({0}), 0.0), "is_target must be [2]");
  STAL3D_EXPECT_THROWS_WITH(frs->forward(f, c, flags({0, 1}), 1.5), "progress must be in [0, 1]");
  STAL3D_EXPECT_THROWS_WITH(nn::AdversarialAlignment(small_options(5).topk(1.2)), "topk must be in [0, 1], got 1.2");
  STAL3D_EXPECT_THROWS_WITH(nn::DomainClassifier(nn::DomainClassifierOptions(5).hidden_channels({4}).kernel_sizes({3})),
                            "kernel_sizes needs 2 entries");
  STAL3D_EXPECT_THROWS_WITH(nn::DomainClassifier(nn::DomainClassifierOptions(5).hidden_channels({4}).kernel_sizes({2, 1})),
                            "kernel_sizes[0] must be odd");
}

}  // namespace
}  // namespace stal3d::test
