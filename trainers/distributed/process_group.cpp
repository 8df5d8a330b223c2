// ProcessGroupGloo.hpp is compiled only under USE_C10D_GLOO, which LibTorch's CMake package does not
// pass on; Debian's libtorch_cpu is built with Gloo, so the declarations match the library.
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO
#endif

#include "stal3d/trainers/distributed/process_group.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <torch/utils.h>
#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>

#include <chrono>
#include <map>

#include "stal3d/trainers/distributed/auth_store.h"
#include "stal3d/trainers/distributed/job_secret.h"

namespace stal3d::trainers::dist {
namespace {

std::chrono::milliseconds to_ms(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000.0));
}

bool is_loopback(const std::string& addr) {
  return addr == "localhost" || addr.rfind("127.", 0) == 0 || addr == "::1";
}

std::string where(const DistOptions& o) {
  return "rank " + std::to_string(o.rank) + " of " + std::to_string(o.world_size);
}

}  // namespace

struct ProcessGroup::Impl {
  std::unique_ptr<AuthStoreServer> server;  // rank 0 of a multi-machine job
  JobSecret secret;
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
  std::vector<at::Tensor> buckets;  // reused gradient buffers (no fresh pages every step)

  void wait(const c10::intrusive_ptr<c10d::Work>& work, const DistOptions& o, const char* what) {
    try {
      work->wait();
    } catch (const std::exception& e) {
      TORCH_CHECK(false, "distributed ", what, " failed on ", where(o),
                  " (a peer died, or did not reach the same collective within ", o.timeout_s, " s): ", e.what());
    }
  }

  void allreduce(std::vector<at::Tensor> t, c10d::ReduceOp op, const DistOptions& o, const char* what) {
    c10d::AllreduceOptions ao;
    ao.reduceOp = op;
    wait(pg->allreduce(t, ao), o, what);
  }
};

ProcessGroup::ProcessGroup(const DistOptions& options) : options_(options), impl_(std::make_unique<Impl>()) {
  validate(options_);
  const std::chrono::milliseconds timeout = to_ms(options_.timeout_s);
  impl_->secret = JobSecret(options_.token);
  const bool local = !options_.store_file.empty();
  c10::intrusive_ptr<c10d::Store> store;
  try {
    if (local) {
      store = c10::make_intrusive<c10d::FileStore>(options_.store_file, options_.world_size);
      store->setTimeout(timeout);
    } else {
      // Rank 0 serves the store on the master address the job was given, and nowhere else.
      if (options_.rank == 0)
        impl_->server = std::make_unique<AuthStoreServer>(options_.master_addr, options_.master_port, options_.token);
      store = c10::make_intrusive<AuthStore>(options_.master_addr, options_.master_port, options_.token, timeout);
    }
  } catch (const std::exception& e) {
    TORCH_CHECK(false, "distributed: ", where(options_), " could not ",
                local ? "open the file store " + options_.store_file
                      : std::string(options_.rank == 0 ? "serve" : "reach") + " the rendezvous store at " +
                            options_.master_addr + ":" + std::to_string(options_.master_port),
                " within ", options_.timeout_s, " s (are all ", options_.world_size,
                " ranks started with the same MASTER_ADDR / MASTER_PORT and --dist-token?): ",
                c10::GetExceptionString(e));
  }
  // The job's keys live under a prefix only holders of the secret can name.
  impl_->store = c10::make_intrusive<c10d::PrefixStore>(impl_->secret.key_prefix(), store);
  auto po = c10d::ProcessGroupGloo::Options::create(timeout);
  try {
    if (!options_.interface.empty()) {
      po->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(options_.interface));
    } else if (!options_.local_addr.empty()) {
      po->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(options_.local_addr));
    } else if (local || is_loopback(options_.master_addr)) {
      po->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      po->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(
        c10::make_intrusive<c10d::PrefixStore>("gloo", impl_->store), options_.rank, options_.world_size, po);
  } catch (const std::exception& e) {
    TORCH_CHECK(false, "distributed: ", where(options_), " could not connect the Gloo group (interface '",
                options_.interface, "', address '", options_.local_addr,
                "'; in containers pass --dist-interface or --dist-addr with a routable address): ", e.what());
  }
}

