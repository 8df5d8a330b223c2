#pragma once
// ST3D's memory ensemble + memory voting (`consistency_ensemble`): each round's fresh
// pseudo-labels are merged into the stored ones per class, by 3-D IoU. A match keeps the higher
// scoring box and resets its counter; a stored box that was not re-detected ages by one round and
// becomes ignored after `ignore_after` rounds, removed after `remove_after`; fresh boxes matching
// nothing are added.
//
// Deliberate differences to the reference:
//  - an aged box becomes ignored as -|class|; the reference writes a literal -1 (Car) whatever the
//    class was, which relabels an ageing Pedestrian or Cyclist as an ignored Car;
//  - the merge is always per class; the reference merges without class separation whenever the
//    stored and the fresh set each hold a single class, even two different ones;
//  - a frame of the bank that is missing from the fresh round is merged with an empty fresh set
//    (its boxes age); the reference regenerates every frame, so this only matters for partial rounds.

#include <cstdint>
#include <vector>

#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"

namespace stal3d::trainers {

struct MemoryBankOptions {
  bool enabled = true;       // false: every round replaces the stored labels
  double iou_thresh = 0.1;   // 3-D IoU of a match
  bool voting = true;        // memory voting: age, ignore and remove unmatched stored boxes
  int64_t ignore_after = 2;  // counter >= ignore_after -> ignored
  int64_t remove_after = 3;  // counter >= remove_after -> removed
  // The reference returns early when the fresh set (of a class, in a frame) is empty: the stored
  // boxes age but are neither ignored nor removed, so a box whose class is never detected again in
  // its frame stays a positive for good. true applies the voting thresholds in that case too.
  bool vote_on_empty = false;
};

// iou_thresh in (0, 1], 0 <= ignore_after <= remove_after, remove_after >= 1.
void validate(const MemoryBankOptions& options);

// What one merge did (summed over frames by MemoryBank).
struct MergeStats {
  int64_t matched = 0;     // stored boxes re-detected (IoU >= iou_thresh)
  int64_t replaced = 0;    // ... of which the fresh box scored higher and replaced the stored one
  int64_t missed = 0;      // stored boxes not re-detected (counter + 1)
  int64_t aged_ignored = 0;  // boxes that voting turned from positive to ignored
  int64_t removed = 0;     // boxes voting removed
  int64_t added = 0;       // fresh boxes matching no stored box
  MergeStats& operator+=(const MergeStats& o);
};

// Merges one frame. Row order: the kept stored boxes in their order, then the added fresh boxes in
// theirs, class by class in increasing |class| when more than one class is present.
PseudoBoxes merge_memory(const PseudoBoxes& stored, const PseudoBoxes& fresh, const MemoryBankOptions& options,
                         MergeStats* stats = nullptr);

struct MemoryRoundStats {
  int64_t round = -1;
  bool merged = false;  // false: the round replaced the stored labels
  int64_t frames = 0;
  int64_t positive = 0, ignored = 0;  // after the update
  int64_t fresh_positive = 0, fresh_ignored = 0;  // in the fresh round, before merging
  MergeStats merge;
};

// The pseudo-labels of the whole target split across rounds.
class MemoryBank {
 public:
  explicit MemoryBank(MemoryBankOptions options = {});

  // Round 0 (or a disabled ensemble, or an empty bank) replaces the stored labels; later rounds
  // merge frame by frame. Rounds must increase.
  const MemoryRoundStats& update(int64_t round, PseudoLabelMap fresh);
  // Restores a saved state (resume from ps_label/round_<round>.json); clears the history.
  void restore(int64_t round, PseudoLabelMap labels);

  const PseudoLabelMap& labels() const { return labels_; }
  // The frame's labels, or nullptr when the bank has none for it.
  const PseudoBoxes* find(const std::string& frame_id) const;
  int64_t round() const { return round_; }  // -1 before the first update
  const std::vector<MemoryRoundStats>& history() const { return history_; }
  const MemoryBankOptions& options() const { return options_; }

 private:
  MemoryBankOptions options_;
  PseudoLabelMap labels_;
  int64_t round_ = -1;
  std::vector<MemoryRoundStats> history_;
};

}  // namespace stal3d::trainers
