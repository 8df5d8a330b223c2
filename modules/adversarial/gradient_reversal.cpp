#include "stal3d/modules/adversarial/gradient_reversal.h"

#include <c10/util/Exception.h>

#include <cmath>
#include <ostream>

#include "stal3d/ops/grad_reverse.h"

namespace stal3d::nn {

double dann_lambda(double progress) {
  TORCH_CHECK(std::isfinite(progress) && progress >= 0 && progress <= 1,
              "dann_lambda: training progress must be in [0, 1], got ", progress);
  return 2.0 / (1.0 + std::exp(-10.0 * progress)) - 1.0;
}

void validate(const GrlScheduleOptions& options) {
  TORCH_CHECK(std::isfinite(options.lambda()) && options.lambda() >= 0,
              "GrlScheduleOptions: lambda must be finite and >= 0, got ", options.lambda());
}

double grl_lambda(const GrlScheduleOptions& options, double progress) {
  validate(options);
  TORCH_CHECK(std::isfinite(progress) && progress >= 0 && progress <= 1,
              "grl_lambda: training progress must be in [0, 1], got ", progress);
  return options.schedule() == GrlSchedule::kDann ? options.lambda() * dann_lambda(progress) : options.lambda();
}

void GradientReversalImpl::reset() { set_lambda(options.lambda()); }

void GradientReversalImpl::set_lambda(double lambda) {
  TORCH_CHECK(std::isfinite(lambda) && lambda >= 0, "GradientReversal: lambda must be finite and >= 0, got ", lambda);
  options.lambda(lambda);
}

void GradientReversalImpl::pretty_print(std::ostream& stream) const {
  stream << "stal3d::nn::GradientReversal(lambda=" << options.lambda() << ")";
}

at::Tensor GradientReversalImpl::forward(const at::Tensor& x) { return ops::grad_reverse(x, options.lambda()); }

}  // namespace stal3d::nn
