#pragma once
// Student's t distribution with an integer number of degrees of freedom, for the paired t verdict
// of the paper-table report: the seeds' paired differences are few (2-9), so the normal quantile
// would overstate what they show.

#include <cstdint>

namespace stal3d::report {

// P(|T| <= t) for T ~ Student t with `df` >= 1 degrees of freedom, t >= 0 (closed form in
// theta = atan(t / sqrt(df)), Abramowitz & Stegun 26.7.3-4; exact for integer df).
double student_t_two_sided_coverage(double t, int64_t df);

// The t with P(|T| <= t) = coverage, 0 < coverage < 1 (0.90: the 95 % one-sided quantile).
double student_t_critical(double coverage, int64_t df);

}  // namespace stal3d::report
