// Counts at an operating point (eval/detection_counts.h) on hand-made frames: a match, a duplicate,
// detections excused by a Van and by a DontCare region, one under the score threshold, and boxes
// beyond the distance limit.
#include <gtest/gtest.h>

#include "eval_test_utils.h"
#include "stal3d/eval/detection_counts.h"

namespace stal3d::test {

TEST(DetectionCounts, MatchesDuplicatesExcusesAndRangeAsDefined) {
  const auto as_car = [](data::KittiObject o) {
    o.type = "Car";
    return o;
  };
  const auto car = gt_object("Car", 0, 20, {500, 150, 600, 200});
  const auto van = gt_object("Van", 8, 25, {800, 150, 880, 200}, 5.0, 2.0, 1.9);
  const auto far_car = gt_object("Car", -5, 80, {300, 170, 320, 180});
  const auto care = dontcare({100, 150, 200, 250});
  const std::vector<data::FrameAnnotations> gt = {{"000", {car, van, far_car, care}}, {"001", {}}};

  eval::Predictions pred;
  auto in_dontcare = gt_object("Car", -12, 30, {110, 160, 190, 240});  // no box there, but inside the region
  auto stray = gt_object("Car", 10, 12, {900, 100, 1000, 180});
  pred["000"] = {detection(car, 0.9), detection(car, 0.8) /* duplicate */, detection(as_car(van), 0.7) /* a Car on the Van */,
                 detection(in_dontcare, 0.6), detection(stray, 0.2) /* under the threshold */,
                 detection(far_car, 0.95) /* beyond 50 m */};
  pred["001"] = {detection(stray, 0.55)};

  eval::CountOptions o;
  o.cls = "Car", o.min_score = 0.5, o.bev_iou = 0.5, o.max_distance = 50;
  const eval::DetectionCounts c = eval::count_detections(gt, pred, o);
  EXPECT_EQ(c.frames, 2);
  EXPECT_EQ(c.num_gt, 1);
  EXPECT_EQ(c.found_gt, 1);
  EXPECT_EQ(c.detections, 5);      // 4 in frame 000 within range above 0.5, 1 in frame 001
  EXPECT_EQ(c.false_positives, 2); // the duplicate and the stray car of frame 001
  EXPECT_DOUBLE_EQ(c.false_positives_per_frame(), 1.0);
  EXPECT_DOUBLE_EQ(c.recall(), 1.0);

  // Without the distance limit the far car is ground truth, found by its detection.
  o.max_distance = std::numeric_limits<double>::infinity();
  const eval::DetectionCounts all = eval::count_detections(gt, pred, o);
  EXPECT_EQ(all.num_gt, 2);
  EXPECT_EQ(all.found_gt, 2);
  EXPECT_EQ(all.false_positives, 2);
  // A stricter threshold drops the duplicate and the stray: no false positive is left.
  o.min_score = 0.85;
  const eval::DetectionCounts strict = eval::count_detections(gt, pred, o);
  EXPECT_EQ(strict.detections, 2);
  EXPECT_EQ(strict.false_positives, 0);
  EXPECT_EQ(detection_counts_json(strict)["found_gt"], 2);
}

}  // namespace stal3d::test
