#pragma once
// ST3D's triplet of pseudo-label states: per predicted box of class c, score < neg[c] is
// dropped (background), neg[c] <= score < pos[c] is kept as ignored (class negated), score >= pos[c]
// is a positive.

#include <cstdint>
#include <vector>

#include "stal3d/modules/detectors/post_processing.h"
#include "stal3d/trainers/pseudo_label/pseudo_label_set.h"

namespace stal3d::trainers {

struct PseudoLabelThresholds {
  // Indexed by the 1-based class id (pos[c - 1]); a single value applies to every class.
  std::vector<double> pos{0.6};
  std::vector<double> neg{0.2};

  // Throws for an unknown class id (beyond a list longer than one).
  double pos_for(int64_t cls) const;
  double neg_for(int64_t cls) const;
};

// Non-empty lists, values in [0, 1], neg <= pos per class, lists of length 1 or of one common length.
void validate(const PseudoLabelThresholds& thresholds);

// The predictions of one frame -> its pseudo-labels (counters 0), in the predictions' order.
PseudoBoxes select_pseudo_labels(const nn::FramePredictions& predictions,
                                 const PseudoLabelThresholds& thresholds);

// The same rule on candidate boxes (positive classes, as select_pseudo_labels with thresholds 0
// gives them): score < neg dropped, < pos ignored (class negated), else positive.
PseudoBoxes apply_thresholds(const PseudoBoxes& candidates, const PseudoLabelThresholds& thresholds);

// Per class c = 1..num_classes: the pos / neg quantiles (linear interpolation between the sorted
// scores, numpy's default) of the class's candidate scores over every frame of `candidates`; a class
// without candidates keeps `fallback`'s values. Quantile lists hold one value or one per class.
PseudoLabelThresholds quantile_thresholds(const PseudoLabelMap& candidates, const std::vector<double>& pos_quantile,
                                          const std::vector<double>& neg_quantile, int64_t num_classes,
                                          const PseudoLabelThresholds& fallback);

}  // namespace stal3d::trainers
