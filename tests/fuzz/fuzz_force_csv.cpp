// libFuzzer target: force.csv / frames.csv parsing (parse_force_csv, parse_force_csv_row, the frames.csv twins).
// Built with clang only (-DPALPATION_BUILD_FUZZ=ON), see docs/session-format.md "Fuzzing".
#include "fuzz_entries.h"

#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string problem = palpation::fuzz::force_csv_one_input(data, size);
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_force_csv: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
