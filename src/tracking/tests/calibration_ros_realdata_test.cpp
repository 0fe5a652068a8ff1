// Real data: the SurgT in-vivo clip's calibration files (../shared/data/surgt_invivo_stereo_clip,
// README there) through the ROS camera_info reader.
//  - rectified_pairs/rectify.yaml is plain YAML in block style (nested block sequences, which
//    the old subset parser could not read) with the clip's R1, R2, P1, P2, Q. With the
//    intrinsics of calibration.yaml it becomes a ROS camera_info pair, written here in the
//    layout camera_calibration_parsers writes and in block style; importing it must give back
//    the clip's stereo geometry (R, T of calibration.yaml, baseline 4.1435 mm, f 1120.226 px,
//    rectify.yaml's Q).
//  - Both real files, valid YAML but not camera_info, are refused with one line naming the file.
#include <core/numbers.h>
#include <tracking/calibration_io.h>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>

namespace palpation::tracking {
namespace {

namespace fs = std::filesystem;

const std::string kDir = std::string(PALPATION_SHARED_DATA_DIR) + "/surgt_invivo_stereo_clip";
const std::string kCalibration = kDir + "/calibration.yaml";
const std::string kRectify = kDir + "/rectified_pairs/rectify.yaml";

double number(const YAML::Node& n) {
  double v = 0;
  EXPECT_TRUE(numbers::parse_double(n.Scalar(), v)) << n.Scalar();
  return v;
}

// rectify.yaml's `NAME:` nested block sequence (rows of numbers) as a CV_64F matrix.
cv::Mat nested_matrix(const YAML::Node& root, const char* name) {
  const YAML::Node rows = root[name];
  EXPECT_TRUE(rows.IsSequence()) << name;
  if (!rows.IsSequence() || rows.size() == 0) return cv::Mat();
  cv::Mat m(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_64F);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) m.at<double>(r, c) = number(rows[r][c]);
  return m;
}

// camera_calibration_parsers' layout (flow lists), or block style (one `- value` a line).
std::string matrix_yaml(const char* name, const cv::Mat& m, bool block) {
  std::string s = std::string(name) + ":\n  rows: " + std::to_string(m.rows) + "\n  cols: " + std::to_string(m.cols) +
                  "\n  data:" + (block ? "\n" : " [");
  for (int i = 0; i < m.rows * m.cols; ++i) {
    const std::string v = numbers::format_round_trip(m.at<double>(i / m.cols, i % m.cols));
    s += block ? "    - " + v + "\n" : (i ? ", " : "") + v;
  }
  return block ? s : s + "]\n";
}

std::string camera_info(const char* name, const cv::Mat& K, const cv::Mat& D, const cv::Mat& R, const cv::Mat& P,
                        bool block) {
  return std::string("image_width: 1280\nimage_height: 1024\ncamera_name: ") + name + "\n" +
         matrix_yaml("camera_matrix", K, block) + "distortion_model: plumb_bob\n" +
         matrix_yaml("distortion_coefficients", D, block) + matrix_yaml("rectification_matrix", R, block) +
         matrix_yaml("projection_matrix", P, block);
}

class SurgtCameraInfo : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kCalibration) || !fs::exists(kRectify)) GTEST_SKIP() << kDir << " is absent";
    dir_ = fs::temp_directory_path() / ("palpation_ros_realdata_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    if (!dir_.empty()) fs::remove_all(dir_, ec);
  }
  fs::path dir_;
};

TEST_F(SurgtCameraInfo, RectifyYamlAsACameraInfoPairGivesTheClipsStereoGeometry) {
  auto clip = import_opencv_stereo(kCalibration, kCalibration, {1280, 1024});
  ASSERT_TRUE(clip.ok()) << clip.error();
  const YAML::Node rect = YAML::LoadFile(kRectify);
  const cv::Mat R1 = nested_matrix(rect, "R1"), R2 = nested_matrix(rect, "R2");
  const cv::Mat P1 = nested_matrix(rect, "P1"), P2 = nested_matrix(rect, "P2"), Q = nested_matrix(rect, "Q");
  ASSERT_EQ(P2.size(), cv::Size(4, 3));
  ASSERT_EQ(Q.size(), cv::Size(4, 4));
  for (const bool block : {false, true}) {
    SCOPED_TRACE(block ? "block style" : "camera_calibration_parsers layout");
    const std::string left = (dir_ / "left.yaml").string(), right = (dir_ / "right.yaml").string();
    std::ofstream(left) << camera_info("surgt/left", clip->K1, clip->D1, R1, P1, block);
    std::ofstream(right) << camera_info("surgt/right", clip->K2, clip->D2, R2, P2, block);
    auto c = import_ros_camera_info(left, right);
    ASSERT_TRUE(c.ok()) << c.error();
    std::cout << (block ? "block: " : "flow:  ") << "T " << c->T.t() << " (calibration.yaml " << clip->T.t()
              << ")  baseline " << c->baseline() << " mm  f " << c->rectified_focal_px() << " px\n";
    EXPECT_EQ(c->image_size, cv::Size(1280, 1024));
    EXPECT_EQ(cv::norm(c->K1, clip->K1, cv::NORM_INF), 0.0);  // the numbers themselves, exactly
    EXPECT_EQ(cv::norm(c->D2, clip->D2, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(c->P2, P2, cv::NORM_INF), 0.0);
    EXPECT_NEAR(c->baseline(), 4.1435, 1e-4);  // README: baseline 4.1435 mm
    EXPECT_NEAR(c->rectified_focal_px(), 1120.226, 1e-3);
    EXPECT_LT(cv::norm(c->T, clip->T, cv::NORM_INF), 1e-5);  // mm
    EXPECT_LT(cv::norm(c->R, clip->R, cv::NORM_INF), 1e-6);
    EXPECT_LT(cv::norm(c->Q, Q, cv::NORM_INF), 1e-9);
  }
}

TEST_F(SurgtCameraInfo, TheRealFilesAreValidYamlButNotCameraInfo) {
  for (const std::string& f : {kCalibration, kRectify}) {
    auto r = import_ros_camera_info(f, f);
    ASSERT_FALSE(r.ok()) << f;
    std::cout << r.error() << "\n";
    EXPECT_EQ(r.error(), f + ": image_width is missing (not a ROS camera_info file?)");
  }
}

}  // namespace
}  // namespace palpation::tracking
