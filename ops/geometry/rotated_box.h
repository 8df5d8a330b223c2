#pragma once
// Framework-free geometry of rotated boxes in the stal3d box format
// [x, y, z, dx, dy, dz, heading]: (x, y, z) is the centre, dx the length along the heading,
// heading counter-clockwise from +x. Header-only so the pair loops of the ops inline it.
//
// All arithmetic is done in double and relative to the first box's centre: boxes 70 m from the
// sensor with 1 m sides lose about 4 digits to cancellation in float, which shows up as IoU noise
// of 1e-4 around the 0.7 threshold of the KITTI metric.

#include <cmath>
#include <cstdint>

namespace stal3d::geometry {

// A box reduced to what BEV overlap needs, precomputed once per box.
struct BevBox {
  double cx = 0, cy = 0;   // centre
  double hx = 0, hy = 0;   // half extents along the box axes
  double cos_h = 1, sin_h = 0;
  double radius = 0;       // circumscribed circle, for a cheap reject
  double area = 0;
};

template <typename T>
inline BevBox make_bev_box(const T* box) {
  BevBox b;
  b.cx = static_cast<double>(box[0]);
  b.cy = static_cast<double>(box[1]);
  b.hx = 0.5 * static_cast<double>(box[3]);
  b.hy = 0.5 * static_cast<double>(box[4]);
  b.cos_h = std::cos(static_cast<double>(box[6]));
  b.sin_h = std::sin(static_cast<double>(box[6]));
  b.radius = std::sqrt(b.hx * b.hx + b.hy * b.hy);
  b.area = 4.0 * b.hx * b.hy;
  return b;
}

// The vertical extent of a box.
struct ZSpan {
  double lo = 0, hi = 0;
};

template <typename T>
inline ZSpan make_z_span(const T* box) {
  const double z = static_cast<double>(box[2]);
  const double h = 0.5 * static_cast<double>(box[5]);
  return {z - h, z + h};
}

inline double z_overlap(const ZSpan& a, const ZSpan& b) {
  const double d = std::fmin(a.hi, b.hi) - std::fmax(a.lo, b.lo);
  return d > 0.0 ? d : 0.0;
}

namespace detail {

// Sutherland-Hodgman step: keep the part of the polygon with sign * coord[axis] <= limit.
// A convex quadrilateral clipped by 4 half-planes has at most 8 vertices.
inline int clip_half_plane(const double* xs, const double* ys, int n, int axis, double sign,
                           double limit, double* out_x, double* out_y) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1 == n) ? 0 : i + 1;
    const double di = sign * (axis == 0 ? xs[i] : ys[i]) - limit;
    const double dj = sign * (axis == 0 ? xs[j] : ys[j]) - limit;
    if (di <= 0.0) {
      out_x[m] = xs[i];
      out_y[m] = ys[i];
      ++m;
    }
    if ((di < 0.0 && dj > 0.0) || (di > 0.0 && dj < 0.0)) {
      const double t = di / (di - dj);
      out_x[m] = xs[i] + t * (xs[j] - xs[i]);
      out_y[m] = ys[i] + t * (ys[j] - ys[i]);
      ++m;
    }
  }
  return m;
}

inline double polygon_area(const double* xs, const double* ys, int n) {
  double twice = 0.0;
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1 == n) ? 0 : i + 1;
    twice += xs[i] * ys[j] - xs[j] * ys[i];
  }
  return 0.5 * std::fabs(twice);
}

}  // namespace detail

// Exact area of the intersection of two rotated rectangles: box b is expressed in a's frame, where
// a is the axis-aligned rectangle [-hx, hx] x [-hy, hy], and clipped by a's four sides.
inline double rotated_overlap(const BevBox& a, const BevBox& b) {
  const double dx = b.cx - a.cx;
  const double dy = b.cy - a.cy;
  const double reach = a.radius + b.radius;
  if (dx * dx + dy * dy >= reach * reach) return 0.0;
  if (a.area <= 0.0 || b.area <= 0.0) return 0.0;

  // b's centre and axes in a's frame (rotation by -heading_a).
  const double u = dx * a.cos_h + dy * a.sin_h;
  const double v = -dx * a.sin_h + dy * a.cos_h;
  const double cr = b.cos_h * a.cos_h + b.sin_h * a.sin_h;  // cos(h_b - h_a)
  const double sr = b.sin_h * a.cos_h - b.cos_h * a.sin_h;  // sin(h_b - h_a)

  // Separating-axis test along a's axes with b's projected half extents.
  const double ex = std::fabs(b.hx * cr) + std::fabs(b.hy * sr);
  const double ey = std::fabs(b.hx * sr) + std::fabs(b.hy * cr);
  if (std::fabs(u) - ex >= a.hx || std::fabs(v) - ey >= a.hy) return 0.0;
  if (std::fabs(u) + ex <= a.hx && std::fabs(v) + ey <= a.hy) return b.area;  // b inside a

  double px[8], py[8], qx[8], qy[8];
  const double ax = b.hx * cr, ay = b.hx * sr;   // b's half length axis
  const double bx = -b.hy * sr, by = b.hy * cr;  // b's half width axis
  px[0] = u + ax + bx; py[0] = v + ay + by;
  px[1] = u - ax + bx; py[1] = v - ay + by;
  px[2] = u - ax - bx; py[2] = v - ay - by;
  px[3] = u + ax - bx; py[3] = v + ay - by;

  int n = 4;
  n = detail::clip_half_plane(px, py, n, 0, 1.0, a.hx, qx, qy);
  if (n == 0) return 0.0;
  n = detail::clip_half_plane(qx, qy, n, 0, -1.0, a.hx, px, py);
  if (n == 0) return 0.0;
  n = detail::clip_half_plane(px, py, n, 1, 1.0, a.hy, qx, qy);
  if (n == 0) return 0.0;
  n = detail::clip_half_plane(qx, qy, n, 1, -1.0, a.hy, px, py);
  if (n < 3) return 0.0;
  return detail::polygon_area(px, py, n);
}

