#include "stal3d/report/student_t.h"

#include <c10/util/Exception.h>

#include <cmath>

namespace stal3d::report {

double student_t_two_sided_coverage(double t, int64_t df) {
  TORCH_CHECK(df >= 1, "student t: degrees of freedom must be >= 1, got ", df);
  TORCH_CHECK(t >= 0 && std::isfinite(t), "student t: t must be finite and >= 0, got ", t);
  const double theta = std::atan(t / std::sqrt(static_cast<double>(df)));
  const double s = std::sin(theta), c2 = std::cos(theta) * std::cos(theta);
  // The finite series of A&S 26.7.3 (odd df) and 26.7.4 (even df): each term is the last times
  // cos^2(theta) (k - 1) / k, k running over the even (odd df) or odd (even df) integers.
  double term = 1, sum = 1;
  const bool odd = df % 2 == 1;
  for (int64_t k = odd ? 2 : 1; k <= df - 2; k += 2) {
    term *= c2 * static_cast<double>(k) / static_cast<double>(k + 1);
    sum += term;
  }
  if (!odd) return s * sum;
  const double pi = std::acos(-1.0);
  return df == 1 ? 2 * theta / pi : 2 / pi * (theta + s * std::cos(theta) * sum);
}

double student_t_critical(double coverage, int64_t df) {
  TORCH_CHECK(coverage > 0 && coverage < 1, "student t: coverage must lie in (0, 1), got ", coverage);
  // The coverage rises monotonically in t; bracket, then bisect to machine precision.
  double lo = 0, hi = 1;
  while (student_t_two_sided_coverage(hi, df) < coverage) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = (lo + hi) / 2;
    (student_t_two_sided_coverage(mid, df) < coverage ? lo : hi) = mid;
  }
  return (lo + hi) / 2;
}

}  // namespace stal3d::report
