# The torch::nn modules are part of libstal3d.so.
target_sources(stal3d PRIVATE
  sparse/sparse_tensor.cpp
  sparse/sparse_conv.cpp
  sparse/sparse_batch_norm.cpp
  backbones_3d/voxel_backbone8x.cpp)
