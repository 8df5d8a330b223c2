#pragma once
// The one place where a detector's unweighted loss terms are weighed: the paper's lambdas of the
// detection terms, the regression code weights, and per domain the SRC/TAR weights of ST3D++ and
// the switches of STAL3D's Scale Filtering Module. The weights come from typed config; the
// detector itself applies none.
//
//   nn::LossComposer losses(cfg.model.loss_weights);
//   at::Tensor loss = losses.total(model->forward(batch).losses);

#include <ATen/core/Tensor.h>

#include <array>
#include <map>
#include <string>

#include "stal3d/modules/losses/loss_terms.h"

namespace stal3d::nn {

using CodeWeights = std::array<double, 7>;

// The Scale Filtering Module's regression mask: the size components (dx, dy, dz) off.
inline CodeWeights scale_filtered_code_weights() { return {1, 1, 1, 0, 0, 0, 1}; }

// The detection terms' weights (the model config's loss block). PV-RCNN's IoU-guided confidence
// is weighed by `iou` (rcnn_cls_weight), its keypoint segmentation by `point_cls`, its refinement
// residuals by `refine_reg` times `refine_code` and its corner loss by `refine_corner`.
struct DetectionLossWeights {
  double cls = 1.0, loc = 2.0, dir = 0.2, iou = 1.0;
  CodeWeights code{1, 1, 1, 1, 1, 1, 1};
  double point_cls = 1.0, refine_reg = 1.0, refine_corner = 1.0;
  CodeWeights refine_code{1, 1, 1, 1, 1, 1, 1};
};

// How one domain's terms enter the loss: an overall weight, the separate weights of the class,
// box (loc + dir) and IoU terms, and the SFM switches (classification on, regression mask).
// A detector's further terms follow the same switches: keypoint segmentation is classification
// (cls, cls_on), box refinement is box regression (box, code_mask, and no corner loss where the
// mask filters a size component: weigh_refinement_loss).
struct DomainLossWeights {
  double weight = 1.0;
  double cls = 1.0, box = 1.0, iou = 1.0;
  bool cls_on = true;
  CodeWeights code_mask{1, 1, 1, 1, 1, 1, 1};
};

struct WeightedLosses {
  at::Tensor cls, loc, dir, iou;  // scalars, as they enter the sum
  at::Tensor point, refine;       // PV-RCNN's keypoint and refinement terms; undefined for others
  at::Tensor total() const;
};

class LossComposer {
 public:
  explicit LossComposer(DetectionLossWeights detection = {}, DomainLossWeights source = {},
                        DomainLossWeights target = {});

  WeightedLosses weigh(const DomainLossTerms& terms, bool target) const;
  // Both domains' weighted terms summed.
  at::Tensor total(const DetectorLosses& losses) const;

  // An adaptation method's loss (BS-AL's L_rs: lambda_5) times the weight set for it (1 if none).
  void set_method_weight(const std::string& method, double weight);
  at::Tensor weigh_method(const std::string& method, const at::Tensor& loss) const;

  const DetectionLossWeights& detection() const { return detection_; }
  DomainLossWeights& domain(bool target) { return target ? target_ : source_; }
  const DomainLossWeights& domain(bool target) const { return target ? target_ : source_; }

 private:
  DetectionLossWeights detection_;
  DomainLossWeights source_, target_;
  std::map<std::string, double> method_weights_;
};

// Throws naming the field for a negative or non-finite weight.
void validate(const DetectionLossWeights& weights);

}  // namespace stal3d::nn
