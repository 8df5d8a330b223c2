#include "stal3d/modules/losses/loss_terms.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {
namespace {

DomainLossTerms domain_sum(const SampleLosses& s, const at::Tensor& in_domain) {
  const at::Tensor w = in_domain.to(s.cls.scalar_type());
  return {(s.cls * w).sum(), (s.loc * w.unsqueeze(1)).sum(0), (s.dir * w).sum(), (s.iou * w).sum()};
}

}  // namespace

DetectorLosses split_by_domain(const SampleLosses& samples, const at::Tensor& is_target) {
  const int64_t b = samples.cls.size(0);
  TORCH_CHECK(samples.loc.dim() == 2 && samples.loc.size(0) == b && samples.dir.size(0) == b &&
                  samples.iou.size(0) == b,
              "split_by_domain: every term needs one row per sample (", b, ")");
  const at::Tensor target = is_target.defined() ? is_target.to(at::kBool).view({b}) : at::zeros({b}, at::kBool);
  return {domain_sum(samples, ~target), domain_sum(samples, target)};
}

}  // namespace stal3d::nn
