// libFuzzer target: the sm130 reply framing and #GET_DATA decoder (hal/sm130_protocol.h).
// Built with clang only (-DPALPATION_BUILD_FUZZ=ON); corpus in corpus/sm130/, docs/force.md.
#include "fuzz_sm130_entry.h"

#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string problem = palpation::fuzz::sm130_one_input(data, size);
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_sm130: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