ProcessGroup::~ProcessGroup() = default;

void ProcessGroup::broadcast(const std::vector<at::Tensor>& tensors) {
  // One flat buffer per dtype: a handful of collectives instead of one per tensor.
  std::map<at::ScalarType, std::vector<at::Tensor>> by_type;
  for (const at::Tensor& t : tensors) {
    if (t.defined() && t.numel() > 0) by_type[t.scalar_type()].push_back(t);
  }
  torch::NoGradGuard no_grad;
  for (auto& [type, group] : by_type) {
    std::vector<at::Tensor> flat;
    for (const at::Tensor& t : group) flat.push_back(t.reshape({-1}));
    std::vector<at::Tensor> buffer{at::cat(flat)};
    c10d::BroadcastOptions bo;
    bo.rootRank = 0;
    impl_->wait(impl_->pg->broadcast(buffer, bo), options_, "broadcast");
    int64_t offset = 0;
    for (const at::Tensor& t : group) {
      t.copy_(buffer[0].narrow(0, offset, t.numel()).view(t.sizes()));
      offset += t.numel();
    }
  }
}

namespace {

// Bucket k holds a run of consecutive parameters of one dtype, about bucket_bytes long.
struct BucketLayout {
  struct Slot {
    size_t bucket;
    int64_t offset;
  };
  std::vector<Slot> slots;                                 // per parameter
  std::vector<std::pair<at::ScalarType, int64_t>> shapes;  // per bucket: dtype, elements
};

BucketLayout plan_buckets(const std::vector<at::Tensor>& parameters, int64_t bucket_bytes) {
  BucketLayout l;
  l.slots.resize(parameters.size());
  auto& shapes = l.shapes;
  for (size_t i = 0; i < parameters.size(); ++i) {
    const at::Tensor& p = parameters[i];
    const int64_t bytes = p.numel() * static_cast<int64_t>(p.element_size());
    if (shapes.empty() || shapes.back().first != p.scalar_type() ||
        (shapes.back().second > 0 &&
         (shapes.back().second * static_cast<int64_t>(p.element_size()) + bytes) > bucket_bytes)) {
      shapes.emplace_back(p.scalar_type(), 0);
    }
    l.slots[i] = {shapes.size() - 1, shapes.back().second};
    shapes.back().second += p.numel();
  }
  return l;
}

}  // namespace

AllReduceStats ProcessGroup::average_gradients(const std::vector<at::Tensor>& parameters) {
  const auto t0 = std::chrono::steady_clock::now();
  AllReduceStats stats;
  const BucketLayout layout = plan_buckets(parameters, options_.bucket_bytes);
  const auto& slots = layout.slots;
  const auto& shapes = layout.shapes;
  std::vector<at::Tensor>& buffers = impl_->buckets;
  if (buffers.size() != shapes.size()) buffers.assign(shapes.size(), at::Tensor());
  for (size_t b = 0; b < shapes.size(); ++b) {
    if (!buffers[b].defined() || buffers[b].scalar_type() != shapes[b].first || buffers[b].numel() != shapes[b].second)
      buffers[b] = at::empty({shapes[b].second}, at::TensorOptions().dtype(shapes[b].first));
  }
  at::Tensor defined = at::zeros({static_cast<int64_t>(parameters.size())}, at::kFloat);
  float* defined_ptr = defined.data_ptr<float>();
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < parameters.size(); ++i) {
    const at::Tensor& g = parameters[i].grad();
    at::Tensor slice = buffers[slots[i].bucket].narrow(0, slots[i].offset, parameters[i].numel());
    if (g.defined()) {
      slice.copy_(g.reshape({-1}));
      defined_ptr[i] = 1.0f;
    } else {
      slice.zero_();
    }
  }
  // Launch every bucket, then wait: the transfers of one bucket overlap the reduction of the next.
  std::vector<c10::intrusive_ptr<c10d::Work>> works;
  for (at::Tensor& buffer : buffers) {
    std::vector<at::Tensor> one{buffer};
    works.push_back(impl_->pg->allreduce(one));
    stats.bytes += buffer.numel() * static_cast<int64_t>(buffer.element_size());
  }
  {
    std::vector<at::Tensor> one{defined};
    works.push_back(impl_->pg->allreduce(one));
  }
  for (const auto& w : works) impl_->wait(w, options_, "gradient all-reduce");
  stats.buckets = static_cast<int64_t>(buffers.size());
  const double scale = 1.0 / options_.world_size;
  for (size_t i = 0; i < parameters.size(); ++i) {
    at::Tensor p = parameters[i];
    if (defined_ptr[i] == 0.0f) continue;  // unused everywhere: the optimizer skips it, as alone
    at::Tensor mean = buffers[slots[i].bucket].narrow(0, slots[i].offset, p.numel()).view(p.sizes());
    if (p.grad().defined()) {
      p.mutable_grad().copy_(mean).mul_(scale);
    } else {
      p.mutable_grad() = mean.mul(scale);
    }
  }
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

