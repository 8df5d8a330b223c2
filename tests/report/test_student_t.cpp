// Student's t for the paired t verdict: closed forms at 1 and 2 degrees of freedom, the printed
// table's quantiles, the normal limit, and the coverage against a numerical integral of the density.
#include <gtest/gtest.h>

#include <cmath>

#include "stal3d/report/student_t.h"
#include "support.h"

namespace stal3d::test {
namespace {

TEST(StudentT, CriticalValuesMatchTheClosedFormsAndTheTable) {
  const double pi = std::acos(-1.0);
  // df 1 is Cauchy: P(|T| <= t) = 2 atan(t) / pi, so t = tan(0.45 pi) for 0.90.
  EXPECT_NEAR(report::student_t_critical(0.90, 1), std::tan(0.45 * pi), 1e-9);
  // df 2: P(|T| <= t) = t / sqrt(2 + t^2), so t^2 = 2 * 0.81 / 0.19.
  EXPECT_NEAR(report::student_t_critical(0.90, 2), std::sqrt(2 * 0.81 / 0.19), 1e-9);
  // The printed table's one-sided 95 % quantiles (t_{0.95, df}).
  EXPECT_NEAR(report::student_t_critical(0.90, 3), 2.3534, 5e-5);
  EXPECT_NEAR(report::student_t_critical(0.90, 8), 1.8595, 5e-5);
  EXPECT_NEAR(report::student_t_critical(0.90, 30), 1.6973, 5e-5);
  EXPECT_NEAR(report::student_t_critical(0.95, 4), 2.7764, 5e-5);
  // Many degrees of freedom: the normal's 1.6449.
  EXPECT_NEAR(report::student_t_critical(0.90, 100000), 1.6449, 1e-3);
}

TEST(StudentT, CoverageIsTheIntegralOfTheDensity) {
  for (int64_t df : {1, 2, 5, 6, 11}) {
    const double v = static_cast<double>(df);
    const double norm = std::exp(std::lgamma((v + 1) / 2) - std::lgamma(v / 2)) / std::sqrt(v * std::acos(-1.0));
    const double t = 1.3;
    // Simpson's rule on [0, t], doubled for the two sides.
    const int n = 2000;
    double sum = 0;
    for (int i = 0; i <= n; ++i) {
      const double x = t * i / n;
      const double f = norm * std::pow(1 + x * x / v, -(v + 1) / 2);
      sum += f * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
    }
    EXPECT_NEAR(report::student_t_two_sided_coverage(t, df), 2 * sum * t / n / 3, 1e-9) << "df " << df;
  }
  EXPECT_EQ(report::student_t_two_sided_coverage(0, 4), 0);
}

TEST(StudentT, BadArgumentsAreRefused) {
  STAL3D_EXPECT_THROWS_WITH(report::student_t_critical(0.9, 0), "degrees of freedom must be >= 1, got 0");
  STAL3D_EXPECT_THROWS_WITH(report::student_t_critical(1.0, 3), "coverage must lie in (0, 1), got 1");
  STAL3D_EXPECT_THROWS_WITH(report::student_t_two_sided_coverage(-1, 3), "t must be finite and >= 0");
}

}  // namespace
}  // namespace stal3d::test
