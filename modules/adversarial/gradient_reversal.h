#pragma once
// The gradient reversal layer as a module, and the schedule of its lambda over training: fixed, or
// DANN's 2 / (1 + exp(-10 p)) - 1 (Ganin et al., JMLR 2016), which starts at 0 so the untrained
// domain classifier does not push noisy gradients into the backbone.

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

namespace stal3d::nn {

// DANN's schedule at training progress p in [0, 1]: 0 at p = 0, 0.99991 at p = 1.
double dann_lambda(double progress);

enum class GrlSchedule { kFixed, kDann };

struct GrlScheduleOptions {
  TORCH_ARG(GrlSchedule, schedule) = GrlSchedule::kFixed;
  // kFixed: the lambda used at every step; kDann: the factor in front of dann_lambda(p).
  TORCH_ARG(double, lambda) = 1.0;
};

// Throws unless lambda is finite and >= 0.
void validate(const GrlScheduleOptions& options);

// The lambda of the schedule at progress p in [0, 1].
double grl_lambda(const GrlScheduleOptions& options, double progress);

struct GradientReversalOptions {
  /* implicit */ GradientReversalOptions(double lambda = 1.0) : lambda_(lambda) {}
  TORCH_ARG(double, lambda);
};

//   GradientReversal grl(GradientReversalOptions(1.0));
//   grl->set_lambda(grl_lambda(schedule, progress));
//   at::Tensor logits = classifier->forward(grl->forward(features));
class GradientReversalImpl : public torch::nn::Cloneable<GradientReversalImpl> {
 public:
  explicit GradientReversalImpl(GradientReversalOptions options = {}) : options(options) { reset(); }
  void reset() override;
  void pretty_print(std::ostream& stream) const override;
  at::Tensor forward(const at::Tensor& x);

  void set_lambda(double lambda);
  double lambda() const { return options.lambda(); }

  GradientReversalOptions options;
};
TORCH_MODULE(GradientReversal);

}  // namespace stal3d::nn
