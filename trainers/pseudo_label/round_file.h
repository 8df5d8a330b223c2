#pragma once
// One pseudo-label round on disk: `ps_label/round_<k>.json`, written atomically, read back exactly
// (float32 values round-trip through JSON's shortest double representation) so that a resumed run
// restores the memory bank bit for bit.
//
//   {"format": "stal3d.pseudo_labels", "version": 1, "round": k,
//    "totals": {"frames": F, "boxes": B, "positive": P, "ignored": I},
//    "thresholds": {"pos": [..], "neg": [..]},        (optional: the round's score thresholds)
//    "frames": {"000001": {"num_positive": 2, "num_ignored": 1,
//                          "boxes": [{"box": [x, y, z, dx, dy, dz, heading], "class": -1,
//                                     "score": .., "cls_score": .., "iou_score": .., "counter": 0}, ...]},
//               ...}}

#include <cstdint>
#include <optional>
#include <string>

#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"
#include "stal3d/trainers/pseudo_label/thresholds.h"

namespace stal3d::trainers {

// <dir>/round_<round>.json
std::string round_file_path(const std::string& dir, int64_t round);

// Throws for non-finite values (JSON cannot hold them) or malformed sets, naming the frame.
// `thresholds` (may be null) records the thresholds that made the round.
void write_round_file(const std::string& path, int64_t round, const PseudoLabelMap& labels,
                      const PseudoLabelThresholds* thresholds = nullptr);

struct RoundFile {
  int64_t round = -1;
  PseudoLabelMap labels;
  std::optional<PseudoLabelThresholds> thresholds;
};
// Validates everything (format, keys, types, box sizes, counts against the boxes, totals); errors
// name the file, the frame and the field.
RoundFile read_round_file(const std::string& path);

// The same document as text, and back (`path` names the source in errors): how ranks hand their
// share of a round to each other.
std::string round_to_text(int64_t round, const PseudoLabelMap& labels,
                          const PseudoLabelThresholds* thresholds = nullptr);
RoundFile round_from_text(const std::string& text, const std::string& path);

// The highest k with a round_<k>.json in `dir`, if any (for resuming).
std::optional<int64_t> latest_round(const std::string& dir);

}  // namespace stal3d::trainers
