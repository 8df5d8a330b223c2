#include "stal3d/modules/dense_heads/anchor_generator.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

namespace stal3d::nn {

int64_t anchors_per_location(const std::vector<AnchorClassConfig>& classes) {
  int64_t a = 0;
  for (const auto& c : classes) a += static_cast<int64_t>(c.sizes.size() * c.rotations.size() * c.bottom_heights.size());
  return a;
}

at::Tensor generate_anchors(const std::vector<AnchorClassConfig>& classes, const std::vector<int64_t>& feature_size,
                            const std::vector<double>& range, at::Tensor* class_of_anchor) {
  TORCH_CHECK(feature_size.size() == 2 && feature_size[0] > 1 && feature_size[1] > 1,
              "generate_anchors: feature_size must be (W, H) with at least 2 cells each");
  TORCH_CHECK(range.size() == 6, "generate_anchors: point_cloud_range must have 6 values");
  TORCH_CHECK(!classes.empty(), "generate_anchors: no anchor classes configured");
  const int64_t w = feature_size[0], h = feature_size[1];
  const int64_t a = anchors_per_location(classes);
  at::Tensor anchors = at::empty({h, w, a, 7}, at::kFloat);
  at::Tensor labels = at::empty({h, w, a}, at::kLong);
  float* out = anchors.data_ptr<float>();
  int64_t* lab = labels.data_ptr<int64_t>();
  // align_center false: both borders carry anchors.
  const double x_step = (range[3] - range[0]) / static_cast<double>(w - 1);
  const double y_step = (range[4] - range[1]) / static_cast<double>(h - 1);
  for (int64_t iy = 0; iy < h; ++iy) {
    for (int64_t ix = 0; ix < w; ++ix) {
      int64_t k = 0;
      for (size_t c = 0; c < classes.size(); ++c) {
        const auto& cls = classes[c];
        for (const double bottom : cls.bottom_heights)
          for (const auto& size : cls.sizes) {
            TORCH_CHECK(size.size() == 3, "anchor class '", cls.name, "': each size must be [dx, dy, dz]");
            for (const double rot : cls.rotations) {
              float* p = out + ((iy * w + ix) * a + k) * 7;
              p[0] = static_cast<float>(range[0] + ix * x_step);
              p[1] = static_cast<float>(range[1] + iy * y_step);
              p[2] = static_cast<float>(bottom + size[2] / 2);
              p[3] = static_cast<float>(size[0]);
              p[4] = static_cast<float>(size[1]);
              p[5] = static_cast<float>(size[2]);
              p[6] = static_cast<float>(rot);
              lab[(iy * w + ix) * a + k] = static_cast<int64_t>(c) + 1;
              ++k;
            }
          }
      }
    }
  }
  if (class_of_anchor) *class_of_anchor = labels.reshape({-1});
  return anchors.reshape({-1, 7});
}

}  // namespace stal3d::nn
