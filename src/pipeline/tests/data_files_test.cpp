// Where the programs find their data (pipeline/data_files.h). The installed layout is tested
// by scripts/test.sh (the .deb unpacked into a fresh prefix, the source tree hidden).
#include <pipeline/data_files.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

namespace palpation::pipeline {
namespace {

namespace fs = std::filesystem;

TEST(DataFiles, FromTheBuildTreeTheSourceTreesDataIsUsed) {
  ASSERT_EQ(std::getenv("PALPATION_DATA_DIR"), nullptr);
  EXPECT_TRUE(fs::equivalent(data_dir(), fs::path(PALPATION_SOURCE_DIR) / "data"));
  EXPECT_TRUE(fs::equivalent(default_calibration_file(), fs::path(PALPATION_SOURCE_DIR) / "data/calib/sim_rig.yaml"));
}

TEST(DataFiles, TheEnvironmentOverrides) {
  ::setenv("PALPATION_DATA_DIR", "/opt/elsewhere/share/palpation", 1);
  const std::string f = default_calibration_file();
  ::unsetenv("PALPATION_DATA_DIR");
  EXPECT_EQ(f, "/opt/elsewhere/share/palpation/calib/sim_rig.yaml");
}

TEST(DataFiles, UserCalibrationsGoToAPerUserFolder) {
  const std::string d = user_calibration_dir();
  EXPECT_FALSE(d.empty());
  EXPECT_EQ(fs::path(d).filename(), "calib");
  EXPECT_EQ(fs::path(d).parent_path().filename(), "palpation");
  EXPECT_NE(d.rfind(PALPATION_SOURCE_DIR, 0), 0u) << d;  // not in the source tree
}

}  // namespace
}  // namespace palpation::pipeline
