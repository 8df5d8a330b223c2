// Collate (voxels, batch-indexed coords, padded GT) against per-frame voxelization, and the loader:
// same seed -> same batches for any worker count, epochs reorder, subsets, drop_last, zero-box frames.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <set>
#include <sstream>
#include <thread>

#include "data_fixtures.h"
#include "stal3d/config/model_config.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/data_loader.h"
#include "stal3d/data/dataset.h"
#include "stal3d/ops/voxelize.h"

namespace stal3d::test {
namespace {
using namespace stal3d::data;

VoxelGridOptions grid(int64_t max_points = 5, int64_t max_voxels = 16000) {
  return {{0.2, 0.2, 0.3}, {-40, -20, -2, 40, 20, 4}, max_points, max_voxels};
}

// A custom dataset of synthetic frames on disk: frame i has i % 4 boxes (frame 0 has none).
std::shared_ptr<Dataset> synthetic_dataset(const std::string& name, int n) {
  const std::string root = scratch_dir(name);
  for (int i = 0; i < n; ++i) {
    const Frame f = synthetic_frame(1000 + i, i % 4, 80, 1500);
    const std::string id = "s" + std::to_string(i);
    write_floats(root + "/points/" + id + ".bin",
                 std::vector<float>(f.points.data_ptr<float>(), f.points.data_ptr<float>() + f.points.numel()));
    std::ostringstream lab;
    lab.precision(9);
    for (int64_t k = 0; k < f.gt_boxes.size(0); ++k) {
      for (int d = 0; d < 7; ++d) lab << f.gt_boxes[k][d].item<float>() << " ";
      lab << "Car\n";
    }
    write_text(root + "/labels/" + id + ".txt", lab.str());
  }
  DatasetConfig c;
  c.name = name;
  c.format = "custom";
  c.root = root;
  c.class_names = {"Car"};
  c.point_features = {"x", "y", "z", "intensity"};
  c.point_cloud_range = {-40, -20, -2, 40, 20, 4};
  c.augmentations = data::parse_augmentations(nlohmann::json::parse(R"([
    {"name": "random_object_scaling", "scale": [0.9, 1.1]},
    {"name": "random_world_flip"}, {"name": "random_world_rotation", "angle": [-0.78, 0.78]},
    {"name": "random_world_scaling", "scale": [0.95, 1.05]}])"), "test", c.class_names);
  return make_dataset(c, "train");
}

void expect_equal(const nn::Batch& a, const nn::Batch& b) {
  EXPECT_EQ(a.frame_ids, b.frame_ids);
  ASSERT_EQ(a.voxels.sizes(), b.voxels.sizes());
  EXPECT_TRUE(a.voxels.equal(b.voxels));
  EXPECT_TRUE(a.coords.equal(b.coords));
  EXPECT_TRUE(a.num_points.equal(b.num_points));
  EXPECT_TRUE(a.gt_boxes.equal(b.gt_boxes));
  EXPECT_TRUE(a.gt_classes.equal(b.gt_classes));
}

TEST(Collate, MatchesPerFrameVoxelizationAndPadsBoxes) {
  std::vector<Frame> frames{synthetic_frame(1, 2), synthetic_frame(2, 0), synthetic_frame(3, 4)};
  frames[2].gt_classes = at::tensor({1, -1, 1, 1}, at::kLong);
  const auto g = grid();
  const nn::Batch batch = collate(frames, g, true, nullptr);
  EXPECT_EQ(batch.batch_size, 3);
  EXPECT_EQ(batch.frame_ids, (std::vector<std::string>{frames[0].id, frames[1].id, frames[2].id}));
  EXPECT_TRUE(batch.is_target.all().item<bool>());
  EXPECT_EQ(batch.coords.scalar_type(), at::kInt);
  int64_t offset = 0;
  for (int64_t b = 0; b < 3; ++b) {
    auto [v, c, n] = ops::voxelize(frames[b].points, g.voxel_size, g.point_cloud_range, 5, 16000);
    const int64_t nv = v.size(0);
    EXPECT_TRUE(batch.voxels.narrow(0, offset, nv).equal(v));
    EXPECT_TRUE(batch.num_points.narrow(0, offset, nv).equal(n));
    EXPECT_TRUE(batch.coords.narrow(0, offset, nv).select(1, 0).eq(b).all().item<bool>());
    EXPECT_TRUE(batch.coords.narrow(0, offset, nv).narrow(1, 1, 3).equal(c));
    offset += nv;
    // Round trip of the labels: trimming the class-0 padding rows gives the frame's boxes back.
    const at::Tensor keep = batch.gt_classes[b].ne(0);
    EXPECT_TRUE(batch.gt_boxes[b].index({keep}).equal(frames[b].gt_boxes));
    EXPECT_TRUE(batch.gt_classes[b].index({keep}).equal(frames[b].gt_classes));
    EXPECT_TRUE(batch.gt_boxes[b].index({keep.logical_not()}).eq(0).all().item<bool>());
    // The raw points travel with the batch, the frame's own tensor when nothing reorders them.
    EXPECT_TRUE(batch.points[b].equal(frames[b].points));
    EXPECT_EQ(batch.points[b].data_ptr(), frames[b].points.data_ptr()) << "a reference, not a copy";
  }
  ASSERT_EQ(batch.points.size(), 3u);
  EXPECT_EQ(offset, batch.voxels.size(0));
  EXPECT_EQ(batch.gt_boxes.sizes(), (at::IntArrayRef{3, 4, 7}));
  // All-empty frames still give one padding row.
  const nn::Batch empty = collate({frames[1]}, g, false, nullptr);
  EXPECT_EQ(empty.gt_boxes.sizes(), (at::IntArrayRef{1, 1, 7}));
  EXPECT_FALSE(empty.is_target.any().item<bool>());
}

TEST(Collate, VoxelGridFromTheModelConfig) {
  const auto model = config::load_model_config(std::string(STAL3D_SOURCE_DIR) + "/configs/models/second_iou_da.json");
  const auto train = config::voxel_grid(model, true), test = config::voxel_grid(model, false);
  EXPECT_EQ(train.voxel_size, (std::vector<double>{0.1, 0.1, 0.15}));
  EXPECT_EQ(train.point_cloud_range, (std::vector<double>{-75.2, -75.2, -2.0, 75.2, 75.2, 4.0}));
  EXPECT_EQ(train.max_points_per_voxel, 5);
  EXPECT_EQ(train.max_voxels, 80000);  // ST3D's DA configs
  EXPECT_EQ(test.max_voxels, 90000);
}

TEST(Collate, PointShuffleKeepsTheVoxelSet) {
  const std::vector<Frame> frames{synthetic_frame(4)};
  const auto g = grid(64);  // no slot overflow: the voxel set is order independent
  std::mt19937_64 rng(5);
  const nn::Batch a = collate(frames, g, false, nullptr), b = collate(frames, g, false, &rng);
  ASSERT_EQ(a.coords.size(0), b.coords.size(0));
  EXPECT_FALSE(a.coords.equal(b.coords));  // first-come order changed
  auto key = [](const at::Tensor& c) {
    const at::Tensor l = c.to(at::kLong);
    return std::get<0>(at::sort(l.select(1, 1) * 1000000 + l.select(1, 2) * 1000 + l.select(1, 3)));
  };
  EXPECT_TRUE(key(a.coords).equal(key(b.coords)));
  EXPECT_EQ(a.num_points.sum().item<int64_t>(), b.num_points.sum().item<int64_t>());
  // The batch's points are the shuffled ones the voxels were made of: the same rows, reordered.
  ASSERT_EQ(b.points.size(), 1u);
  EXPECT_FALSE(b.points[0].equal(frames[0].points));
  auto rows = [](const at::Tensor& p) {
    return std::get<0>(at::sort(p.select(1, 0) * 1e6 + p.select(1, 1) * 1e3 + p.select(1, 2)));
  };
  EXPECT_TRUE(rows(b.points[0]).equal(rows(frames[0].points)));
}

TEST(DataLoader, SameSeedSameBatchesForAnyWorkerCount) {
  auto ds = synthetic_dataset("loader_det", 7);
  auto pipeline = make_augmentation_pipeline(*ds);
  LoaderOptions opt;
  opt.batch_size = 2;
  opt.shuffle = true;
  opt.augment = true;
  opt.shuffle_points = true;
  opt.seed = 9;
  opt.voxels = grid();
  std::vector<std::vector<nn::Batch>> runs;
  for (int64_t workers : {0, 1, 2}) {
    opt.num_workers = workers;
    DataLoader loader(ds, opt, pipeline);
    loader.set_epoch(3);
    EXPECT_EQ(loader.num_batches(), 4);
    std::vector<nn::Batch> batches;
    while (auto b = loader.next()) batches.push_back(*b);
    runs.push_back(batches);
  }
  ASSERT_EQ(runs[0].size(), 4u);
  std::multiset<std::string> seen;
  for (size_t i = 0; i < 4; ++i) {
    for (const auto& id : runs[0][i].frame_ids) seen.insert(id);
    expect_equal(runs[0][i], runs[1][i]);
    expect_equal(runs[0][i], runs[2][i]);
  }
  EXPECT_EQ(seen.size(), 7u);
  EXPECT_EQ(std::set<std::string>(seen.begin(), seen.end()).size(), 7u);  // each frame once
  // Another epoch: another order and other augmentations.
  opt.num_workers = 2;
  DataLoader loader(ds, opt, pipeline);
  loader.set_epoch(4);
  std::vector<std::string> order3, order4;
  for (const auto& b : runs[0]) order3.insert(order3.end(), b.frame_ids.begin(), b.frame_ids.end());
  while (auto b = loader.next()) order4.insert(order4.end(), b->frame_ids.begin(), b->frame_ids.end());
  EXPECT_NE(order3, order4);
  // Back to epoch 3 on the same loader: the same batches again.
  loader.set_epoch(3);
  for (size_t i = 0; i < 4; ++i) expect_equal(*loader.next(), runs[0][i]);
  EXPECT_FALSE(loader.next().has_value());
}

// A dataset that counts its loads (the loader's workers call load()).
class CountingDataset : public Dataset {
 public:
  explicit CountingDataset(std::shared_ptr<Dataset> inner)
      : Dataset(inner->config(), inner->split()), inner_(std::move(inner)) {
    ids_ = inner_->frame_ids();
  }
  Frame load(int64_t i) const override {
    ++loads;
    return inner_->load(i);
  }
  bool has_labels() const override { return inner_->has_labels(); }
  data::FrameAnnotations annotations(int64_t i) const override { return inner_->annotations(i); }
  KittiCalib calib(int64_t i) const override { return inner_->calib(i); }
  mutable std::atomic<int64_t> loads{0};

