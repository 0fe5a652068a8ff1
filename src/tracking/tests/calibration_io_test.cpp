// Calibration files: round trips, multi-focus sets, imports, and bad files.
#include "calibration_render.h"

#include <tracking/calibration_io.h>

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

namespace palpation::tracking {
namespace {

namespace fs = std::filesystem;

StereoCalibration known_calibration(std::optional<int> focus = std::nullopt) {
  testing::SyntheticRig rig;
  StereoCalibration c;
  c.image_size = rig.size;
  c.K1 = rig.K1.clone();
  c.D1 = rig.D1.clone();
  c.K2 = rig.K2.clone();
  c.D2 = rig.D2.clone();
  c.R = rig.R.clone();
  c.T = rig.T.clone();
  c.focus = focus;
  c.rms_left_px = 0.11;
  c.rms_stereo_px = 0.2;
  ChessboardSpec b;
  b.square_size = 2.5;
  c.board = b;
  EXPECT_TRUE(compute_rectification(c, 0.0).ok());
  return c;
}

class CalibrationFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("palpation_calib_io_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  void write(const std::string& name, const std::string& text) const { std::ofstream(path(name)) << text; }
  fs::path dir_;
};

void expect_same(const cv::Mat& a, const cv::Mat& b, double tol, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_LT(cv::norm(a, b, cv::NORM_INF), tol) << what;
}

TEST_F(CalibrationFiles, SingleCalibrationRoundTrips) {
  const StereoCalibration c = known_calibration(3);
  ASSERT_TRUE(save_calibration(path("one.yaml"), c).ok());
  auto r = load_calibration(path("one.yaml"));
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->image_size, c.image_size);
  for (auto [a, b, n] : {std::tuple{&r->K1, &c.K1, "K1"}, {&r->D1, &c.D1, "D1"}, {&r->K2, &c.K2, "K2"},
                         {&r->D2, &c.D2, "D2"}, {&r->R, &c.R, "R"}, {&r->T, &c.T, "T"}, {&r->E, &c.E, "E"},
                         {&r->F, &c.F, "F"}, {&r->R1, &c.R1, "R1"}, {&r->R2, &c.R2, "R2"}, {&r->P1, &c.P1, "P1"},
                         {&r->P2, &c.P2, "P2"}, {&r->Q, &c.Q, "Q"}})
    expect_same(*a, *b, 1e-12, n);
  EXPECT_EQ(r->roi1, c.roi1);
  EXPECT_EQ(r->focus, std::optional<int>(3));
  ASSERT_TRUE(r->board.has_value());
  EXPECT_EQ(r->board->cols, 7);
  EXPECT_DOUBLE_EQ(r->board->square_size, 2.5);
  EXPECT_DOUBLE_EQ(r->rms_left_px, 0.11);
  EXPECT_TRUE(std::isnan(r->rms_right_px));  // absent stays unknown, not 0
  EXPECT_NEAR(r->baseline(), cv::norm(c.T), 1e-12);
}

TEST_F(CalibrationFiles, SetHoldsSeveralFocusSettingsAndLoadPicksOne) {
  StereoCalibration a = known_calibration(0), b = known_calibration(5);
  b.K1.at<double>(0, 0) = 610.0;  // a different focus has different intrinsics
  ASSERT_TRUE(compute_rectification(b, 0.0).ok());
  ASSERT_TRUE(save_calibration_set(path("set.yaml"), {a, b}).ok());
  auto focus = list_focus_settings(path("set.yaml"));
  ASSERT_TRUE(focus.ok()) << focus.error();
  EXPECT_EQ(*focus, (std::vector<std::optional<int>>{0, 5}));
  auto f5 = load_calibration(path("set.yaml"), 5);
  ASSERT_TRUE(f5.ok()) << f5.error();
  EXPECT_DOUBLE_EQ(f5->K1.at<double>(0, 0), 610.0);
  auto f0 = load_calibration(path("set.yaml"), 0);
  ASSERT_TRUE(f0.ok());
  EXPECT_DOUBLE_EQ(f0->K1.at<double>(0, 0), 530.0);
  auto none = load_calibration(path("set.yaml"));
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().find("choose one"), std::string::npos) << none.error();
  auto f2 = load_calibration(path("set.yaml"), 2);
  ASSERT_FALSE(f2.ok());
  EXPECT_NE(f2.error().find("focus setting 2"), std::string::npos) << f2.error();
  EXPECT_FALSE(save_calibration_set(path("dup.yaml"), {a, a}).ok());
}

