// libFuzzer target: ROS camera_info YAML (tracking::parse_ros_camera_info, read with yaml-cpp).
// Built with clang only (-DPALPATION_BUILD_FUZZ=ON); the checks are in fuzz_calibration_entry.h.
#include "fuzz_calibration_entry.h"

#include <cstdio>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string problem = palpation::fuzz::ros_camera_info_one_input(data, size);
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_ros_camera_info: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
