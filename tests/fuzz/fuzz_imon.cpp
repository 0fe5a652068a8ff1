// libFuzzer target: the I-MON reply decoder, answer parsers and FBG peak fit
// (hal/imon_protocol.h, hal/imon_peaks.h). Built with clang only (-DPALPATION_BUILD_FUZZ=ON);
// corpus in corpus/imon/, docs/force.md.
#include "fuzz_imon_entry.h"

#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string problem = palpation::fuzz::imon_one_input(data, size);
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_imon: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
