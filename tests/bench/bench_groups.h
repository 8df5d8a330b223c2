#pragma once
// Benchmark groups that live in their own files.
#include <string>

#include "bench_util.h"

namespace stal3d::bench {

void bench_sparse_conv(Report& report, const std::string& frame);
void bench_eval(Report& report);
void bench_detector(Report& report, const std::string& frame);
// PV-RCNN (OpenPCDet's KITTI config) on the same frame: inference, train step, stage breakdown.
void bench_pv_rcnn(Report& report, const std::string& frame);
void bench_sim(Report& report);
// `frame`: a velodyne file of a KITTI training folder; every frame of that folder is used.
void bench_data(Report& report, const std::string& frame);
// Resident-memory growth of a 500-frame inference loop (`frame`'s folder supplies the frames).
void bench_memory(Report& report, const std::string& frame);
void bench_train_memory(Report& report);
// Data-parallel training through `stal3d train --nproc 2` (lite and DA models).
void bench_dist(Report& report);

}  // namespace stal3d::bench
