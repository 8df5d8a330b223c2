// DSNorm: each domain's running statistics follow only that domain's batches (against BatchNorm
// layers fed one domain alone), swapping is a bit-exact round trip, the affine parameters are one
// set shared by both domains, and both domains' statistics survive a checkpoint.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/linear.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>

#include <filesystem>

#include "stal3d/modules/norm/domain_batch_norm.h"
#include "stal3d/modules/sparse/sparse_batch_norm.h"
#include "support.h"

namespace stal3d::test {
namespace {

using nn::Domain;

struct TinyNetImpl : torch::nn::Module {
  TinyNetImpl() {
    bn2 = register_module("bn2", torch::nn::BatchNorm2d(torch::nn::BatchNorm2dOptions(3).momentum(0.3)));
    fc = register_module("fc", torch::nn::Linear(3, 4));
    bn1 = register_module("bn1", torch::nn::BatchNorm1d(torch::nn::BatchNorm1dOptions(4).momentum(0.3)));
    sparse = register_module("sparse", nn::SparseBatchNorm(4));
  }
  at::Tensor forward(const at::Tensor& x) {  // x [N, 3, H, W]
    const at::Tensor pooled = bn2->forward(x).mean({2, 3});
    return bn1->forward(fc->forward(pooled));
  }
  torch::nn::BatchNorm2d bn2{nullptr};
  torch::nn::Linear fc{nullptr};
  torch::nn::BatchNorm1d bn1{nullptr};
  nn::SparseBatchNorm sparse{nullptr};
};
TORCH_MODULE(TinyNet);

using DomainBatchNorm = SeededTest;

TEST_F(DomainBatchNorm, FindsEveryBatchNormLayer) {
  TinyNet net;
  nn::DomainBatchNorm dsn(*net);
  EXPECT_EQ(dsn.layer_names(), (std::vector<std::string>{"bn2", "bn1", "sparse"}));
  const auto stats = dsn.target_statistics();
  EXPECT_EQ(stats.size(), 9u);
  EXPECT_TRUE(stats.contains("sparse.running_var"));
  EXPECT_TRUE(stats.contains("bn2.num_batches_tracked"));
}

TEST_F(DomainBatchNorm, EachDomainTracksOnlyItsOwnBatches) {
  TinyNet net;
  // References: the same layers fed one domain each. The fc layer is shared, so bn1's reference
  // input is computed with it.
  torch::nn::BatchNorm2d ref2_src(torch::nn::BatchNorm2dOptions(3).momentum(0.3)),
      ref2_tgt(torch::nn::BatchNorm2dOptions(3).momentum(0.3));
  torch::nn::BatchNorm1d ref1_src(torch::nn::BatchNorm1dOptions(4).momentum(0.3)),
      ref1_tgt(torch::nn::BatchNorm1dOptions(4).momentum(0.3));
  nn::DomainBatchNorm dsn(*net);
  net->train();
  at::NoGradGuard no_grad;
  for (int step = 0; step < 3; ++step) {
    const at::Tensor a = at::randn({6, 3, 4, 4}) * 2 + 1;   // "source"
    const at::Tensor b = at::randn({6, 3, 4, 4}) * 0.5 - 3;  // "target"
    dsn.set_domain(Domain::kSource);
    net->forward(a);
    ref1_src->forward(net->fc->forward(ref2_src->forward(a).mean({2, 3})));
    dsn.set_domain(Domain::kTarget);
    net->forward(b);
    ref1_tgt->forward(net->fc->forward(ref2_tgt->forward(b).mean({2, 3})));
  }
  auto expect_stats = [&](const torch::nn::BatchNorm2d& r2, const torch::nn::BatchNorm1d& r1, const char* what) {
    EXPECT_TRUE(at::equal(net->bn2->running_mean, r2->running_mean)) << what;
    EXPECT_TRUE(at::equal(net->bn2->running_var, r2->running_var)) << what;
    EXPECT_TRUE(at::equal(net->bn1->running_mean, r1->running_mean)) << what;
    EXPECT_TRUE(at::equal(net->bn1->running_var, r1->running_var)) << what;
    EXPECT_EQ(net->bn2->num_batches_tracked.item<int64_t>(), 3) << what;
  };
  expect_stats(ref2_tgt, ref1_tgt, "target active");
  const auto src = dsn.statistics(Domain::kSource);
  EXPECT_TRUE(at::equal(src["bn2.running_mean"], ref2_src->running_mean));
  EXPECT_TRUE(at::equal(src["bn1.running_var"], ref1_src->running_var));
  dsn.set_domain(Domain::kSource);
  expect_stats(ref2_src, ref1_src, "source active");
  EXPECT_FALSE(at::allclose(ref2_src->running_mean, ref2_tgt->running_mean)) << "the test needs distinct domains";
}

TEST_F(DomainBatchNorm, SwapRoundTripIsExactAndAffineIsShared) {
  TinyNet net;
  nn::DomainBatchNorm dsn(*net);
  const size_t num_params = net->parameters().size();
  const void* weight = net->bn2->weight.data_ptr();
  {
    at::NoGradGuard no_grad;
    net->bn2->running_mean.uniform_();
    net->sparse->running_var.uniform_(1, 2);
    dsn.set_domain(Domain::kTarget);
    net->bn2->running_mean.normal_();
    net->sparse->running_var.uniform_(3, 4);
  }
  const at::Tensor tgt_mean = net->bn2->running_mean.clone(), tgt_var = net->sparse->running_var.clone();
  const auto src = dsn.statistics(Domain::kSource);
  for (int i = 0; i < 3; ++i) {
    dsn.set_domain(Domain::kSource);
    dsn.set_domain(Domain::kSource);  // idempotent
    EXPECT_TRUE(at::equal(net->bn2->running_mean, src["bn2.running_mean"]));
    EXPECT_TRUE(at::equal(net->sparse->running_var, src["sparse.running_var"]));
    dsn.set_domain(Domain::kTarget);
    EXPECT_TRUE(at::equal(net->bn2->running_mean, tgt_mean));
    EXPECT_TRUE(at::equal(net->sparse->running_var, tgt_var));
  }
  // One set of affine parameters: same tensors, and a target-domain backward reaches them.
  EXPECT_EQ(net->parameters().size(), num_params);
  EXPECT_EQ(net->bn2->weight.data_ptr(), weight);
  net->eval();
  const at::Tensor x = at::randn({2, 3, 4, 4});
  net->forward(x).sum().backward();
  ASSERT_TRUE(net->bn2->weight.grad().defined());
  // Eval outputs differ between the domains only through the statistics: with equal statistics
  // they are equal, with the same (shared) weights.
  const at::Tensor out_tgt = net->forward(x).detach();
  dsn.set_domain(Domain::kSource);
  EXPECT_FALSE(at::allclose(net->forward(x).detach(), out_tgt));
  dsn.load_statistics(Domain::kSource, dsn.target_statistics());
  EXPECT_TRUE(at::equal(net->forward(x).detach(), out_tgt));
}

TEST_F(DomainBatchNorm, CheckpointKeepsBothDomains) {
  TinyNet net;
  nn::DomainBatchNorm dsn(*net);
  {
    at::NoGradGuard no_grad;
    net->train();
    net->forward(at::randn({5, 3, 4, 4}));
    dsn.set_domain(Domain::kTarget);
    net->forward(at::randn({5, 3, 4, 4}) + 4);
    net->forward(at::randn({5, 3, 4, 4}) + 4);
  }
  const std::string path = (std::filesystem::temp_directory_path() / "stal3d_dsnorm_ckpt.pt").string();
  {
    torch::serialize::OutputArchive archive;
    net->save(archive);
    dsn.save(archive);
    archive.save_to(path);
  }
  at::manual_seed(7);
  TinyNet net2;
  torch::serialize::InputArchive in;
  in.load_from(path);
  net2->load(in);
  nn::DomainBatchNorm dsn2(*net2);
  dsn2.load(in);
  EXPECT_EQ(dsn2.domain(), Domain::kTarget);
  for (const Domain d : {Domain::kSource, Domain::kTarget}) {
    const auto a = dsn.statistics(d), b = dsn2.statistics(d);
    ASSERT_EQ(a.size(), b.size());
    for (const auto& item : a) EXPECT_TRUE(at::equal(item.value(), b[item.key()])) << item.key();
  }
  dsn2.set_domain(Domain::kSource);
  dsn.set_domain(Domain::kSource);
  EXPECT_TRUE(at::equal(net2->bn1->running_mean, net->bn1->running_mean));
  EXPECT_EQ(net2->bn2->num_batches_tracked.item<int64_t>(), 1);
  std::filesystem::remove(path);

  // Named target statistics into a fresh helper; wrong keys and shapes are named.
  TinyNet net3;
  nn::DomainBatchNorm dsn3(*net3);
  dsn3.load_target_statistics(dsn.target_statistics());
  dsn3.set_domain(Domain::kTarget);
  EXPECT_TRUE(at::equal(net3->bn2->running_var, dsn.target_statistics()["bn2.running_var"]));
  auto missing = dsn.target_statistics();
  missing.erase("bn1.running_mean");
  STAL3D_EXPECT_THROWS_WITH(dsn3.load_target_statistics(missing), "target statistics lack 'bn1.running_mean'");
  auto wrong = dsn.target_statistics();
  wrong["bn2.running_var"] = at::ones({5});
  STAL3D_EXPECT_THROWS_WITH(dsn3.load_target_statistics(wrong), "'bn2.running_var' of the target statistics must be");
  auto extra = dsn.target_statistics();
  extra.insert("head.running_mean", at::ones({2}));
  STAL3D_EXPECT_THROWS_WITH(dsn3.load_target_statistics(extra), "unknown statistic 'head.running_mean'");
}

}  // namespace
}  // namespace stal3d::test
