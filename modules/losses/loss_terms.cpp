#include "stal3d/modules/losses/loss_terms.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {
namespace {

// Rows [B] or [B, 7] summed over the samples where `w` is 1; undefined stays undefined.
at::Tensor rows_sum(const at::Tensor& rows, const at::Tensor& w) {
  if (!rows.defined()) return {};
  return rows.dim() == 2 ? (rows * w.unsqueeze(1)).sum(0) : (rows * w).sum();
}

DomainLossTerms domain_sum(const SampleLosses& s, const at::Tensor& in_domain) {
  const at::Tensor w = in_domain.to(s.cls.scalar_type());
  return {rows_sum(s.cls, w),       rows_sum(s.loc, w),        rows_sum(s.dir, w),          rows_sum(s.iou, w),
          rows_sum(s.point_cls, w), rows_sum(s.refine_loc, w), rows_sum(s.refine_corner, w)};
}

bool has_rows(const at::Tensor& t, int64_t b, int64_t dim) {
  return !t.defined() || (t.dim() == dim && t.size(0) == b && (dim == 1 || t.size(1) == 7));
}

}  // namespace

DetectorLosses split_by_domain(const SampleLosses& samples, const at::Tensor& is_target) {
  const int64_t b = samples.cls.size(0);
  TORCH_CHECK(samples.loc.dim() == 2 && samples.loc.size(0) == b && samples.dir.size(0) == b &&
                  samples.iou.size(0) == b && has_rows(samples.point_cls, b, 1) &&
                  has_rows(samples.refine_loc, b, 2) && has_rows(samples.refine_corner, b, 1),
              "split_by_domain: every term needs one row per sample (", b, ")");
  const at::Tensor target = is_target.defined() ? is_target.to(at::kBool).view({b}) : at::zeros({b}, at::kBool);
  return {domain_sum(samples, ~target), domain_sum(samples, target)};
}

}  // namespace stal3d::nn
