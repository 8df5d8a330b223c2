#pragma once
// STAL3D's Background-Suppression Adversarial Learning (BS-AL, paper Sec. III-C): the BEV map goes
// through the gradient reversal layer into a per-location domain classifier trained with BCE
// (source = 1, target = 0); each location's BCE is weighted (FRS top-k, uniform, or channel
// attention) and normalised, L_rs = sum(w * L_adv) / Z, on both domains.
//
// Normalisation is per domain: L = sum_d sum_{b in d} w l / Z_d. The result does not depend on
// whether the trainer forwards source and target in one batch or (with DSNorm) in two, and each
// domain gets the same share of the loss whatever its weight mass.
//   weight_sum (default): Z_d = sum of the domain's weights, i.e. a weighted mean of the BCE. The
//     paper writes a plain sum, whose scale grows with the BEV size (188 x 188 in the DA model),
//     with k and with the detector's confidence (S rises during training); the weighted mean keeps
//     L_rs at the scale of one BCE (ln 2 per domain for a chance classifier), so the paper's
//     total-loss weight 1.0 stays meaningful for any grid.
//   locations: Z_d = number of the domain's locations (B_d H W): mean over all locations, zeros
//     included; the scale still depends on k and on S.
//   none: Z_d = 1, the paper's plain sum.
//
// The same module holds RG_AL (space = kRegressor, regressor_alignment.h): the adversary is then a
// box regressor behind the GRL instead of a domain classifier, and the loss is the regression
// disparity discrepancy of Table 5's "+ RG_AL" row; the weighting and normaliser do not apply.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include "stal3d/modules/adversarial/domain_classifier.h"
#include "stal3d/modules/adversarial/gradient_reversal.h"
#include "stal3d/modules/adversarial/regressor_alignment.h"

namespace stal3d::nn {

enum class AlignmentWeighting {
  kFrs,               // BS-AL: top-k Feature Richness Score, the rest 0
  kUniform,           // the plain adversarial loss (ablation "AL")
  kChannelAttention,  // ablation "CA": 1 + beta * mean |channel|
};
enum class AlignmentNormaliser { kWeightSum, kLocations, kNone };
// What is aligned: the BEV features (F_AL, BS-AL: a domain classifier) or the box regressor (RG_AL).
enum class AlignmentSpace { kFeatures, kRegressor };

struct AdversarialAlignmentOptions {
  /* implicit */ AdversarialAlignmentOptions(DomainClassifierOptions classifier) : classifier_(std::move(classifier)) {}
  TORCH_ARG(AlignmentWeighting, weighting) = AlignmentWeighting::kFrs;
  TORCH_ARG(double, topk) = 0.2;  // fraction of locations kept per sample (kFrs)
  TORCH_ARG(double, beta) = 2.0;  // kChannelAttention
  TORCH_ARG(AlignmentNormaliser, normaliser) = AlignmentNormaliser::kWeightSum;
  TORCH_ARG(DomainClassifierOptions, classifier);
  TORCH_ARG(AlignmentSpace, space) = AlignmentSpace::kFeatures;
  // kRegressor: the adversarial regressor; its in_channels are taken from the classifier options
  // (the BEV channels), so they are stated once.
  TORCH_ARG(RegressorAlignmentOptions, regressor) = RegressorAlignmentOptions{};
  TORCH_ARG(GrlScheduleOptions, grl) = GrlScheduleOptions{};
};

// Throws naming the field for values out of range (topk in [0, 1], beta >= 0, classifier and GRL
// options).
void validate(const AdversarialAlignmentOptions& options);

// What the detector gives the alignment. kFeatures reads the BEV map and (FRS) the class map;
// kRegressor also the anchor head's flattened outputs and its anchors.
struct AlignmentInputs {
  at::Tensor spatial_features_2d;  // [B, C, H, W]
  at::Tensor cls_map;              // [B, A * num_class, H, W] raw logits
  at::Tensor box_preds;            // [B, H * W * A, 7] main regressor residuals
  at::Tensor cls_preds;            // [B, H * W * A, num_class] logits
  at::Tensor anchors;              // [H * W * A, 7]
  at::Tensor is_target;            // [B] bool
  double progress = 0;             // in [0, 1], drives the GRL schedule
};

struct AlignmentOutput {
  at::Tensor loss;             // scalar = source_loss + target_loss, unweighted (nn::LossComposer weighs it)
  at::Tensor source_loss;      // scalar; 0 when the batch holds no sample of that domain
  at::Tensor target_loss;
  // kFeatures: fraction of all B H W locations on the right side (logit > 0 <=> source), a scalar.
  at::Tensor domain_accuracy;
  at::Tensor weights;          // kFeatures: [B, H, W] per-location weights before normalisation (detached)
  at::Tensor logits;           // kFeatures: [B, H, W] domain logits
  // kRegressor: mean 1 - GIoU between h and h' per domain (detached scalars; 0 without samples).
  at::Tensor source_disparity, target_disparity;
  double lambda = 0;           // the GRL lambda of this step
};

//   AdversarialAlignment align(AdversarialAlignmentOptions(DomainClassifierOptions(512)));
//   AlignmentOutput a = align->forward(out.spatial_features_2d, out.cls_map, batch.is_target, progress);
//   (out.losses.total() + a.loss).backward();
class AdversarialAlignmentImpl : public torch::nn::Cloneable<AdversarialAlignmentImpl> {
 public:
  explicit AdversarialAlignmentImpl(AdversarialAlignmentOptions options) : options(std::move(options)) { reset(); }
  void reset() override;

  AlignmentOutput forward(const AlignmentInputs& inputs);
  // kFeatures only: spatial_features_2d [B, C, H, W]; cls_map [B, A * num_class, H, W] (read only
  // by kFrs, may be undefined otherwise); is_target [B] bool; progress in [0, 1].
  AlignmentOutput forward(const at::Tensor& spatial_features_2d, const at::Tensor& cls_map,
                          const at::Tensor& is_target, double progress);

  // The per-location weights of the configured variant, [B, H, W], detached.
  at::Tensor location_weights(const at::Tensor& spatial_features_2d, const at::Tensor& cls_map) const;

  AdversarialAlignmentOptions options;
  GradientReversal grl{nullptr};
  DomainClassifier classifier{nullptr};     // kFeatures
  AdversarialRegressor regressor{nullptr};  // kRegressor
};
TORCH_MODULE(AdversarialAlignment);

}  // namespace stal3d::nn