 private:
  std::shared_ptr<Dataset> inner_;
};

// The loader's queue is bounded. A consumer that stops reading holds at most
// prefetch_batches batches built ahead of it, whatever the workers could do meanwhile.
TEST(DataLoader, WorkersStayWithinThePrefetchWindowOfASlowConsumer) {
  auto ds = std::make_shared<CountingDataset>(synthetic_dataset("loader_bound", 12));
  LoaderOptions opt;
  opt.batch_size = 1;
  opt.num_workers = 2;
  opt.prefetch_batches = 3;
  opt.voxels = grid();
  DataLoader loader(ds, opt);
  loader.set_epoch(0);
  ASSERT_TRUE(loader.next().has_value());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_LE(ds->loads.load(), 1 + 3) << "batch 0 taken, at most 3 ahead of it";
  EXPECT_GE(ds->loads.load(), 2) << "the workers do build ahead";
  int64_t taken = 1;
  while (loader.next()) ++taken;
  EXPECT_EQ(taken, 12);
  EXPECT_EQ(ds->loads.load(), 12) << "each frame loaded once";
}

TEST(DataLoader, SubsetsDropLastAndUnshuffledOrder) {
  auto ds = synthetic_dataset("loader_subset", 5);
  LoaderOptions opt;
  opt.batch_size = 2;
  opt.num_workers = 2;
  opt.voxels = grid();
  DataLoader loader(ds, opt);
  EXPECT_EQ(loader.num_batches(), 3);
  std::vector<std::string> ids;
  while (auto b = loader.next()) {
    ids.insert(ids.end(), b->frame_ids.begin(), b->frame_ids.end());
    EXPECT_FALSE(b->is_target.any().item<bool>());
  }
  EXPECT_EQ(ids, ds->frame_ids());
  opt.drop_last = true;
  opt.is_target = true;
  DataLoader dropping(ds, opt);
  EXPECT_EQ(dropping.num_batches(), 2);
  dropping.set_indices({4, 0, 2});
  EXPECT_EQ(dropping.num_batches(), 1);
  const auto b = dropping.next();
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->frame_ids, (std::vector<std::string>{"s4", "s0"}));
  EXPECT_TRUE(b->is_target.all().item<bool>());
  EXPECT_FALSE(dropping.next().has_value());
  STAL3D_EXPECT_THROWS_WITH(dropping.set_indices({7}), "index 7 out of range [0, 5)");
}

TEST(DataLoader, ErrorsReachTheCaller) {
  auto ds = synthetic_dataset("loader_error", 3);
  std::filesystem::resize_file(ds->config().root + "/points/s1.bin", 10);
  LoaderOptions opt;
  opt.num_workers = 2;
  opt.voxels = grid();
  DataLoader loader(ds, opt);
  EXPECT_TRUE(loader.next().has_value());
  STAL3D_EXPECT_THROWS_WITH(loader.next(), "s1.bin' has 10 bytes");
  EXPECT_TRUE(loader.next().has_value());
}

}  // namespace
}  // namespace stal3d::test
