#include "stal3d/data/frame_ids.h"

#include <c10/util/Exception.h>

#include <algorithm>
#include <fstream>

namespace stal3d::data {

std::vector<std::string> read_frame_ids(const std::string& path) {
  std::ifstream in(path);
  TORCH_CHECK(in.good(), "cannot open frame-id list '", path, "'");
  std::vector<std::string> ids;
  std::string line;
  for (int line_no = 1; std::getline(in, line); ++line_no) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const auto e = line.find_last_not_of(" \t\r");
    const std::string id = line.substr(b, e - b + 1);
    TORCH_CHECK(id.find_first_of(" \t/") == std::string::npos, path, ":", line_no,
                ": expected one frame id per line, got '", id, "'");
    // An id names files (<id>.bin, <id>.txt): a control character inside it (a stray carriage
    // return, a NUL) would only fail later, naming a file the user cannot see.
    const auto bad = std::find_if(id.begin(), id.end(), [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; });
    TORCH_CHECK(bad == id.end(), path, ":", line_no, ": frame id holds the control character 0x",
                "0123456789abcdef"[static_cast<unsigned char>(*bad) >> 4], "0123456789abcdef"[*bad & 15],
                " at position ", bad - id.begin() + 1);
    ids.push_back(id);
  }
  return ids;
}

}  // namespace stal3d::data
