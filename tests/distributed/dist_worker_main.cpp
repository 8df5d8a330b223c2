// One rank of the distributed tests, started by them with RANK / WORLD_SIZE / MASTER_ADDR /
// MASTER_PORT in the environment:
//   stal3d_dist_worker sync  <out_dir>   broadcast, K averaged steps of the toy problem, collectives
//   stal3d_dist_worker crash <out_dir>   rank 1 dies after one step; rank 0 must get an error
//   stal3d_dist_worker tamper <out_dir>  rank 1 forges its share of an exchange; rank 0 must refuse it
//   stal3d_dist_worker probe <out_dir>   not a rank: connects to the job's store with the
//                                        STAL3D_DIST_TOKEN it has (maybe none); must be refused
//   stal3d_dist_worker sync_stranger ... sync, but rank 0 (the store's host) stays until the
//                                        probe is done, so the probe cannot arrive after the job
//   stal3d_dist_worker dsnorm <out_dir>  DSNorm's held (inactive-domain) statistics averaged over
//                                        the ranks: rank r's are r + 1, its live ones 10 (r + 1)
// Results go to <out_dir>/rank<r>.*; exit status 0 = the scenario ran as designed.

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <unistd.h>

#include <fstream>
#include <iostream>
#include <string>

#include <torch/csrc/distributed/c10d/PrefixStore.hpp>

#include <chrono>
#include <thread>

#include "distributed/toy_problem.h"
#include "stal3d/common/runtime.h"
#include "stal3d/config/model_config.h"
#include "stal3d/trainers/adaptation/dsnorm_method.h"
#include "stal3d/trainers/distributed/replicas.h"
#include "stal3d/trainers/distributed/auth_store.h"
#include "stal3d/trainers/distributed/job_secret.h"
#include "stal3d/trainers/distributed/process_group.h"

using namespace stal3d;
using namespace stal3d::test;