TEST_F(CalibrationFiles, StoreReplacesTheSameFocusAndKeepsTheOthers) {
  ASSERT_TRUE(store_calibration(path("s.yaml"), known_calibration(1)).ok());
  ASSERT_TRUE(store_calibration(path("s.yaml"), known_calibration(2)).ok());
  StereoCalibration again = known_calibration(1);
  again.rms_stereo_px = 0.33;
  ASSERT_TRUE(store_calibration(path("s.yaml"), again).ok());
  auto set = load_calibration_set(path("s.yaml"));
  ASSERT_TRUE(set.ok()) << set.error();
  ASSERT_EQ(set->size(), 2u);
  auto f1 = load_calibration(path("s.yaml"), 1);
  ASSERT_TRUE(f1.ok());
  EXPECT_DOUBLE_EQ(f1->rms_stereo_px, 0.33);
  // A file that is not a calibration is never overwritten.
  write("notes.yaml", "%YAML:1.0\n---\nsomething: 3\n");
  auto st = store_calibration(path("notes.yaml"), known_calibration(1));
  EXPECT_FALSE(st.ok());
  std::ifstream in(path("notes.yaml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("something"), std::string::npos);
}

TEST_F(CalibrationFiles, FocusIndependentFileAppliesToAnyFocusButAFocusedOneMustMatch) {
  ASSERT_TRUE(save_calibration(path("any.yaml"), known_calibration()).ok());
  EXPECT_TRUE(load_calibration(path("any.yaml"), 4).ok());
  ASSERT_TRUE(save_calibration(path("f3.yaml"), known_calibration(3)).ok());
  EXPECT_TRUE(load_calibration(path("f3.yaml"), 3).ok());
  EXPECT_FALSE(load_calibration(path("f3.yaml"), 4).ok());
}

// The layout the simulated rig writes: top-level keys only, already rectified images.
TEST_F(CalibrationFiles, LoadsAMinimalTopLevelFileAndComputesMissingRectification) {
  write("sim.yaml",
        "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
        "K1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 700., 0., 319.5, 0., 700., 239.5, 0., 0., 1. ]\n"
        "D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n"
        "K2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 700., 0., 319.5, 0., 700., 239.5, 0., 0., 1. ]\n"
        "D2: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n"
        "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n"
        "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -5., 0., 0. ]\n");
  auto c = load_calibration(path("sim.yaml"));
  ASSERT_TRUE(c.ok()) << c.error();
  EXPECT_LT(cv::norm(c->R1, cv::Mat::eye(3, 3, CV_64F), cv::NORM_INF), 1e-12);
  EXPECT_NEAR(c->P2.at<double>(0, 3), -700.0 * 5.0, 1e-6);
  EXPECT_NEAR(c->Q.at<double>(2, 3), 700.0, 1e-9);
  EXPECT_NEAR(c->baseline(), 5.0, 1e-12);
}

TEST_F(CalibrationFiles, BadFilesGiveOneLineErrors) {
  auto expect_error = [&](const std::string& file, const std::string& needle) {
    auto r = load_calibration(path(file));
    ASSERT_FALSE(r.ok()) << file;
    EXPECT_NE(r.error().find(needle), std::string::npos) << file << ": " << r.error();
    EXPECT_EQ(r.error().find('\n'), std::string::npos) << r.error();
  };
  expect_error("missing.yaml", "no such file");
  write("garbage.yaml", "%YAML:1.0\n---\nK1: [ 1, 2,\n  ::: }{ \n");
  expect_error("garbage.yaml", "garbage.yaml");
  write("binary.yaml", std::string("\x89PNG\r\n\x1a\n\0\0\0IHDR", 16));
  expect_error("binary.yaml", "binary.yaml");
  write("other.yaml", "%YAML:1.0\n---\nframes: 12\nfps: 30\n");
  expect_error("other.yaml", "not a stereo calibration");
  write("sample.yaml", "%YAML:1.0\n---\nM1: !!opencv-matrix\n   rows: 1\n   cols: 1\n   dt: d\n   data: [ 1. ]\n");
  expect_error("sample.yaml", "import it");
  // Right kind, wrong contents.
  StereoCalibration c = known_calibration();
  ASSERT_TRUE(save_calibration(path("ok.yaml"), c).ok());
  std::ifstream in(path("ok.yaml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto without = [&](const std::string& key) {
    // Drop the key and its indented block, up to the next top-level key.
    const auto at = text.find("\n" + key + ":");
    auto end = text.find('\n', at + 1);
    while (end != std::string::npos && end + 1 < text.size() && text[end + 1] == ' ') end = text.find('\n', end + 1);
    return text.substr(0, at) + (end == std::string::npos ? std::string("\n") : text.substr(end));
  };
  write("noT.yaml", without("T"));
  expect_error("noT.yaml", "T is missing");
  write("noQ.yaml", without("Q"));
  expect_error("noQ.yaml", "incomplete");
  std::string bad_k = text;
  bad_k.replace(bad_k.find("rows: 3", bad_k.find("K1:")), 7, "rows: 2");
  write("badK.yaml", bad_k);
  expect_error("badK.yaml", "K1");
  std::string zero_w = text;
  zero_w.replace(zero_w.find("image_width: 640"), 16, "image_width: 0");
  write("zeroW.yaml", zero_w);
  expect_error("zeroW.yaml", "image size");
}

TEST_F(CalibrationFiles, SavingAnInvalidCalibrationIsRefused) {
  StereoCalibration c = known_calibration();
  c.T = cv::Mat::zeros(3, 1, CV_64F);
  EXPECT_FALSE(save_calibration(path("x.yaml"), c).ok());
  StereoCalibration empty;
  EXPECT_FALSE(save_calibration(path("y.yaml"), empty).ok());
  EXPECT_FALSE(fs::exists(path("y.yaml")));
}

TEST(ImageSizeCheck, NamesBothSizes) {
  const StereoCalibration c = known_calibration();
  EXPECT_TRUE(check_image_size(c, {640, 480}).ok());
  auto st = check_image_size(c, {1280, 1024});
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().find("640x480"), std::string::npos);
  EXPECT_NE(st.error().find("1280x1024"), std::string::npos);
}

// OpenCV's stereo_calib sample writes intrinsics.yml (M1 D1 M2 D2) and extrinsics.yml (R T R1 R2 P1 P2 Q).
TEST_F(CalibrationFiles, ImportsTheOpenCvSamplePair) {
  const StereoCalibration c = known_calibration();
  {
    cv::FileStorage fi(path("intrinsics.yml"), cv::FileStorage::WRITE);
    fi << "M1" << c.K1 << "D1" << c.D1 << "M2" << c.K2 << "D2" << c.D2;
    cv::FileStorage fe(path("extrinsics.yml"), cv::FileStorage::WRITE);
    fe << "R" << c.R << "T" << c.T << "R1" << c.R1 << "R2" << c.R2 << "P1" << c.P1 << "P2" << c.P2 << "Q" << c.Q;
  }
  auto r = import_opencv_stereo(path("intrinsics.yml"), path("extrinsics.yml"), {640, 480});
  ASSERT_TRUE(r.ok()) << r.error();
  expect_same(r->K2, c.K2, 1e-12, "K2");
  expect_same(r->P2, c.P2, 1e-12, "P2");
  expect_same(r->E, c.E, 1e-9, "E");
  EXPECT_EQ(r->image_size, cv::Size(640, 480));
  EXPECT_FALSE(r->board.has_value());
  // Without rectification in the extrinsics it is computed; without the size it cannot be.
  {
    cv::FileStorage fe(path("rt.yml"), cv::FileStorage::WRITE);
    fe << "R" << c.R << "T" << c.T;
  }
  auto r2 = import_opencv_stereo(path("intrinsics.yml"), path("rt.yml"), {640, 480});
  ASSERT_TRUE(r2.ok()) << r2.error();
  expect_same(r2->P1, c.P1, 1e-9, "P1");
  EXPECT_FALSE(import_opencv_stereo(path("intrinsics.yml"), path("rt.yml"), {0, 0}).ok());
  auto swapped = import_opencv_stereo(path("rt.yml"), path("intrinsics.yml"), {640, 480});
  ASSERT_FALSE(swapped.ok());
  EXPECT_NE(swapped.error().find("M1 is missing"), std::string::npos) << swapped.error();
}

std::string ros_matrix(const char* name, const cv::Mat& m) {
  std::ostringstream s;
  s << name << ":\n  rows: " << m.rows << "\n  cols: " << m.cols << "\n  data: [";
  s.precision(17);
  for (int i = 0; i < static_cast<int>(m.total()); ++i) {
    s << (i ? ", " : "") << m.at<double>(i / m.cols, i % m.cols);
    if (i == 5) s << "\n         ";  // lists continue over lines in real files
  }
  s << "]\n";
  return s.str();
}

std::string ros_file(const char* name, const cv::Mat& K, const cv::Mat& D, const cv::Mat& R, const cv::Mat& P) {
  return std::string("# written by camera_calibration\nimage_width: 640\nimage_height: 480\ncamera_name: ") + name +
         "\n" + ros_matrix("camera_matrix", K) + "distortion_model: plumb_bob\n" +
         ros_matrix("distortion_coefficients", D) + ros_matrix("rectification_matrix", R) +
         ros_matrix("projection_matrix", P);
}

TEST_F(CalibrationFiles, ImportsARosCameraInfoPairAndRecoversTheStereoGeometry) {
  const StereoCalibration c = known_calibration();
  write("left.yaml", ros_file("left", c.K1, c.D1, c.R1, c.P1));
  write("right.yaml", ros_file("right", c.K2, c.D2, c.R2, c.P2));
  auto r = import_ros_camera_info(path("left.yaml"), path("right.yaml"));
  ASSERT_TRUE(r.ok()) << r.error();
  expect_same(r->R, c.R, 1e-9, "R");
  expect_same(r->T, c.T, 1e-9, "T");
  expect_same(r->Q, c.Q, 1e-9, "Q");
  expect_same(r->E, c.E, 1e-9, "E");
  EXPECT_EQ(r->unit, "m");
  // Swapped files: the "right" one has no baseline in P.
  auto swapped = import_ros_camera_info(path("right.yaml"), path("left.yaml"));
  ASSERT_FALSE(swapped.ok());
  EXPECT_NE(swapped.error().find("baseline"), std::string::npos) << swapped.error();
}

TEST(RosCameraInfoParser, ReadsTheSubsetAndRejectsTheRest) {
  const std::string good =
      "image_width: 752\nimage_height: 480\ncamera_name: \"narrow # stereo\"\n"
      "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [700, 0, 376, 0, 700, 240, 0, 0, 1]  # K\n"
      "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0, 0, 0]\n"
      "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0,\n    0, 1, 0,\n    0, 0, 1]\n"
      "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [700, 0, 376, 0, 0, 700, 240, 0, 0, 0, 1, 0]\n";
  auto r = parse_ros_camera_info(good);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->image_size, cv::Size(752, 480));
  EXPECT_EQ(r->camera_name, "narrow # stereo");
  EXPECT_DOUBLE_EQ(r->K.at<double>(0, 2), 376.0);
  EXPECT_DOUBLE_EQ(r->D.at<double>(0, 0), -0.1);
  EXPECT_EQ(r->P.cols, 4);
  auto fails_with = [](std::string text, const std::string& needle) {
    auto p = parse_ros_camera_info(text);
    ASSERT_FALSE(p.ok()) << needle;
    EXPECT_NE(p.error().find(needle), std::string::npos) << p.error();
  };
  std::string s = good;
  fails_with(s.substr(0, s.find("projection_matrix")), "projection_matrix");
  s = good;
  fails_with(s.replace(s.find("data: [700, 0, 376, 0, 700"), 9, "data: [7x0"), "not a number");
  s = good;
  fails_with(s.replace(s.find("cols: 4"), 7, "cols: 5"), "values for 3x5");
  s = good;
  fails_with(s.replace(s.find("plumb_bob"), 9, "equidistant"), "not supported");
  fails_with("", "empty");
  fails_with("image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [1, 2", "not closed");
  fails_with("just some text\n", "not 'key: value'");
}

}  // namespace
}  // namespace palpation::tracking
