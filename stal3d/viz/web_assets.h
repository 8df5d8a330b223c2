#pragma once
// The HTML viewer's scripts, embedded at build time (cmake/Stal3dWebAssets.cmake): each is a
// nullptr-terminated list of pieces, joined by `joined`.

#include <string>

namespace stal3d::viz::web {

extern const char* const kThreeJs[];       // third_party/three/three.min.js (three.js 0.147.0)
extern const char* const kThreeLicence[];  // its MIT licence
extern const char* const kViewerJs[];      // stal3d/viz/web/viewer.js

inline std::string joined(const char* const* pieces) {
  std::string s;
  for (; *pieces != nullptr; ++pieces) s += *pieces;
  return s;
}

}  // namespace stal3d::viz::web
