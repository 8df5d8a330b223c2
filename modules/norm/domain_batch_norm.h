#pragma once
// Domain-specific BatchNorm statistics (DSNorm, ST3D++ after TransNorm): every
// BatchNorm-like layer of a model keeps its affine parameters (shared by both domains) but has a
// running mean / var / batch count per domain; set_domain() selects which pair the layers use
// (source before a source batch, target before a target batch and before pseudo-labelling).
//
// A helper object, not a module replacement: the model keeps its own layers, state-dict keys and
// checkpoints. The active domain's statistics live in the layers' buffers; the other domain's are
// held here and swapped in by copy (bit-exact round trips). BatchNorm-like = any module with its own
// buffers `running_mean` and `running_var` (+ `num_batches_tracked` when present): SparseBatchNorm,
// torch::nn::BatchNorm1d/2d/3d with running stats.
//
//   DomainBatchNorm dsnorm(*model);          // after loading the pre-trained weights: both domains
//   dsnorm.set_domain(Domain::kSource);      // start from the pre-trained (source) statistics
//   ... source forward ...; dsnorm.set_domain(Domain::kTarget); ... target forward ...
//
// Checkpoints: save()/load() write both domains' statistics and the active domain next to the
// model's own state (whatever domain is active when saving); target_statistics() /
// load_target_statistics() give the target set as named tensors ("backbone_2d.blocks.0.2.running_mean").
// The tensors are bound at construction: build the helper after moving the model to its device,
// and after every load that replaces the layers (torch::load keeps them, it copies into them).

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/ordered_dict.h>
#include <torch/serialize/archive.h>

#include <string>
#include <vector>

namespace stal3d::nn {

enum class Domain { kSource, kTarget };

class DomainBatchNorm {
 public:
  // Both domains start from the model's current statistics; the model is in the source domain.
  explicit DomainBatchNorm(torch::nn::Module& model);

  void set_domain(Domain domain);
  Domain domain() const { return active_; }

  // Names of the BatchNorm-like layers found (module paths), in traversal order.
  std::vector<std::string> layer_names() const;

  // Copies of one domain's statistics, keyed "<layer>.<buffer>".
  torch::OrderedDict<std::string, at::Tensor> statistics(Domain domain) const;
  torch::OrderedDict<std::string, at::Tensor> target_statistics() const { return statistics(Domain::kTarget); }
  // Replaces one domain's statistics; every key of statistics(domain) must be present with its
  // shape and dtype, unknown keys are errors.
  void load_statistics(Domain domain, const torch::OrderedDict<std::string, at::Tensor>& stats);
  void load_target_statistics(const torch::OrderedDict<std::string, at::Tensor>& stats) {
    load_statistics(Domain::kTarget, stats);
  }

  // Archive keys "dsnorm_source", "dsnorm_target" (str -> Tensor dicts) and "dsnorm_active" (0 | 1).
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  struct Stat {
    std::string key;   // "<layer>.<buffer>"
    at::Tensor live;   // the layer's buffer (the active domain's values)
    at::Tensor other;  // the inactive domain's values
  };
  const at::Tensor& slot(const Stat& s, Domain d) const { return d == active_ ? s.live : s.other; }

  std::vector<std::string> layers_;
  std::vector<Stat> stats_;
  Domain active_ = Domain::kSource;
};

}  // namespace stal3d::nn
