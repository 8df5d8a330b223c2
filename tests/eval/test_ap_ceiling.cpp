// The AP ceiling of a ground truth (eval/ap_ceiling.h): what its labels score as detections, against
// the devkit's sampling worked out by hand: n <= 40 valid objects give n thresholds, so precision
// slots 0..n-1 hold 1 and R40 (slots 1..40) is 100 (n - 1) / 40; 80 objects fill every slot.

#include <gtest/gtest.h>

#include "eval_test_utils.h"
#include "stal3d/eval/ap_ceiling.h"

namespace stal3d::test {
namespace {

constexpr double kTol = 1e-9;

TEST(ApCeiling, FewLabelledObjectsKeepEvenAPerfectDetectorFarBelow100) {
  for (const int n : {1, 2, 13, 40, 80}) {
    const auto gt = three_class_frames(n);
    const eval::EvalResult r = eval::ap_ceiling(gt, {});
    for (const char* cls : {"Car", "Pedestrian", "Cyclist"}) {
      const eval::ClassResult& c = r.get(cls);
      ASSERT_EQ(c.num_gt[1], n);
      const double r40 = n >= 80 ? 100.0 : 100.0 * std::min(n - 1, 40) / 40.0;
      EXPECT_NEAR(c.ap_r40[eval::kMetricBev][1], r40, kTol) << cls << ", " << n << " objects";
      EXPECT_NEAR(c.ap_r40[eval::kMetric3d][1], r40, kTol) << cls << ", " << n << " objects";
    }
    EXPECT_EQ(eval::ceiling_may_fall_short(r), n < 81) << n;
  }
  // One object: R11 counts the first slot as one of its eleven.
  const eval::EvalResult one = eval::ap_ceiling(three_class_frames(1), {});
  EXPECT_NEAR(one.get("Car").ap_r11[eval::kMetricBev][1], 100.0 / 11, kTol);
}

}  // namespace
}  // namespace stal3d::test
