#pragma once
// What the Trainer, evaluation, inference and pseudo-labelling know of a detector: a module that
// maps a Batch to unweighted loss terms per domain (training) or per-frame predictions (eval),
// and shows the BEV map and the anchor class logits the adversarial parts read. SECOND-IoU is one;
// nn::make_detector builds one by the model config's "detector" name.

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <memory>
#include <string>
#include <vector>

#include "stal3d/modules/detectors/batch.h"
#include "stal3d/modules/detectors/post_processing.h"
#include "stal3d/modules/detectors/stage_times.h"
#include "stal3d/modules/losses/loss_terms.h"

namespace stal3d::nn {

struct DetectorOutput {
  DetectorLosses losses;                       // training mode: unweighted, per domain
  std::vector<FramePredictions> predictions;   // eval mode
  at::Tensor spatial_features_2d;              // [B, C, H, W] BEV features
  at::Tensor cls_map;                          // [B, A * num_class, H, W] raw anchor class logits
  at::Tensor cls_preds;                        // [B, H * W * A, num_class] the same logits, per anchor
  at::Tensor box_preds;                        // [B, H * W * A, 7] box residuals (RG_AL reads them)
  at::Tensor anchors;                          // [H * W * A, 7] the anchors box_preds are residuals of
};

class DetectorImpl : public torch::nn::Module {
 public:
  virtual DetectorOutput forward(const Batch& batch) = 0;
  // The class names in label order (label 1 is the first).
  virtual std::vector<std::string> class_names() const = 0;

  // Set to record per-stage forward / backward times (benchmarks, the CLI's timing); null = off.
  std::shared_ptr<StageTimes> stage_times;

 protected:
  explicit DetectorImpl(std::string name) : torch::nn::Module(std::move(name)) {}
};
TORCH_MODULE(Detector);

// A concrete holder (nn::SecondIoU) seen through the interface; shares the module.
template <typename Impl>
Detector as_detector(const torch::nn::ModuleHolder<Impl>& holder) {
  return Detector(std::static_pointer_cast<DetectorImpl>(holder.ptr()));
}

}  // namespace stal3d::nn