void ProcessGroup::average(const std::vector<at::Tensor>& tensors) {
  std::vector<at::Tensor> floating;
  for (const at::Tensor& t : tensors) {
    if (t.defined() && t.numel() > 0 && t.is_floating_point()) floating.push_back(t);
  }
  if (floating.empty()) return;
  std::vector<at::Tensor> flat;
  for (const at::Tensor& t : floating) flat.push_back(t.reshape({-1}).to(at::kDouble));
  at::Tensor buffer = at::cat(flat);
  impl_->allreduce({buffer}, c10d::ReduceOp::SUM, options_, "average");
  buffer.div_(options_.world_size);
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (const at::Tensor& t : floating) {
    t.copy_(buffer.narrow(0, offset, t.numel()).view(t.sizes()));
    offset += t.numel();
  }
}

std::vector<double> ProcessGroup::sum(const std::vector<double>& v) {
  at::Tensor t = at::tensor(v, at::kDouble);
  impl_->allreduce({t}, c10d::ReduceOp::SUM, options_, "sum");
  return {t.data_ptr<double>(), t.data_ptr<double>() + t.numel()};
}

std::vector<double> ProcessGroup::max(const std::vector<double>& v) {
  at::Tensor t = at::tensor(v, at::kDouble);
  impl_->allreduce({t}, c10d::ReduceOp::MAX, options_, "max");
  return {t.data_ptr<double>(), t.data_ptr<double>() + t.numel()};
}

std::vector<double> ProcessGroup::min(const std::vector<double>& v) {
  at::Tensor t = at::tensor(v, at::kDouble);
  impl_->allreduce({t}, c10d::ReduceOp::MIN, options_, "min");
  return {t.data_ptr<double>(), t.data_ptr<double>() + t.numel()};
}

void ProcessGroup::barrier() { impl_->wait(impl_->pg->barrier(), options_, "barrier"); }

std::vector<std::string> ProcessGroup::all_gather(const std::string& key, const std::string& mine) {
  const std::string base = "stal3d/" + key + "/";
  // Each share carries its rank and a seal keyed by the job's secret: a share that was changed, or
  // written by a process that is not a rank of this job, stops the exchange naming the rank.
  const std::string sealed = impl_->secret.seal(key, options_.rank, mine);
  impl_->store->set(base + std::to_string(options_.rank), std::vector<uint8_t>(sealed.begin(), sealed.end()));
  std::vector<std::string> all;
  for (int r = 0; r < options_.world_size; ++r) {
    if (r == options_.rank) {
      all.push_back(mine);
      continue;
    }
    std::vector<uint8_t> bytes;
    try {
      bytes = impl_->store->get(base + std::to_string(r));
    } catch (const std::exception& e) {
      TORCH_CHECK(false, "distributed: ", where(options_), " did not receive '", key, "' from rank ", r, " within ",
                  options_.timeout_s, " s: ", e.what());
    }
    all.push_back(impl_->secret.open(key, r, std::string(bytes.begin(), bytes.end())));
  }
  // Everyone has read every value before any is dropped from the store.
  barrier();
  impl_->store->deleteKey(base + std::to_string(options_.rank));
  return all;
}

}  // namespace stal3d::trainers::dist
