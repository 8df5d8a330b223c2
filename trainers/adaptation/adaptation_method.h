#pragma once
// An adaptation method as a part of Stage II: what it trains, what it keeps in the checkpoint,
// what it does around each domain pass and what loss it adds. The Trainer holds a list of them
// (built from the adapt config by make_adaptation_methods) and calls every entry at the same
// points; BS-AL / F_AL / RG_AL (the adversarial module), DSNorm and SFM are entries.
//
// A method exists for the whole run (Stage I too), so its parameters are in both stages'
// optimizers and its module in every checkpoint; it acts only once start_adaptation() was called.

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "stal3d/modules/detectors/detector.h"
#include "stal3d/modules/losses/loss_composer.h"
#include "stal3d/trainers/distributed/replicas.h"

namespace stal3d::trainers {

// One domain's forward in Stage II, as a method sees it.
struct DomainPass {
  const nn::Batch& batch;
  const nn::DetectorOutput& output;  // what the detector gives the methods: BEV map, logits, anchors
  bool target = false;   // the batch is from the target domain
  double progress = 0;   // share of the stage's steps done, in [0, 1]
};

// A method's contribution to a pass: an unweighted loss, which joins the detector's weighed by the
// stage's loss composer (undefined: none), and values logged under the pass's prefix ("src/",
// "tgt/"), as micro-batch means. The loss itself is logged as it enters the total, weighed, under
// loss_name (empty: not logged), so that it reads on the same scale as the detection terms.
struct MethodLoss {
  at::Tensor loss;
  std::map<std::string, double> logged;
  std::string loss_name;
};

class AdaptationMethod {
 public:
  virtual ~AdaptationMethod() = default;

  // Its name in checkpoints and messages.
  virtual std::string name() const = 0;

  // Trained with the detector by the same optimizer; broadcast from rank 0 with the weights.
  virtual std::vector<at::Tensor> parameters() const { return {}; }
  virtual std::vector<at::Tensor> buffers() const { return {}; }
  // Saved as "module/<name>" in every checkpoint (null: none).
  virtual torch::nn::Module* module() { return nullptr; }
  // Named tensors saved with the checkpoint and given back after a resume (names unique over all
  // methods).
  virtual std::map<std::string, at::Tensor> checkpoint_tensors() const { return {}; }
  virtual void restore_tensors(const std::map<std::string, at::Tensor>& /*tensors*/) {}
  // Running statistics averaged over the ranks before labelling, evaluation and checkpoints.
  virtual void average_statistics(const Replicas& /*replicas*/) {}

  // Stage II begins from the model's current weights (the Stage-I weights, or before a resume
  // reads its checkpoint), with the stage's loss weights, which a method may adjust.
  virtual void start_adaptation(nn::Detector& /*model*/, nn::LossComposer& /*losses*/) {}
  // A pseudo-label round was merged: the target labels the next epochs train on changed. (A
  // resume restores the round without this call: the method's checkpoint tensors carry its state.)
  virtual void on_round(int64_t /*round*/) {}
  // The data that comes next is from the target (true) or the source domain.
  virtual void set_domain(bool /*target*/) {}
  virtual void train() {}
  virtual MethodLoss loss(const DomainPass& /*pass*/) { return {}; }
  // Around a checkpoint write.
  virtual void before_save() {}
  virtual void after_save() {}
};

using AdaptationMethods = std::vector<std::unique_ptr<AdaptationMethod>>;

}  // namespace stal3d::trainers
