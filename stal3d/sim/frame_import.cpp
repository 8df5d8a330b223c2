#include "stal3d/sim/frame_import.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "stal3d/common/atomic_file.h"
#include "stal3d/common/string_printf.h"
#include "stal3d/sim/kitti_writer.h"
#include "stal3d/sim/labels.h"

namespace stal3d::sim {

BoxRays box_rays(const std::array<double, 7>& b, const at::Tensor& points) {
  TORCH_CHECK(points.dim() == 2 && points.size(1) >= 3, "box_rays: points must be [N, >= 3], got ", points.sizes());
  const at::Tensor p = points.slice(1, 0, 3).to(at::kDouble).contiguous();  // no copy if it is so already
  const double* xyz = p.data_ptr<double>();
  const double c = std::cos(b[6]), s = std::sin(b[6]);
  const double half[3] = {b[3] / 2, b[4] / 2, b[5] / 2};
  // The sensor in the box's frame.
  const double ox = c * -b[0] + s * -b[1], oy = -s * -b[0] + c * -b[1], oz = -b[2];
  BoxRays r;
  for (int64_t i = 0; i < p.size(0); ++i) {
    const double wx = xyz[3 * i] - b[0], wy = xyz[3 * i + 1] - b[1];
    const double q[3] = {c * wx + s * wy, -s * wx + c * wy, xyz[3 * i + 2] - b[2]};
    if (std::abs(q[0]) <= half[0] && std::abs(q[1]) <= half[1] && std::abs(q[2]) <= half[2]) {
      ++r.visible;
      continue;
    }
    if (q[2] < -half[2] + 0.3) continue;  // the ground and what lies as low as it
    // Where the ray from the sensor through the point enters the box (slabs), in units of the
    // point's own distance: beyond 1 the point lies nearer and hides the box.
    const double o[3] = {ox, oy, oz};
    double t_in = 0, t_out = std::numeric_limits<double>::infinity();
    bool hits = true;
    for (int k = 0; k < 3 && hits; ++k) {
      const double d = q[k] - o[k];
      if (std::abs(d) < 1e-12) {
        hits = std::abs(o[k]) <= half[k];
        continue;
      }
      double t0 = (-half[k] - o[k]) / d, t1 = (half[k] - o[k]) / d;
      if (t0 > t1) std::swap(t0, t1);
      t_in = std::max(t_in, t0);
      t_out = std::min(t_out, t1);
      hits = t_in <= t_out;
    }
    if (hits && t_in > 1) ++r.blocked;
  }
  return r;
}

KittiFrame kitti_frame_of(const LidarFrame& frame, const data::KittiCalib& calib, const data::ImageSize& image) {
  KittiFrame out;
  const at::Tensor xyzi = frame.points.slice(1, 0, 4).to(at::kFloat).contiguous();
  out.xyzi.assign(xyzi.data_ptr<float>(), xyzi.data_ptr<float>() + xyzi.numel());
  // One contiguous copy of the coordinates for every box, not one per box.
  const at::Tensor xyz = frame.points.slice(1, 0, 3).to(at::kDouble).contiguous();
  for (size_t k = 0; k < frame.boxes.size(); ++k) {
    const BoxRays rays = box_rays(frame.boxes[k], xyz);
    out.labels.push_back(label_object(frame.boxes[k], frame.names[k],
                                      occlusion_level(rays.visible + rays.blocked, rays.visible), calib, image));
  }
  return out;
}

std::vector<std::string> import_lidar_frames(const std::vector<LidarFrameFiles>& frames,
                                             const LidarFrameLayout& layout, const std::vector<double>& views_deg,
                                             const data::KittiCalib& calib, const data::ImageSize& image,
                                             const std::string& root) {
  TORCH_CHECK(!frames.empty(), "import-frames: no frames given (--points with --lidar-labels)");
  TORCH_CHECK(!views_deg.empty(), "import-frames: --views needs at least one yaw in degrees");
  for (const double v : views_deg)
    TORCH_CHECK(std::isfinite(v) && v > -360 && v < 360, "import-frames: --views holds ", v,
                ", expected a yaw in degrees within (-360, 360)");
  std::vector<std::string> ids;
  std::string sources;
  for (const LidarFrameFiles& f : frames)
    for (const double view : views_deg) {
      // A view looks along yaw `view`: the frame is turned by -view, so that direction becomes +x.
      LidarFrameLayout l = layout;
      l.yaw_deg = layout.yaw_deg - view;
      const KittiFrame k = kitti_frame_of(read_lidar_frame(f, l, "import-frames"), calib, image);
      const std::string id = frame_id(static_cast<int>(ids.size()));
      write_frame(root, id, k.xyzi, k.labels, calib);
      ids.push_back(id);
      sources += string_printf("%s %s %g\n", id.c_str(), f.points.c_str(), view);
    }
  write_image_sets(root, ids, ids);
  write_file_atomic((std::filesystem::path(root) / "sources.txt").string(), sources);
  return ids;
}

}  // namespace stal3d::sim
