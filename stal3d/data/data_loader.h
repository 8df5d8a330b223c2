#pragma once
// A prefetching, multi-threaded loader of Batches. Everything random is a function of (seed, epoch,
// frame index): the order (seed, epoch), each frame's augmentation and point shuffle (its own rng),
// so the batches do not depend on the number of worker threads. Source and target loaders drawn in
// lockstep (same set_epoch, one next() each per iteration) give joint epochs.
//
//   DataLoader loader(dataset, options, pipeline);
//   loader.set_epoch(e);
//   while (auto batch = loader.next()) model->forward(*batch);

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "stal3d/data/augment/pipeline.h"
#include "stal3d/data/collate.h"
#include "stal3d/data/dataset.h"

namespace stal3d::data {

struct LoaderOptions {
  int64_t batch_size = 1; bool shuffle = false; bool augment = false; bool drop_last = false;
  int64_t num_workers = 1; int64_t prefetch_batches = 2; uint64_t seed = 0; bool is_target = false;
  VoxelGridOptions voxels;
  // Shuffle each frame's points before voxelization (training; OpenPCDet's shuffle_points).
  bool shuffle_points = false;
  // Data-parallel rank `shard_rank` of `shard_count`: each epoch's order is split by data::shard_order
  // (equal batch counts on every rank; the tail is padded unless drop_last).
  int64_t shard_rank = 0;
  int64_t shard_count = 1;
};

// The rng of one frame in one epoch (splitmix64 of seed, epoch, frame index).
std::mt19937_64 frame_rng(uint64_t seed, int64_t epoch, int64_t frame_index);

class DataLoader {
 public:
  DataLoader(std::shared_ptr<const Dataset> dataset, LoaderOptions options,
             std::shared_ptr<AugmentationPipeline> augment = nullptr);
  ~DataLoader();
  DataLoader(const DataLoader&) = delete;
  DataLoader& operator=(const DataLoader&) = delete;

  void set_epoch(int64_t epoch);          // order and all randomness = f(seed, epoch, frame index): thread count never changes batches
  // A further pass over the data within one epoch (a source loader cycled under a longer target
  // epoch): the curriculum follows `epoch`, order and randomness f(seed, epoch, pass, frame index);
  // pass 0 is set_epoch(epoch).
  void set_epoch(int64_t epoch, int64_t pass);
  void set_indices(std::vector<int64_t> indices);   // restrict to a subset (sharding); default all
  int64_t num_batches() const;
  std::optional<nn::Batch> next();        // std::nullopt at the end of the epoch

  // The dataset indices of batch b in the current epoch's order.
  std::vector<int64_t> batch_indices(int64_t b) const;
  // Builds one batch synchronously (what the workers run).
  nn::Batch make_batch(int64_t b) const;
  int64_t epoch() const { return epoch_; }
  int64_t pass() const { return pass_; }
  const std::shared_ptr<const Dataset>& dataset() const { return dataset_; }

 private:
  void stop_workers();
  void start_workers();
  void worker_loop();

  std::shared_ptr<const Dataset> dataset_;
  LoaderOptions options_;
  std::shared_ptr<AugmentationPipeline> augment_;
  std::vector<int64_t> indices_;
  std::vector<int64_t> order_;
  int64_t epoch_ = 0;
  int64_t pass_ = 0;
  uint64_t pass_seed_ = 0;  // options_.seed mixed with pass_
  int64_t cursor_ = 0;   // next batch next() returns

  // Worker state.
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable produced_, consumed_;
  int64_t next_claim_ = 0;
  bool stopping_ = false;
  std::map<int64_t, nn::Batch> ready_;
  std::map<int64_t, std::exception_ptr> errors_;
};

}  // namespace stal3d::data
