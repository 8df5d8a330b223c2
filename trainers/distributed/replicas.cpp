#include "stal3d/trainers/distributed/replicas.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <torch/utils.h>

#include <algorithm>

namespace stal3d::trainers {

void Replicas::broadcast(const std::vector<at::Tensor>& tensors) const {
  if (group_) group_->broadcast(tensors);
}

void Replicas::average(const std::vector<at::Tensor>& tensors) const {
  if (group_) group_->average(tensors);
}

void Replicas::average_gradients(const std::vector<at::Tensor>& parameters, std::map<std::string, double>& terms) {
  if (!group_) return;
  allreduce_ = group_->average_gradients(parameters);
  std::vector<double> v;
  for (const auto& [n, x] : terms) v.push_back(x);
  v = group_->sum(v);
  size_t i = 0;
  for (auto& [n, x] : terms) x = v[i++] / static_cast<double>(world());
}

double Replicas::divergence(const std::vector<at::Tensor>& parameters) const {
  if (!group_) return 0;
  std::vector<double> f;
  torch::NoGradGuard no_grad;
  for (const at::Tensor& p : parameters) {
    const at::Tensor d = p.to(at::kDouble);
    f.push_back(d.sum().item<double>());
    f.push_back((d * d).sum().item<double>());
  }
  const std::vector<double> hi = group_->max(f), lo = group_->min(f);
  double worst = 0;
  for (size_t i = 0; i < f.size(); ++i) worst = std::max(worst, hi[i] - lo[i]);
  return worst;
}

void Replicas::barrier() const {
  if (group_) group_->barrier();
}

void Replicas::shard(data::LoaderOptions& options) const {
  if (!group_) return;
  options.shard_rank = group_->rank();
  options.shard_count = group_->world_size();
}

at::Generator Replicas::micro_batch_generator(int64_t seed, int64_t step, int64_t micro_index) const {
  const uint64_t global = static_cast<uint64_t>(micro_index * world() + rank());
  uint64_t h = static_cast<uint64_t>(seed) * 0x9E3779B97F4A7C15ull ^ static_cast<uint64_t>(step);
  h = (h ^ (h >> 31)) * 0xBF58476D1CE4E5B9ull ^ global;
  h = (h ^ (h >> 29)) * 0x94D049BB133111EBull;
  return at::make_generator<at::CPUGeneratorImpl>(h ^ (h >> 32));
}

}  // namespace stal3d::trainers
