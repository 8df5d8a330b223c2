#include "stal3d/eval/closed_gap.h"

#include <c10/util/Exception.h>

#include <cmath>

namespace stal3d::eval {

double closed_gap(double ap_model, double ap_source_only, double ap_oracle) {
  TORCH_CHECK(std::isfinite(ap_model) && std::isfinite(ap_source_only) && std::isfinite(ap_oracle),
              "closed_gap: APs must be finite, got model ", ap_model, ", source-only ",
              ap_source_only, ", oracle ", ap_oracle);
  const double gap = ap_oracle - ap_source_only;
  TORCH_CHECK(gap != 0.0, "closed_gap: oracle AP equals source-only AP (", ap_oracle,
              "), so there is no gap to close");
  return 100.0 * (ap_model - ap_source_only) / gap;
}

}  // namespace stal3d::eval
