#include "pipeline/process_memory.h"

#include <cmath>
#include <fstream>
#include <unistd.h>

namespace palpation::pipeline {

double resident_memory_mb() {
  std::ifstream f("/proc/self/statm");
  long pages_total = 0, pages_resident = 0;
  if (!(f >> pages_total >> pages_resident)) return std::nan("");
  return static_cast<double>(pages_resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

}  // namespace palpation::pipeline
