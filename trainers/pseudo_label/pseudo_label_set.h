#pragma once
// The pseudo-labels of one target frame (ST3D's stored rows): boxes with a signed class
// (negative = ignored: the box blocks the losses around it but is no positive), the NMS score that
// decides the memory-bank matches, the class and IoU scores kept for analysis, and the memory
// counter (rounds since the box was last re-detected).

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace stal3d::trainers {

struct PseudoBoxes {
  at::Tensor boxes;       // [M, 7] float32, LiDAR frame
  at::Tensor classes;     // [M] int64, 1-based; negative = ignored
  at::Tensor scores;      // [M] float32
  at::Tensor cls_scores;  // [M] float32
  at::Tensor iou_scores;  // [M] float32
  at::Tensor counters;    // [M] int64

  // A default-constructed set (undefined tensors) counts as empty.
  int64_t size() const;
  bool empty() const { return size() == 0; }
  int64_t num_positive() const;
  int64_t num_ignored() const;

  // Zero boxes, with the documented shapes and dtypes.
  static PseudoBoxes make_empty();
  // Rows `index` (int64) of every field.
  PseudoBoxes index_select(const at::Tensor& index) const;
  // Throws unless every field has the documented shape and dtype; `where` names the set.
  void check(const std::string& where) const;
};

// Concatenates the sets in order (undefined / empty sets allowed).
PseudoBoxes concat(const std::vector<PseudoBoxes>& sets);

// Frame id -> pseudo-labels of that frame.
using PseudoLabelMap = std::map<std::string, PseudoBoxes>;

}  // namespace stal3d::trainers