// Rotated BEV IoU with the denominator guard of OpenPCDet's iou3d_nms (1e-8).
inline double rotated_iou_bev(const BevBox& a, const BevBox& b) {
  const double overlap = rotated_overlap(a, b);
  if (overlap <= 0.0) return 0.0;
  return overlap / std::fmax(a.area + b.area - overlap, 1e-8);
}

// 3-D IoU = BEV overlap x z overlap over the union volume (OpenPCDet guard 1e-6).
inline double rotated_iou_3d(const BevBox& a, const ZSpan& za, const BevBox& b, const ZSpan& zb) {
  const double h = z_overlap(za, zb);
  if (h <= 0.0) return 0.0;
  const double overlap = rotated_overlap(a, b) * h;
  if (overlap <= 0.0) return 0.0;
  const double vol_a = a.area * (za.hi - za.lo);
  const double vol_b = b.area * (zb.hi - zb.lo);
  return overlap / std::fmax(vol_a + vol_b - overlap, 1e-6);
}

// Axis-aligned BEV rectangle after snapping the heading to the nearest multiple of pi/2, as
// OpenPCDet's boxes3d_nearest_bev_iou does for anchor assignment.
struct AlignedRect {
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
};

template <typename T>
inline AlignedRect make_nearest_rect(const T* box) {
  constexpr double kPi = 3.14159265358979323846;
  const double h = static_cast<double>(box[6]);
  // limit_period(h, offset 0.5, period pi) lies in [-pi/2, pi/2).
  const double wrapped = h - std::floor(h / kPi + 0.5) * kPi;
  double dx = static_cast<double>(box[3]);
  double dy = static_cast<double>(box[4]);
  if (std::fabs(wrapped) >= kPi / 4.0) std::swap(dx, dy);
  const double x = static_cast<double>(box[0]);
  const double y = static_cast<double>(box[1]);
  return {x - 0.5 * dx, y - 0.5 * dy, x + 0.5 * dx, y + 0.5 * dy};
}

inline double aligned_iou(const AlignedRect& a, const AlignedRect& b) {
  const double w = std::fmin(a.x2, b.x2) - std::fmax(a.x1, b.x1);
  const double h = std::fmin(a.y2, b.y2) - std::fmax(a.y1, b.y1);
  if (w <= 0.0 || h <= 0.0) return 0.0;
  const double inter = w * h;
  const double area_a = (a.x2 - a.x1) * (a.y2 - a.y1);
  const double area_b = (b.x2 - b.x1) * (b.y2 - b.y1);
  return inter / std::fmax(area_a + area_b - inter, 1e-6);
}

// A box as a frame for point-membership tests (roiaware_pool3d semantics: |z - cz| <= dz/2
// inclusive, strict inequalities in the box's x/y axes).
struct BoxFrame {
  double cx = 0, cy = 0, cz = 0, hx = 0, hy = 0, hz = 0, cos_h = 1, sin_h = 0, radius = 0;
};

template <typename T>
inline BoxFrame make_box_frame(const T* box) {
  BoxFrame f;
  f.cx = box[0]; f.cy = box[1]; f.cz = box[2];
  f.hx = 0.5 * static_cast<double>(box[3]);
  f.hy = 0.5 * static_cast<double>(box[4]);
  f.hz = 0.5 * static_cast<double>(box[5]);
  f.cos_h = std::cos(static_cast<double>(box[6]));
  f.sin_h = std::sin(static_cast<double>(box[6]));
  f.radius = std::sqrt(f.hx * f.hx + f.hy * f.hy);
  return f;
}

inline bool point_in_box(const BoxFrame& f, double x, double y, double z) {
  if (std::fabs(z - f.cz) > f.hz) return false;
  const double sx = x - f.cx, sy = y - f.cy;
  const double lx = sx * f.cos_h + sy * f.sin_h;
  const double ly = -sx * f.sin_h + sy * f.cos_h;
  return lx > -f.hx && lx < f.hx && ly > -f.hy && ly < f.hy;
}

}  // namespace stal3d::geometry
