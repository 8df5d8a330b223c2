#include "stal3d/viz/html_scene.h"

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "stal3d/common/atomic_file.h"
#include "stal3d/viz/web_assets.h"

namespace stal3d::viz {
namespace {

// Text placed inside <script> must not close it: "</" becomes "<\/" (the same string in JS/JSON).
std::string script_safe(std::string text) {
  for (size_t at = text.find("</"); at != std::string::npos; at = text.find("</", at + 3)) text.insert(at + 1, "\\");
  return text;
}

std::string html_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string hex_colour(const Rgb& c) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "#%02x%02x%02x", c[0], c[1], c[2]);
  return buf;
}

}  // namespace

std::string base64(const void* data, size_t size) {
  static const char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const uint32_t v = (uint32_t(p[i]) << 16) | (uint32_t(p[i + 1]) << 8) | p[i + 2];
    out += kAlphabet[v >> 18], out += kAlphabet[(v >> 12) & 63], out += kAlphabet[(v >> 6) & 63], out += kAlphabet[v & 63];
  }
  if (i < size) {
    const uint32_t v = (uint32_t(p[i]) << 16) | (i + 1 < size ? uint32_t(p[i + 1]) << 8 : 0);
    out += kAlphabet[v >> 18], out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string html_scene(const HtmlScene& scene) {
  TORCH_CHECK(scene.points.defined() && scene.points.dim() == 2 && scene.points.size(1) >= 3,
              "html_scene: points must be [N, 3+], got ", scene.points.defined() ? scene.points.sizes() : at::IntArrayRef{});
  const at::Tensor pts = scene.points.to(at::kFloat).contiguous();
  const int64_t n = pts.size(0), c = pts.size(1);
  const float* p = pts.data_ptr<float>();
  // Intensities come as [0, 1] (KITTI) or [0, 255] (most others): scale by what this frame holds.
  float max_intensity = 0;
  if (c > 3) {
    for (int64_t i = 0; i < n; ++i) max_intensity = std::max(max_intensity, p[i * c + 3]);
  }
  const float intensity_scale = max_intensity > 1.0f ? 255.0f / max_intensity : 255.0f;
  std::vector<uint8_t> xyz;  // int16 centimetres, little endian whatever this machine's order
  std::vector<uint8_t> intensity;
  xyz.reserve(6 * n);
  intensity.reserve(n);
  int64_t dropped = 0;
  float z_lo = 1e9f, z_hi = -1e9f;
  double sx = 0, sy = 0;
  for (int64_t i = 0; i < n; ++i) {
    const float* q = p + i * c;
    if (!(std::abs(q[0]) < 327.0f && std::abs(q[1]) < 327.0f && std::abs(q[2]) < 327.0f)) {
      ++dropped;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      const auto cm = static_cast<uint16_t>(static_cast<int16_t>(std::lround(q[k] * 100.0f)));
      xyz.push_back(static_cast<uint8_t>(cm & 0xff));
      xyz.push_back(static_cast<uint8_t>(cm >> 8));
    }
    intensity.push_back(c > 3 ? static_cast<uint8_t>(std::clamp(q[3] * intensity_scale, 0.0f, 255.0f)) : 128);
    z_lo = std::min(z_lo, q[2]), z_hi = std::max(z_hi, q[2]);
    sx += q[0], sy += q[1];
  }
  const int64_t kept = static_cast<int64_t>(intensity.size());
  nlohmann::json s;
  s["title"] = scene.title;
  s["points"] = {{"count", kept},
                 {"dropped", dropped},
                 {"xyz_cm", base64(xyz.data(), xyz.size())},
                 {"intensity", base64(intensity.data(), intensity.size())}};
  // Height colours over the bulk of the frame: ground to a little above car roofs.
  const double lo = kept > 0 ? std::max<double>(z_lo, -3.0) : -2.5;
  s["z_range"] = {lo, std::max(lo + 0.5, std::min<double>(z_hi, lo + 4.0))};
  s["boxes"] = nlohmann::json::array();
  for (const HtmlBoxLayer& layer : scene.layers) {
    const at::Tensor b = layer.boxes.defined() ? layer.boxes.to(at::kDouble).contiguous() : at::zeros({0, 7}, at::kDouble);
    TORCH_CHECK(b.dim() == 2 && (b.size(0) == 0 || b.size(1) >= 7), "html_scene: layer '", layer.name,
                "': boxes must be [M, 7], got ", b.sizes());
    const int64_t m = b.size(0);
    TORCH_CHECK(layer.classes.empty() || static_cast<int64_t>(layer.classes.size()) == m, "html_scene: layer '",
                layer.name, "': ", layer.classes.size(), " classes for ", m, " boxes");
    TORCH_CHECK(layer.scores.empty() || static_cast<int64_t>(layer.scores.size()) == m, "html_scene: layer '",
                layer.name, "': ", layer.scores.size(), " scores for ", m, " boxes");
    nlohmann::json j = {{"name", layer.name}, {"colour", layer.colour}, {"boxes", nlohmann::json::array()},
                        {"classes", layer.classes}, {"scores", layer.scores}};
    const double* d = m > 0 ? b.data_ptr<double>() : nullptr;
    for (int64_t i = 0; i < m; ++i) {
      nlohmann::json box = nlohmann::json::array();
      for (int k = 0; k < 7; ++k) box.push_back(std::round(d[i * b.size(1) + k] * 1e4) / 1e4);
      j["boxes"].push_back(box);
    }
    s["boxes"].push_back(j);
  }
  // Look at the objects when there are any (they are what a reader opens the page for), else at
  // the middle of the cloud.
  double cx = kept > 0 ? sx / kept : 0, cy = kept > 0 ? sy / kept : 0, distance = 45.0;
  int64_t num_boxes = 0;
  double bx = 0, by = 0, b_lo[2] = {1e9, 1e9}, b_hi[2] = {-1e9, -1e9};
  for (const nlohmann::json& layer : s["boxes"]) {
    for (const nlohmann::json& box : layer["boxes"]) {
      const double x = box[0].get<double>(), y = box[1].get<double>();
      bx += x, by += y, ++num_boxes;
      b_lo[0] = std::min(b_lo[0], x), b_lo[1] = std::min(b_lo[1], y);
      b_hi[0] = std::max(b_hi[0], x), b_hi[1] = std::max(b_hi[1], y);
    }
  }
  if (num_boxes > 0) {
    cx = bx / num_boxes, cy = by / num_boxes;
    distance = std::clamp(1.5 * std::max(b_hi[0] - b_lo[0], b_hi[1] - b_lo[1]) + 15.0, 25.0, 120.0);
  }
  s["target"] = {cx, cy, lo + 1.0};
  s["distance"] = distance;
  if (scene.overlay) {
    const HtmlOverlay& o = *scene.overlay;
    TORCH_CHECK(o.values.defined() && o.values.dim() == 2 && o.x_max > o.x_min && o.y_max > o.y_min,
                "html_scene: the overlay needs values [H, W] and a non-empty extent");
    const at::Tensor v = (o.values.to(at::kFloat).clamp(0, 1) * 255).round().to(at::kByte).contiguous();
    s["overlay"] = {{"name", o.name},   {"width", v.size(1)},  {"height", v.size(0)}, {"x_min", o.x_min},
                    {"x_max", o.x_max}, {"y_min", o.y_min},    {"y_max", o.y_max},    {"z", o.z},
                    {"values", base64(v.data_ptr<uint8_t>(), static_cast<size_t>(v.numel()))}};
  }

  std::string panel = "<h1>" + html_escape(scene.title) + "</h1>\n<div id=\"status\">loading&hellip;</div>\n";
  panel += "<label><input type=\"checkbox\" data-layer=\"points\" checked> points (<span id=\"count-points\">?</span>";
  if (dropped > 0) panel += ", " + std::to_string(dropped) + " beyond 327 m left out";
  panel += ")</label>\n";
  for (size_t k = 0; k < scene.layers.size(); ++k) {
    panel += "<label><input type=\"checkbox\" data-layer=\"boxes-" + std::to_string(k) + "\" checked> <span class=\"swatch\" style=\"background:" +
             hex_colour(scene.layers[k].colour) + "\"></span>" + html_escape(scene.layers[k].name) + " (<span id=\"count-boxes-" +
             std::to_string(k) + "\">?</span>)</label>\n";
  }
  if (scene.overlay)
    panel += "<label><input type=\"checkbox\" data-layer=\"overlay\" checked> " + html_escape(scene.overlay->name) + "</label>\n";
  panel += "<label>colour by <select id=\"colour-by\"><option value=\"height\">height</option>"
           "<option value=\"intensity\">intensity</option></select></label>\n"
           "<button id=\"top-view\">top view</button>\n"
           "<p class=\"help\">drag: orbit &middot; right drag or shift + drag: pan &middot; wheel: zoom</p>\n";
  // The boxes as a table, with class and score where known.
  panel += "<table><tr><th>layer</th><th>class</th><th>score</th><th>x</th><th>y</th></tr>\n";
  for (const nlohmann::json& layer : s["boxes"]) {
    for (size_t i = 0; i < layer["boxes"].size(); ++i) {
      char xy[64];
      std::snprintf(xy, sizeof(xy), "<td>%.1f</td><td>%.1f</td>", layer["boxes"][i][0].get<double>(),
                    layer["boxes"][i][1].get<double>());
      panel += "<tr><td>" + html_escape(layer["name"].get<std::string>()) + "</td><td>" +
               (layer["classes"].empty() ? std::string("") : html_escape(layer["classes"][i].get<std::string>())) +
               "</td><td>" +
               (layer["scores"].empty() ? std::string("") : std::to_string(layer["scores"][i].get<double>()).substr(0, 5)) +
               "</td>" + xy + "</tr>\n";
    }
  }
  panel += "</table>\n";

  std::string page;
  page.reserve(800000 + 2 * static_cast<size_t>(kept) * 8);
  page += "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + html_escape(scene.title) +
          "</title>\n<!-- written by stal3d viz --html; three.js " + "0.147.0" + " is embedded under its licence:\n" +
          html_escape(web::joined(web::kThreeLicence)) + "-->\n"
          "<style>\nhtml,body{margin:0;height:100%;background:#101010;color:#ddd;font:13px sans-serif;overflow:hidden}\n"
          "#view{position:absolute;inset:0}\n#panel{position:absolute;top:0;left:0;max-height:100%;overflow:auto;"
          "padding:8px 12px;background:rgba(20,20,20,0.85)}\n#panel h1{font-size:15px;margin:4px 0}\n#panel label{display:block;"
          "margin:3px 0}\n.swatch{display:inline-block;width:10px;height:10px;margin-right:4px}\ntable{border-collapse:collapse;"
          "margin-top:6px}\ntd,th{padding:1px 6px;text-align:right}\n.help{color:#999}\n</style>\n</head>\n<body>\n"
          "<div id=\"view\"></div>\n<div id=\"panel\">\n" +
          panel + "</div>\n<script>\n" + script_safe(web::joined(web::kThreeJs)) + "\n</script>\n<script>\nwindow.STAL3D_SCENE = " +
          script_safe(s.dump()) + ";\n</script>\n<script>\n" + script_safe(web::joined(web::kViewerJs)) +
          "\n</script>\n</body>\n</html>\n";
  return page;
}

void write_html_scene(const HtmlScene& scene, const std::string& path) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
  write_file_atomic(path, html_scene(scene));
}

}  // namespace stal3d::viz
