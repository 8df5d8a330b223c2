// The `data` benchmark group: frames per second of load + augment (the ST3D target list: ROS,
// object rotation, flips, world rotation / scaling) + point shuffle + voxelize (DA grid, 80k train
// voxels) through the DataLoader, on the real KITTI frames, with 1 and 2 worker threads (one
// intra-op thread each). Target: 20 frames/s, so the loader never starves training on 2 cores.

#include <chrono>
#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include "bench_groups.h"
#include "bench_util.h"
#include "stal3d/common/atomic_file.h"
#include "stal3d/data/data_loader.h"

namespace stal3d::bench {

void bench_data(Report& report, const std::string& frame) {
  namespace fs = std::filesystem;
  // frame = <root>/training/velodyne/<id>.bin: use every frame of that training folder.
  const fs::path training = fs::path(frame).parent_path().parent_path();
  const fs::path root = fs::temp_directory_path() / ("stal3d_bench_data_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "ImageSets");
  fs::create_directory_symlink(fs::absolute(training), root / "training");
  std::string ids;
  int64_t n = 0;
  for (int rep = 0; rep < 8; ++rep)
    for (const auto& e : fs::directory_iterator(training / "velodyne")) {
      ids += e.path().stem().string() + "\n";
      ++n;
    }
  write_file_atomic((root / "ImageSets" / "train.txt").string(), ids);

  data::DatasetConfig cfg;
  cfg.name = "bench_kitti";
  cfg.format = "kitti";
  cfg.root = root.string();
  cfg.class_names = {"Car", "Pedestrian", "Cyclist"};
  cfg.point_features = {"x", "y", "z"};
  cfg.point_cloud_range = {-75.2, -75.2, -2, 75.2, 75.2, 4};
  cfg.shift_coor = {0, 0, 1.6};
  cfg.augmentations = data::parse_augmentations(nlohmann::json::parse(R"([
    {"name": "random_object_scaling", "scale": [0.95, 1.05]},
    {"name": "random_object_rotation", "prob": 0.8, "angle": [-0.38539816, 0.38539816]},
    {"name": "random_world_flip", "axes": ["x", "y"]},
    {"name": "random_world_rotation", "angle": [-0.78539816, 0.78539816]},
    {"name": "random_world_scaling", "scale": [0.97, 1.03]}])"), "test", cfg.class_names);
  auto dataset = data::make_dataset(cfg, "train");
  auto pipeline = data::make_augmentation_pipeline(*dataset);
  int64_t voxels = 0;
  for (int64_t workers : {1, 2}) {
    data::LoaderOptions o;
    o.batch_size = 1;
    o.shuffle = true;
    o.augment = true;
    o.shuffle_points = true;
    o.num_workers = workers;
    o.prefetch_batches = 4;
    o.voxels = {{0.1, 0.1, 0.15}, {-75.2, -75.2, -2, 75.2, 75.2, 4}, 5, 80000};
    data::DataLoader loader(dataset, o, pipeline);
    loader.set_epoch(0);
    while (loader.next()) {}  // warm-up: page cache, allocator
    loader.set_epoch(1);
    const auto start = std::chrono::steady_clock::now();
    int64_t frames = 0;
    while (auto b = loader.next()) {
      frames += b->batch_size;
      voxels += b->voxels.size(0);
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    report.add("data_load_augment_voxelize_" + std::to_string(workers) + "_thread" + (workers > 1 ? "s" : ""),
               frames / s, "frames/s", 20);
  }
  std::cerr << "# data: " << n << " frames per epoch from " << training << ", " << voxels / (2 * n)
            << " voxels per frame\n";
  fs::remove_all(root);
}

}  // namespace stal3d::bench
