#include "stal3d/modules/adversarial/adversarial_alignment.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <cmath>

#include "stal3d/modules/adversarial/feature_richness.h"

namespace stal3d::nn {

void validate(const AdversarialAlignmentOptions& o) {
  TORCH_CHECK(std::isfinite(o.topk()) && o.topk() >= 0 && o.topk() <= 1,
              "AdversarialAlignmentOptions: topk must be in [0, 1], got ", o.topk());
  TORCH_CHECK(std::isfinite(o.beta()) && o.beta() >= 0, "AdversarialAlignmentOptions: beta must be >= 0, got ",
              o.beta());
  validate(o.classifier());
  validate(o.grl());
  if (o.space() == AlignmentSpace::kRegressor) validate(o.regressor());
}

void AdversarialAlignmentImpl::reset() {
  validate(options);
  grl = register_module("grl", GradientReversal(GradientReversalOptions(grl_lambda(options.grl(), 0.0))));
  if (options.space() == AlignmentSpace::kFeatures) {
    classifier = register_module("classifier", DomainClassifier(options.classifier()));
  } else {
    RegressorAlignmentOptions r = options.regressor();
    r.in_channels(options.classifier().in_channels());
    regressor = register_module("regressor", AdversarialRegressor(r));
  }
}

at::Tensor AdversarialAlignmentImpl::location_weights(const at::Tensor& features, const at::Tensor& cls_map) const {
  const int64_t b = features.size(0), h = features.size(2), w = features.size(3);
  switch (options.weighting()) {
    case AlignmentWeighting::kFrs: {
      TORCH_CHECK(cls_map.defined() && cls_map.dim() == 4 && cls_map.size(0) == b && cls_map.size(2) == h &&
                      cls_map.size(3) == w,
                  "AdversarialAlignment: FRS weighting needs cls_map [", b, ", A * num_class, ", h, ", ", w,
                  "], got ", cls_map.defined() ? cls_map.sizes() : at::IntArrayRef{});
      const at::Tensor score = feature_richness(cls_map).to(features.scalar_type());
      return score * topk_location_mask(score, options.topk()).to(score.scalar_type());
    }
    case AlignmentWeighting::kUniform:
      return at::ones({b, h, w}, features.options().requires_grad(false));
    case AlignmentWeighting::kChannelAttention:
      return channel_attention(features, options.beta());
  }
  TORCH_CHECK(false, "AdversarialAlignment: unknown weighting");
}

namespace {

void check_inputs(const at::Tensor& features, const at::Tensor& is_target) {
  TORCH_CHECK(features.defined() && features.dim() == 4, "AdversarialAlignment: spatial_features_2d must be [B, C, H, W], got ",
              features.defined() ? features.sizes() : at::IntArrayRef{});
  const int64_t b = features.size(0);
  TORCH_CHECK(is_target.defined() && is_target.dim() == 1 && is_target.size(0) == b,
              "AdversarialAlignment: is_target must be [", b, "] (one flag per sample), got ",
              is_target.defined() ? is_target.sizes() : at::IntArrayRef{});
}

}  // namespace

AlignmentOutput AdversarialAlignmentImpl::forward(const AlignmentInputs& in) {
  if (options.space() == AlignmentSpace::kFeatures)
    return forward(in.spatial_features_2d, in.cls_map, in.is_target, in.progress);
  check_inputs(in.spatial_features_2d, in.is_target);
  AlignmentOutput out;
  out.lambda = grl_lambda(options.grl(), in.progress);
  grl->set_lambda(out.lambda);
  const at::Tensor adv = regressor->forward(grl->forward(in.spatial_features_2d));
  const RegressorDisparity d = regressor->disparity(adv, in.box_preds, in.cls_preds, in.anchors);
  const at::Tensor target = in.is_target.to(d.per_sample.device(), at::kBool);
  auto mean_over = [&](const at::Tensor& in_domain) {
    const at::Tensor sel = in_domain.to(d.per_sample.scalar_type());
    return (d.per_sample * sel).sum() / sel.sum().clamp_min(1.0);
  };
  const at::Tensor ds = mean_over(at::logical_not(target)), dt = mean_over(target);
  // -D = margin * d_s - d_t: h' agrees on source, disagrees on target; the GRL turns the sign for
  // the features below it.
  out.source_loss = ds * options.regressor().margin();
  out.target_loss = -dt;
  out.loss = out.source_loss + out.target_loss;
  out.source_disparity = ds.detach();
  out.target_disparity = dt.detach();
  return out;
}

AlignmentOutput AdversarialAlignmentImpl::forward(const at::Tensor& features, const at::Tensor& cls_map,
                                                  const at::Tensor& is_target, double progress) {
  TORCH_CHECK(options.space() == AlignmentSpace::kFeatures,
              "AdversarialAlignment: regressor alignment needs the anchor head's outputs (forward(AlignmentInputs))");
  check_inputs(features, is_target);
  const int64_t b = features.size(0), h = features.size(2), w = features.size(3);
  AlignmentOutput out;
  out.lambda = grl_lambda(options.grl(), progress);
  grl->set_lambda(out.lambda);
  out.logits = classifier->forward(grl->forward(features)).squeeze(1);  // [B, H, W]
  out.weights = location_weights(features, cls_map);

  const at::Tensor target = is_target.to(features.device(), at::kBool);
  const at::Tensor source_label = at::logical_not(target).to(out.logits.scalar_type()).view({b, 1, 1});
  const at::Tensor bce = at::binary_cross_entropy_with_logits(out.logits, source_label.expand_as(out.logits),
                                                              /*weight=*/{}, /*pos_weight=*/{}, at::Reduction::None);
  const at::Tensor weighted = (out.weights * bce).sum({1, 2});  // [B]
  auto part = [&](const at::Tensor& in_domain) {
    const at::Tensor sel = in_domain.to(weighted.scalar_type());
    const at::Tensor sum = (weighted * sel).sum();
    at::Tensor z;
    switch (options.normaliser()) {
      case AlignmentNormaliser::kWeightSum:
        // All-zero weights (k = 0 or no sample of the domain) give 0 / tiny = 0.
        z = (out.weights.sum({1, 2}) * sel).sum().clamp_min(1e-12);
        break;
      case AlignmentNormaliser::kLocations:
        z = (sel.sum() * static_cast<double>(h * w)).clamp_min(1.0);
        break;
      case AlignmentNormaliser::kNone:
        z = at::ones({}, sum.options());
        break;
    }
    return sum / z;
  };
  out.source_loss = part(at::logical_not(target));
  out.target_loss = part(target);
  out.loss = out.source_loss + out.target_loss;
  {
    const at::Tensor says_source = out.logits.detach() > 0;
    out.domain_accuracy = (says_source == at::logical_not(target).view({b, 1, 1})).to(at::kDouble).mean();
  }
  return out;
}

}  // namespace stal3d::nn
