#include "stal3d/common/resident_memory.h"

#include <unistd.h>

#include <fstream>

namespace stal3d {

double resident_memory_mb() {
  std::ifstream statm("/proc/self/statm");
  long long size = 0, resident = 0;
  if (!(statm >> size >> resident)) return 0;
  return static_cast<double>(resident) * static_cast<double>(::sysconf(_SC_PAGESIZE)) / (1 << 20);
}

}  // namespace stal3d
