// Every file of the ROS camera_info fuzz seed corpus (tests/fuzz/corpus/ros_camera_info/,
// including inputs the fuzzer found) through the fuzz entry function, in the normal g++
// build: a regression test without clang/libFuzzer.
#include "../../../tests/fuzz/fuzz_calibration_entry.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

TEST(CalibrationFuzzCorpus, RosCameraInfo) {
  std::vector<fs::path> files;
  const fs::path dir = fs::path(PALPATION_SOURCE_DIR) / "tests" / "fuzz" / "corpus" / "ros_camera_info";
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file()) files.push_back(it->path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 5u) << "corpus " << dir << " missing";
  int accepted = 0;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(palpation::fuzz::ros_camera_info_one_input(reinterpret_cast<const std::uint8_t*>(bytes.data()),
                                                         bytes.size()),
              "")
        << f.filename();
    accepted += palpation::tracking::parse_ros_camera_info(bytes).ok();
  }
  EXPECT_GE(accepted, 3) << "the corpus should hold valid camera_info files too";
}

TEST(CalibrationFuzzCorpus, EmptyInput) { EXPECT_EQ(palpation::fuzz::ros_camera_info_one_input(nullptr, 0), ""); }

}  // namespace
