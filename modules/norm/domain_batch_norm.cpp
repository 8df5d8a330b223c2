#include "stal3d/modules/norm/domain_batch_norm.h"

#include <ATen/ATen.h>
#include <ATen/core/Dict.h>
#include <c10/util/Exception.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>
#include <torch/utils.h>

#include <set>

namespace stal3d::nn {
namespace {

const char* domain_name(Domain d) { return d == Domain::kSource ? "source" : "target"; }

}  // namespace

DomainBatchNorm::DomainBatchNorm(torch::nn::Module& model) {
  torch::NoGradGuard no_grad;
  for (const auto& item : model.named_modules("", /*include_self=*/true)) {
    const auto buffers = item.value()->named_buffers(/*recurse=*/false);
    if (!buffers.contains("running_mean") || !buffers.contains("running_var")) continue;
    const std::string prefix = item.key().empty() ? "" : item.key() + ".";
    layers_.push_back(item.key());
    for (const char* name : {"running_mean", "running_var", "num_batches_tracked"}) {
      if (!buffers.contains(name)) continue;
      const at::Tensor& live = buffers[name];
      stats_.push_back({prefix + name, live, live.detach().clone()});
    }
  }
}

void DomainBatchNorm::set_domain(Domain domain) {
  if (domain == active_) return;
  torch::NoGradGuard no_grad;
  for (Stat& s : stats_) {
    at::Tensor previous = s.live.detach().clone();
    s.live.copy_(s.other);
    s.other = previous;
  }
  active_ = domain;
}

std::vector<std::string> DomainBatchNorm::layer_names() const { return layers_; }

torch::OrderedDict<std::string, at::Tensor> DomainBatchNorm::statistics(Domain domain) const {
  torch::OrderedDict<std::string, at::Tensor> out;
  for (const Stat& s : stats_) out.insert(s.key, slot(s, domain).detach().clone());
  return out;
}

void DomainBatchNorm::load_statistics(Domain domain, const torch::OrderedDict<std::string, at::Tensor>& stats) {
  std::set<std::string> known;
  for (const Stat& s : stats_) {
    known.insert(s.key);
    const at::Tensor* t = stats.find(s.key);
    TORCH_CHECK(t != nullptr, "DomainBatchNorm: the ", domain_name(domain), " statistics lack '", s.key, "'");
    const at::Tensor& dst = slot(s, domain);
    TORCH_CHECK(t->sizes() == dst.sizes() && t->scalar_type() == dst.scalar_type(), "DomainBatchNorm: '", s.key,
                "' of the ", domain_name(domain), " statistics must be ", dst.scalar_type(), " ", dst.sizes(),
                ", got ", t->scalar_type(), " ", t->sizes());
  }
  for (const auto& item : stats) {
    TORCH_CHECK(known.count(item.key()), "DomainBatchNorm: unknown statistic '", item.key(), "' (the model has ",
                stats_.size(), " statistics in ", layers_.size(), " BatchNorm layers)");
  }
  torch::NoGradGuard no_grad;
  for (const Stat& s : stats_) slot(s, domain).copy_(stats[s.key]);
}

void DomainBatchNorm::save(torch::serialize::OutputArchive& archive) const {
  for (Domain d : {Domain::kSource, Domain::kTarget}) {
    c10::Dict<std::string, at::Tensor> dict;
    for (const auto& item : statistics(d)) dict.insert(item.key(), item.value());
    archive.write(std::string("dsnorm_") + domain_name(d), c10::IValue(dict));
  }
  archive.write("dsnorm_active", c10::IValue(static_cast<int64_t>(active_ == Domain::kTarget)));
}

void DomainBatchNorm::load(torch::serialize::InputArchive& archive) {
  c10::IValue active;
  archive.read("dsnorm_active", active);
  TORCH_CHECK(active.isInt() && (active.toInt() == 0 || active.toInt() == 1),
              "DomainBatchNorm: checkpoint entry dsnorm_active must be 0 (source) or 1 (target)");
  // The model's buffers were just loaded with the checkpoint's active domain; adopt that domain
  // before filling both slots from the dicts.
  active_ = active.toInt() == 1 ? Domain::kTarget : Domain::kSource;
  for (Domain d : {Domain::kSource, Domain::kTarget}) {
    c10::IValue v;
    const std::string key = std::string("dsnorm_") + domain_name(d);
    archive.read(key, v);
    TORCH_CHECK(v.isGenericDict(), "DomainBatchNorm: checkpoint entry ", key, " must be a dict of tensors");
    torch::OrderedDict<std::string, at::Tensor> stats;
    for (const auto& item : v.toGenericDict()) stats.insert(item.key().toStringRef(), item.value().toTensor());
    load_statistics(d, stats);
  }
}

}  // namespace stal3d::nn