namespace {

void write_params(const std::string& path, const toy::Params& p) {
  std::ofstream out(path, std::ios::binary);
  for (const at::Tensor& t : p.all) {
    const at::Tensor c = t.detach().contiguous();
    out.write(reinterpret_cast<const char*>(c.data_ptr<float>()), static_cast<std::streamsize>(c.numel() * 4));
  }
}

void step(trainers::dist::ProcessGroup& pg, toy::Params& p, trainers::AdamOneCycle& opt, int64_t s) {
  opt.zero_grad();
  const auto [x, y] = toy::data(s, pg.world_size());
  toy::rank_loss(p, x.narrow(0, pg.rank() * toy::kRows, toy::kRows), y.narrow(0, pg.rank() * toy::kRows, toy::kRows),
                 pg.rank())
      .backward();
  pg.average_gradients(p.all);
  opt.step(s);
}

bool is_running_stat(const std::string& key) {
  return key.find("running_mean") != std::string::npos || key.find("running_var") != std::string::npos;
}

// The held source statistics (after the method's average) to <me>.held.bin, the live target ones
// to <me>.live.bin.
void dsnorm_scenario(trainers::dist::ProcessGroup& pg, const std::string& me) {
  nn::SecondIoU model(
      config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/second_iou_lite.json").model);
  trainers::DsNormMethod dsnorm;
  nn::Detector detector = nn::as_detector(model);
  nn::LossComposer losses;
  dsnorm.start_adaptation(detector, losses);
  const float r = static_cast<float>(pg.rank() + 1);
  at::NoGradGuard no_grad;
  for (const bool target : {false, true}) {
    dsnorm.set_domain(target);
    for (const auto& b : model->named_buffers())
      if (is_running_stat(b.key())) b.value().fill_(target ? 10 * r : r);
  }
  const trainers::Replicas replicas(std::shared_ptr<trainers::dist::ProcessGroup>(&pg, [](auto*) {}));
  dsnorm.average_statistics(replicas);
  std::ofstream held(me + ".held.bin", std::ios::binary), live(me + ".live.bin", std::ios::binary);
  for (const auto& [k, v] : dsnorm.checkpoint_tensors()) {
    if (k.rfind("dsnorm_source/", 0) != 0 || !is_running_stat(k)) continue;
    const at::Tensor c = v.to(at::kFloat).contiguous();
    held.write(reinterpret_cast<const char*>(c.data_ptr<float>()), static_cast<std::streamsize>(c.numel() * 4));
  }
  for (const auto& b : model->named_buffers()) {
    if (!is_running_stat(b.key())) continue;
    const at::Tensor c = b.value().to(at::kFloat).contiguous();
    live.write(reinterpret_cast<const char*>(c.data_ptr<float>()), static_cast<std::streamsize>(c.numel() * 4));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: stal3d_dist_worker sync|crash|tamper|probe <out_dir>\n";
    return 2;
  }
  RuntimeOptions ro;
  ro.num_threads = 1;
  init_runtime(ro);
  const std::string scenario = argv[1], out = argv[2];
  trainers::dist::DistOptions o = trainers::dist::dist_options_from_env();
  o.timeout_s = 30;
  o.bucket_bytes = 100;  // several buckets even for this small model
  if (scenario == "probe") {
    try {
      trainers::dist::AuthStore store(o.master_addr, o.master_port, o.token, std::chrono::seconds(30));
      store.set("probe", {1});
      return 4;  // admitted: the store let a stranger in
    } catch (const std::exception& e) {
      std::ofstream(out + "/probe.error") << e.what() << "\n";
      std::ofstream(out + "/probe.done") << "done\n";
      return 0;
    }
  }
  try {
    trainers::dist::ProcessGroup pg(o);
    const std::string me = out + "/rank" + std::to_string(pg.rank());
    toy::Params p = toy::init(1000 + static_cast<uint64_t>(pg.rank()));  // different until broadcast
    pg.broadcast(p.all);
    trainers::AdamOneCycle opt(p.all, toy::optim());
    if (scenario == "sync" || scenario == "sync_stranger") {
      for (int64_t s = 0; s < toy::kSteps; ++s) step(pg, p, opt, s);
      write_params(me + ".bin", p);
      std::ofstream f(me + ".txt");
      for (const std::string& s : pg.all_gather("names", "rank-" + std::to_string(pg.rank()) + "-says-hi")) f << s << "\n";
      f << "sum " << pg.sum({1.0, static_cast<double>(pg.rank())})[1] << "\n";
      f << "max " << pg.max({static_cast<double>(pg.rank())})[0] << "\n";
      f << "min " << pg.min({static_cast<double>(pg.rank())})[0] << "\n";
      f << "unused_grad_defined " << p.all[5].grad().defined() << "\n";
      pg.barrier();
      if (scenario == "sync_stranger" && pg.rank() == 0) {
        // A fast job can end before a probe on a loaded machine even connects; the bound keeps
        // an admitted (hanging) probe from holding the test forever.
        const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
        while (!std::ifstream(out + "/probe.done") && std::chrono::steady_clock::now() < give_up)
          std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      return 0;
    }
    if (scenario == "dsnorm") {
      dsnorm_scenario(pg, me);
      pg.barrier();
      return 0;
    }
    if (scenario == "tamper") {
      if (pg.rank() == 1) {
        // Write a share under rank 1's key that was sealed with another secret.
        auto store = c10::make_intrusive<trainers::dist::AuthStore>(o.master_addr, o.master_port, o.token,
                                                                    std::chrono::seconds(30));
        c10d::PrefixStore job(trainers::dist::JobSecret(o.token).key_prefix(), store);
        const std::string forged = trainers::dist::JobSecret("not the job's").seal("names", 1, "rank-1-says-hi");
        job.set("stal3d/names/1", std::vector<uint8_t>(forged.begin(), forged.end()));
        std::this_thread::sleep_for(std::chrono::seconds(3));
        return 0;
      }
      try {
        pg.all_gather("names", "rank-0-says-hi");
      } catch (const c10::Error& e) {
        std::ofstream(me + ".error") << e.what_without_backtrace() << "\n";
        return 0;
      }
      return 4;  // merged the forged share
    }
    if (scenario == "crash") {
      step(pg, p, opt, 0);
      if (pg.rank() == 1) ::_exit(3);  // dies without a word, as a killed process does
      try {
        for (int64_t s = 1; s < 1000; ++s) step(pg, p, opt, s % toy::kSteps);
      } catch (const c10::Error& e) {
        std::ofstream(me + ".error") << e.what_without_backtrace() << "\n";
        return 0;
      }
      return 4;  // kept training alone: the failure was not noticed
    }
  } catch (const std::exception& e) {
    std::cerr << "worker: " << e.what() << "\n";
    return 1;
  }
  return 2;
}
