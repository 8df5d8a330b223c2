#pragma once
// The Conv1d stacks of OpenPCDet's RoI heads (SECOND-IoU's IoU head, PV-RCNN's head): built in
// OpenPCDet's child order so state-dict keys match, and run with Dropout masks drawn from a
// caller's generator.

#include <ATen/core/Generator.h>
#include <ATen/core/Tensor.h>
#include <c10/util/Optional.h>
#include <torch/nn/modules/container/sequential.h>

#include <cstdint>
#include <vector>

namespace stal3d::nn {

// Conv1d(k = 1, no bias) -> BatchNorm1d -> ReLU per width, with Dropout(dropout) after every layer
// but the last (`dropout_after_all_but_last`, OpenPCDet's shared_fc) or after the first only
// (make_fc_layers); no Dropout when dropout is 0.
void append_fc(torch::nn::Sequential& seq, int64_t in, const std::vector<int64_t>& widths, double dropout,
               bool dropout_after_all_but_last);

// xavier-normal weights and zero biases on every Conv1d of `module` (OpenPCDet init_weights('xavier')).
void init_conv1d_xavier(torch::nn::Module& module);

// The layers of `seq` in order; a Dropout layer draws its mask from `generator` (the global one
// when none is given), as torch::dropout does on the CPU: Bernoulli(1 - p) noise scaled by 1 / (1 - p).
at::Tensor run_layers(torch::nn::Sequential& seq, at::Tensor x, const c10::optional<at::Generator>& generator);

}  // namespace stal3d::nn
