#include "stal3d/trainers/adaptation/dsnorm_method.h"

namespace stal3d::trainers {
namespace {

constexpr nn::Domain kDomains[] = {nn::Domain::kSource, nn::Domain::kTarget};

std::string prefix(nn::Domain d) { return d == nn::Domain::kSource ? "dsnorm_source/" : "dsnorm_target/"; }

}  // namespace

std::map<std::string, at::Tensor> DsNormMethod::checkpoint_tensors() const {
  std::map<std::string, at::Tensor> out;
  if (!dsnorm_) return out;
  for (nn::Domain d : kDomains) {
    for (const auto& item : dsnorm_->statistics(d)) out[prefix(d) + item.key()] = item.value();
  }
  return out;
}

void DsNormMethod::restore_tensors(const std::map<std::string, at::Tensor>& tensors) {
  if (!dsnorm_) return;
  for (nn::Domain d : kDomains) {
    const std::string p = prefix(d);
    torch::OrderedDict<std::string, at::Tensor> stats;
    for (const auto& [k, v] : tensors) {
      if (k.rfind(p, 0) == 0) stats.insert(k.substr(p.size()), v);
    }
    dsnorm_->load_statistics(d, stats);
  }
}

// The active domain's statistics are the model's buffers, averaged with them; the held set of the
// other domain is averaged here.
void DsNormMethod::average_statistics(const Replicas& replicas) {
  if (!dsnorm_ || !replicas.distributed()) return;
  const nn::Domain other = dsnorm_->domain() == nn::Domain::kSource ? nn::Domain::kTarget : nn::Domain::kSource;
  torch::OrderedDict<std::string, at::Tensor> held = dsnorm_->statistics(other);
  std::vector<at::Tensor> t;
  for (const auto& item : held) t.push_back(item.value());
  replicas.average(t);
  dsnorm_->load_statistics(other, held);
}

void DsNormMethod::set_domain(bool target) {
  if (dsnorm_) dsnorm_->set_domain(target ? nn::Domain::kTarget : nn::Domain::kSource);
}

void DsNormMethod::before_save() {
  if (!dsnorm_) return;
  live_ = dsnorm_->domain();
  dsnorm_->set_domain(nn::Domain::kTarget);
}

void DsNormMethod::after_save() {
  if (dsnorm_) dsnorm_->set_domain(live_);
}

}  // namespace stal3d::trainers
