# The trainers are part of libstal3d.so.
target_sources(stal3d PRIVATE
  optim/one_cycle.cpp)
