// ST3D's memory ensemble + memory voting on hand-made box sets whose 3-D IoUs are known in
// closed form (shifted cubes, see pseudo_label_test_utils.h).
#include <gtest/gtest.h>

#include "pseudo_label_test_utils.h"
#include "stal3d/trainers/pseudo_label/memory_bank.h"
#include "support.h"

namespace stal3d::test {
namespace {

using trainers::MemoryBank;
using trainers::MemoryBankOptions;
using trainers::merge_memory;
using trainers::MergeStats;
using trainers::PseudoBoxes;
using trainers::PseudoLabelMap;

TEST(MemoryBank, MatchKeepsTheHigherScoreAndResetsTheCounter) {
  // Stored x=0 (0.5) vs fresh x=1 (0.8): IoU 1/3 >= 0.1, the fresh box wins. Stored x=10 (0.9) vs
  // fresh x=10.5 (0.4): IoU 0.6, the stored box stays. Both counters go back to 0.
  const PseudoBoxes stored = make_boxes({{cube(0), 1, 0.5f, 1}, {cube(10), 1, 0.9f, 1}});
  const PseudoBoxes fresh = make_boxes({{cube(10.5f), 1, 0.4f}, {cube(1), -1, 0.8f}});
  MergeStats st;
  const PseudoBoxes out = merge_memory(stored, fresh, MemoryBankOptions{}, &st);
  ASSERT_EQ(out.size(), 2);
  EXPECT_FLOAT_EQ(x_of(out, 0), 1.0f);
  EXPECT_EQ(cls_of(out, 0), -1);  // the whole row is replaced, its signed class included
  EXPECT_FLOAT_EQ(score_of(out, 0), 0.8f);
  EXPECT_FLOAT_EQ(out.cls_scores[0].item<float>(), 0.4f);
  EXPECT_FLOAT_EQ(out.iou_scores[0].item<float>(), 0.2f);
  EXPECT_FLOAT_EQ(x_of(out, 1), 10.0f);
  EXPECT_FLOAT_EQ(score_of(out, 1), 0.9f);
  EXPECT_EQ(counter_of(out, 0), 0);
  EXPECT_EQ(counter_of(out, 1), 0);
  EXPECT_EQ(st.matched, 2);
  EXPECT_EQ(st.replaced, 1);
  EXPECT_EQ(st.added, 0);
  EXPECT_EQ(st.missed, 0);
}

TEST(MemoryBank, IouBelowTheThresholdIsNoMatch) {
  // Shift 1.8: IoU 0.2 / 3.8 = 0.053 < 0.1, so the stored box ages and the fresh one is added.
  const PseudoBoxes out =
      merge_memory(make_boxes({{cube(0), 1, 0.5f}}), make_boxes({{cube(1.8f), 1, 0.9f}}), MemoryBankOptions{});
  ASSERT_EQ(out.size(), 2);
  EXPECT_FLOAT_EQ(x_of(out, 0), 0.0f);
  EXPECT_EQ(counter_of(out, 0), 1);
  EXPECT_FLOAT_EQ(x_of(out, 1), 1.8f);
  EXPECT_EQ(counter_of(out, 1), 0);
  // A lower match threshold (0.05) accepts the pair.
  MemoryBankOptions loose;
  loose.iou_thresh = 0.05;
  const PseudoBoxes matched =
      merge_memory(make_boxes({{cube(0), 1, 0.5f}}), make_boxes({{cube(1.8f), 1, 0.9f}}), loose);
  ASSERT_EQ(matched.size(), 1);
  EXPECT_FLOAT_EQ(x_of(matched, 0), 1.8f);
}

TEST(MemoryBank, UnmatchedBoxesAgeToIgnoredThenRemoved) {
  // A Pedestrian (class 2) seen in round 0 only; another Pedestrian (x=50) is re-detected every
  // round, so the fresh Pedestrian sets are never empty (the empty-set branch does not vote).
  MemoryBank bank;  // ignore after 2, remove after 3
  bank.update(0, {{"f", make_boxes({{cube(0), 2, 0.7f}, {cube(50), 2, 0.7f}})}});
  const PseudoLabelMap later = {{"f", make_boxes({{cube(50), 2, 0.6f}})}};
  const auto& r1 = bank.update(1, later);
  PseudoBoxes f = bank.labels().at("f");
  ASSERT_EQ(f.size(), 2);
  EXPECT_EQ(cls_of(f, 0), 2);
  EXPECT_EQ(counter_of(f, 0), 1);
  EXPECT_EQ(r1.merge.missed, 1);
  EXPECT_EQ(r1.positive, 2);

  const auto& r2 = bank.update(2, later);
  f = bank.labels().at("f");
  ASSERT_EQ(f.size(), 2);
  EXPECT_EQ(cls_of(f, 0), -2) << "ignored as -|class| (the reference writes -1)";
  EXPECT_EQ(counter_of(f, 0), 2);
  EXPECT_EQ(r2.merge.aged_ignored, 1);
  EXPECT_EQ(r2.positive, 1);
  EXPECT_EQ(r2.ignored, 1);

  const auto& r3 = bank.update(3, later);
  f = bank.labels().at("f");
  ASSERT_EQ(f.size(), 1);
  EXPECT_FLOAT_EQ(x_of(f, 0), 50.0f);
  EXPECT_FLOAT_EQ(score_of(f, 0), 0.7f);  // the re-detected box kept its higher round-0 score
  EXPECT_EQ(r3.merge.removed, 1);
  EXPECT_EQ(r3.ignored, 0);
}

TEST(MemoryBank, AClassMissingFromTheFreshSetAgesWithoutVoting) {
  // The reference's empty-set branch, per class: a Cyclist no longer detected in its frame keeps
  // ageing but stays positive; vote_on_empty applies the thresholds there too.
  const PseudoLabelMap first = {{"f", make_boxes({{cube(0), 3, 0.9f}, {cube(50), 1, 0.7f}})}};
  const PseudoLabelMap cars = {{"f", make_boxes({{cube(50), 1, 0.7f}})}};
  MemoryBank reference;
  reference.update(0, first);
  for (int64_t round = 1; round <= 4; ++round) reference.update(round, cars);
  const PseudoBoxes f = reference.labels().at("f");
  ASSERT_EQ(f.size(), 2);
  EXPECT_EQ(cls_of(f, 1), 3);
  EXPECT_EQ(counter_of(f, 1), 4);

  MemoryBankOptions o;
  o.vote_on_empty = true;
  MemoryBank voting(o);
  voting.update(0, first);
  voting.update(1, cars);
  voting.update(2, cars);
  EXPECT_EQ(cls_of(voting.labels().at("f"), 1), -3);
  voting.update(3, cars);
  EXPECT_EQ(voting.labels().at("f").size(), 1);
}

TEST(MemoryBank, ReDetectionBeforeRemovalRestoresTheCounterNotTheClass) {
  MemoryBank bank;
  bank.update(0, {{"f", make_boxes({{cube(0), 1, 0.9f}, {cube(50), 1, 0.7f}})}});
  const PseudoLabelMap other = {{"f", make_boxes({{cube(50), 1, 0.6f}})}};
  bank.update(1, other);
  bank.update(2, other);
  EXPECT_EQ(cls_of(bank.labels().at("f"), 0), -1);
  // Re-detected with a lower score: the stored (ignored) row stays, its counter is reset.
  bank.update(3, {{"f", make_boxes({{cube(0.2f), 1, 0.5f}, {cube(50), 1, 0.6f}})}});
  const PseudoBoxes f = bank.labels().at("f");
  ASSERT_EQ(f.size(), 2);
  EXPECT_EQ(cls_of(f, 0), -1);
  EXPECT_EQ(counter_of(f, 0), 0);
  EXPECT_FLOAT_EQ(x_of(f, 0), 0.0f);
}

TEST(MemoryBank, NewBoxesAreAppended) {
  const PseudoBoxes out = merge_memory(make_boxes({{cube(0), 1, 0.5f}}),
                                       make_boxes({{cube(20), 1, 0.3f}, {cube(0.5f), 1, 0.4f}, {cube(40), -1, 0.25f}}),
                                       MemoryBankOptions{});
  ASSERT_EQ(out.size(), 3);
  EXPECT_FLOAT_EQ(x_of(out, 0), 0.0f);  // matched, kept (0.5 > 0.4)
  EXPECT_FLOAT_EQ(x_of(out, 1), 20.0f);
  EXPECT_FLOAT_EQ(x_of(out, 2), 40.0f);
  EXPECT_EQ(cls_of(out, 2), -1);
  EXPECT_EQ(counter_of(out, 1), 0);
}

TEST(MemoryBank, EmptySetsOnEitherSide) {
  const MemoryBankOptions o;
  const PseudoBoxes none = PseudoBoxes::make_empty();
  // Nothing fresh: every counter + 1, and this branch neither ignores nor removes (counter 2, 3).
  const PseudoBoxes aged = merge_memory(make_boxes({{cube(0), 1, 0.5f, 1}, {cube(9), 3, 0.5f, 2}}), none, o);
  ASSERT_EQ(aged.size(), 2);
  EXPECT_EQ(counter_of(aged, 0), 2);
  EXPECT_EQ(counter_of(aged, 1), 3);
  EXPECT_EQ(cls_of(aged, 0), 1);
  EXPECT_EQ(cls_of(aged, 1), 3);
  // Nothing stored: the fresh set as it is.
  const PseudoBoxes fresh = make_boxes({{cube(3), 1, 0.5f}, {cube(7), -2, 0.3f}});
  const PseudoBoxes taken = merge_memory(none, fresh, o);
  EXPECT_TRUE(at::equal(taken.boxes, fresh.boxes));
  EXPECT_TRUE(at::equal(taken.classes, fresh.classes));
  // Both empty (also default-constructed sets).
  EXPECT_TRUE(merge_memory(none, none, o).empty());
  EXPECT_TRUE(merge_memory(PseudoBoxes{}, PseudoBoxes{}, o).empty());
}

TEST(MemoryBank, ClassesAreMergedSeparately) {
  // Same geometry, different classes: no match; the Car ages, the Cyclist is added. (The reference
  // merges single-class sets without looking at the class and would replace the Car.)
  const PseudoBoxes out = merge_memory(make_boxes({{cube(0), 1, 0.5f}}), make_boxes({{cube(0), 3, 0.9f}}),
                                       MemoryBankOptions{});
  ASSERT_EQ(out.size(), 2);
  EXPECT_EQ(cls_of(out, 0), 1);
  EXPECT_EQ(counter_of(out, 0), 1);
  EXPECT_EQ(cls_of(out, 1), 3);
  EXPECT_EQ(counter_of(out, 1), 0);
  // An ignored Cyclist (-3) still matches a Cyclist: classes are compared by |id|.
  const PseudoBoxes mixed = merge_memory(make_boxes({{cube(0), 1, 0.5f}, {cube(5), -3, 0.3f}}),
                                         make_boxes({{cube(5), 3, 0.8f}, {cube(0), 1, 0.2f}}), MemoryBankOptions{});
  ASSERT_EQ(mixed.size(), 2);
  EXPECT_EQ(cls_of(mixed, 0), 1);
  EXPECT_FLOAT_EQ(score_of(mixed, 0), 0.5f);
  EXPECT_EQ(cls_of(mixed, 1), 3);
  EXPECT_FLOAT_EQ(score_of(mixed, 1), 0.8f);
}

TEST(MemoryBank, WithoutVotingMissedBoxesPersist) {
  MemoryBankOptions o;
  o.voting = false;
  MemoryBank bank(o);
  bank.update(0, {{"f", make_boxes({{cube(0), 1, 0.9f}, {cube(50), 1, 0.7f}})}});
  for (int64_t round = 1; round <= 6; ++round) bank.update(round, {{"f", make_boxes({{cube(50), 1, 0.6f}})}});
  const PseudoBoxes f = bank.labels().at("f");
  ASSERT_EQ(f.size(), 2);
  EXPECT_EQ(cls_of(f, 0), 1);
  EXPECT_EQ(counter_of(f, 0), 0);
  EXPECT_EQ(bank.history().back().merge.missed, 1);
}

TEST(MemoryBank, RoundZeroAndDisabledEnsembleReplace) {
  const PseudoLabelMap first = {{"a", make_boxes({{cube(0), 1, 0.9f}})}, {"b", make_boxes({{cube(4), 2, 0.9f}})}};
  const PseudoLabelMap second = {{"a", make_boxes({{cube(30), 1, 0.3f}})}};
  MemoryBankOptions off;
  off.enabled = false;
  MemoryBank replacing(off);
  replacing.update(0, first);
  const auto& st = replacing.update(1, second);
  EXPECT_FALSE(st.merged);
  ASSERT_EQ(replacing.labels().size(), 1u);
  EXPECT_FLOAT_EQ(x_of(replacing.labels().at("a"), 0), 30.0f);
  EXPECT_EQ(replacing.find("b"), nullptr);

  MemoryBank merging;
  EXPECT_FALSE(merging.update(0, first).merged);
  const auto& m = merging.update(1, second);
  EXPECT_TRUE(m.merged);
  // Frame b is missing from round 1: its box ages as if nothing was detected there.
  ASSERT_NE(merging.find("b"), nullptr);
  EXPECT_EQ(counter_of(*merging.find("b"), 0), 1);
  EXPECT_EQ(merging.find("a")->size(), 2);
  EXPECT_EQ(m.frames, 2);
  EXPECT_EQ(m.fresh_positive, 1);
  EXPECT_EQ(m.positive, 3);
  EXPECT_EQ(merging.round(), 1);
  STAL3D_EXPECT_THROWS_WITH(merging.update(1, second), "rounds must increase");
  MemoryBankOptions bad;
  bad.ignore_after = 4;
  STAL3D_EXPECT_THROWS_WITH(MemoryBank{bad}, "ignore_after <= remove_after");
}

TEST(MemoryBank, RestoreContinuesFromASavedRound) {
  MemoryBank bank;
  bank.restore(4, {{"f", make_boxes({{cube(0), 1, 0.9f, 1}, {cube(50), 1, 0.7f}})}});
  EXPECT_EQ(bank.round(), 4);
  bank.update(5, {{"f", make_boxes({{cube(50), 1, 0.6f}})}});
  EXPECT_EQ(cls_of(bank.labels().at("f"), 0), -1);  // counter 1 -> 2: ignored
  STAL3D_EXPECT_THROWS_WITH(bank.update(5, {}), "rounds must increase");
}

}  // namespace
}  // namespace stal3d::test
