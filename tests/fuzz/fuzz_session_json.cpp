// libFuzzer target: session.json parsing (json::parse, metadata_from_json, to_json).
// Built with clang only (-DPALPATION_BUILD_FUZZ=ON), see docs/session-format.md "Fuzzing".
#include "fuzz_entries.h"

#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string problem = palpation::fuzz::session_json_one_input(data, size);
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_session_json: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
