// ROS camera_info files through yaml-cpp: valid YAML spellings the old hand-written subset
// parser refused or misread, numbers independent of the locale, one-line errors with the line.
#include <tracking/calibration_io.h>

#include <gtest/gtest.h>

#include <unistd.h>

#include <clocale>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <locale>

namespace palpation::tracking {
namespace {

// camera_calibration_parsers' own layout: the reference every spelling must equal.
const std::string kCanonical =
    "image_width: 752\n"
    "image_height: 480\n"
    "camera_name: narrow_stereo/left\n"
    "camera_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [700.5, 0, 376.25, 0, 701.125, 240.5, 0, 0, 1]\n"
    "distortion_model: plumb_bob\n"
    "distortion_coefficients:\n"
    "  rows: 1\n"
    "  cols: 5\n"
    "  data: [-0.1, 0.01, 0.001, -0.002, 0]\n"
    "rectification_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
    "projection_matrix:\n"
    "  rows: 3\n"
    "  cols: 4\n"
    "  data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]\n";

bool bit_same(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

void expect_same_info(const std::string& text, const std::string& what) {
  auto ref = parse_ros_camera_info(kCanonical);
  ASSERT_TRUE(ref.ok()) << ref.error();
  auto r = parse_ros_camera_info(text);
  ASSERT_TRUE(r.ok()) << what << ": " << r.error();
  EXPECT_EQ(r->image_size, ref->image_size) << what;
  EXPECT_EQ(r->camera_name, ref->camera_name) << what;
  EXPECT_EQ(r->distortion_model, ref->distortion_model) << what;
  EXPECT_TRUE(bit_same(r->K, ref->K)) << what << "\n" << r->K;
  EXPECT_TRUE(bit_same(r->D, ref->D)) << what << "\n" << r->D;
  EXPECT_TRUE(bit_same(r->R, ref->R)) << what << "\n" << r->R;
  EXPECT_TRUE(bit_same(r->P, ref->P)) << what << "\n" << r->P;
}

TEST(RosCameraInfoYaml, CanonicalLayoutReadsTheValues) {
  auto r = parse_ros_camera_info(kCanonical);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->image_size, cv::Size(752, 480));
  EXPECT_EQ(r->camera_name, "narrow_stereo/left");
  EXPECT_EQ(r->distortion_model, "plumb_bob");
  EXPECT_EQ(r->K.at<double>(1, 1), 701.125);
  EXPECT_EQ(r->D.cols, 5);
  EXPECT_EQ(r->D.at<double>(0, 3), -0.002);
  EXPECT_EQ(r->P.at<double>(0, 3), -42.5);
}

// Each of these is valid YAML for the same camera_info; the subset parser refused (or, for
// the quoted keys, could not find) every one.
TEST(RosCameraInfoYaml, FlowStyleMapsAndSequences) {
  expect_same_info(
      "{image_width: 752, image_height: 480, camera_name: narrow_stereo/left,\n"
      " camera_matrix: {rows: 3, cols: 3, data: [700.5, 0, 376.25, 0, 701.125, 240.5, 0, 0, 1]},\n"
      " distortion_model: plumb_bob,\n"
      " distortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.01, 0.001, -0.002, 0]},\n"
      " rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]},\n"
      " projection_matrix: {rows: 3, cols: 4, data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]}}\n",
      "whole file as one flow map");
  std::string s = kCanonical;
  s.replace(s.find("camera_matrix:\n"), std::strlen("camera_matrix:\n  rows: 3\n  cols: 3\n  data: "),
            "camera_matrix: {rows: 3, cols: 3, data: ");
  s.insert(s.find('\n', s.find("camera_matrix:")), "}");
  expect_same_info(s, "one matrix as a flow map");
}

TEST(RosCameraInfoYaml, BlockSequencesAndOtherIndentation) {
  std::string s = kCanonical;
  s.replace(s.find("  data: [-0.1"), std::strlen("  data: [-0.1, 0.01, 0.001, -0.002, 0]\n"),
            "  data:\n  - -0.1\n  - 0.01\n  -   0.001\n  - -0.002\n  - 0\n");
  expect_same_info(s, "block sequence");
  expect_same_info(
      "image_width: 752\nimage_height: 480\ncamera_name: narrow_stereo/left\n"
      "camera_matrix:\n    data:\n        - 700.5\n        - 0\n        - 376.25\n        - 0\n        - 701.125\n"
      "        - 240.5\n        - 0\n        - 0\n        - 1\n    cols: 3\n    rows: 3\n"
      "distortion_model: plumb_bob\n"
      "distortion_coefficients:\n    rows: 1\n    cols: 5\n    data: [-0.1, 0.01, 0.001, -0.002, 0]\n"
      "projection_matrix:\n    rows: 3\n    cols: 4\n    data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]\n"
      "rectification_matrix:\n    rows: 3\n    cols: 3\n    data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n",
      "four-space indentation, other key order");
  std::string crlf;
  for (char ch : kCanonical) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
  expect_same_info(crlf, "CRLF line ends");
}

TEST(RosCameraInfoYaml, CommentsAnywhere) {
  expect_same_info(
      "%YAML 1.2\n---  # document start\n"
      "# camera_calibration output\n"
      "image_width: 752   # px\n"
      "image_height: 480\n"
      "camera_name: narrow_stereo/left  # a comment\n"
      "camera_matrix:  # K\n"
      "  # fx 0 cx / 0 fy cy / 0 0 1\n"
      "  rows: 3\n"
      "  cols: 3\n"
      "  data: [700.5, 0, 376.25,  # first row\n"
      "         0, 701.125, 240.5,\n"
      "    # a comment inside the list\n"
      "         0, 0, 1]\n"
      "distortion_model: plumb_bob\n"
      "distortion_coefficients:\n"
      "  rows: 1\n"
      "  cols: 5\n"
      "  data:\n"
      "    - -0.1  # k1\n"
      "    # k2 follows\n"
      "    - 0.01\n"
      "    - 0.001\n"
      "    - -0.002\n"
      "    - 0\n"
      "rectification_matrix: {rows: 3, cols: 3,  # identity\n"
      "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\n"
      "projection_matrix:\n"
      "  rows: 3\n"
      "  cols: 4\n"
      "  data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]\n"
      "...\n",
      "comments");
}

TEST(RosCameraInfoYaml, HashWithoutASpaceBeforeItIsNotAComment) {
  std::string s = kCanonical;
  s.replace(s.find("narrow_stereo/left"), std::strlen("narrow_stereo/left"), "left#2 # the second left camera");
  auto r = parse_ros_camera_info(s);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->camera_name, "left#2");
}

TEST(RosCameraInfoYaml, AnchorsAndAliases) {
  expect_same_info(
      "image_width: 752\nimage_height: 480\ncamera_name: narrow_stereo/left\n"
      "camera_matrix:\n  rows: &three 3\n  cols: *three\n  data: [700.5, &zero 0, 376.25, *zero, 701.125, 240.5, *zero, "
      "*zero, &one 1]\n"
      "distortion_model: &model plumb_bob\n"
      "distortion_coefficients: {rows: *one, cols: 5, data: [-0.1, 0.01, 0.001, -0.002, *zero]}\n"
      "rectification_matrix: &identity\n  rows: *three\n  cols: *three\n  data: [*one, *zero, *zero, *zero, *one, *zero, "
      "*zero, *zero, *one]\n"
      "projection_matrix:\n  rows: *three\n  cols: 4\n  data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]\n"
      "spare_identity: *identity\nmodel_again: *model\n",
      "anchors and aliases");
}

TEST(RosCameraInfoYaml, QuotedScalars) {
  expect_same_info(
      "\"image_width\": 752\n'image_height': \"480\"\ncamera_name: 'narrow_stereo/left'\n"
      "\"camera_matrix\":\n  \"rows\": 3\n  'cols': '3'\n  \"data\": [\"700.5\", 0, '376.25', 0, 701.125, 240.5, 0, 0, 1]\n"
      "distortion_model: \"plumb_bob\"\n"
      "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.1, 0.01, 0.001, -0.002, 0]\n"
      "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
      "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [700, 0, 376, -42.5, 0, 700, 240, 0, 0, 0, 1, 0]\n",
      "quoted keys and values");
  std::string s = kCanonical;
  s.replace(s.find("narrow_stereo/left"), std::strlen("narrow_stereo/left"), "\"it's \\\"left\\\"\\t# eye\"");
  auto r = parse_ros_camera_info(s);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->camera_name, "it's \"left\"\t# eye");
  s = kCanonical;
  s.replace(s.find("narrow_stereo/left"), std::strlen("narrow_stereo/left"), "'it''s left'");
  r = parse_ros_camera_info(s);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->camera_name, "it's left");
}

TEST(RosCameraInfoYaml, NumberSpellings) {
  auto with_k = [](const std::string& data) {
    std::string s = kCanonical;
    const std::string old = "[700.5, 0, 376.25, 0, 701.125, 240.5, 0, 0, 1]";
    return s.replace(s.find(old), old.size(), data);
  };
  auto r = parse_ros_camera_info(with_k("[+700.5, 0., 3.7625e2, -0, 701125E-3, .2405e3, 0, 0, 1.0]"));
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ(r->K.at<double>(0, 0), 700.5);
  EXPECT_EQ(r->K.at<double>(0, 2), 376.25);
  EXPECT_TRUE(std::signbit(r->K.at<double>(1, 0)));
  EXPECT_EQ(r->K.at<double>(1, 1), 701.125);
  EXPECT_EQ(r->K.at<double>(1, 2), 240.5);
  for (const char* bad : {"0x10", "'1,5'", ".inf", "-.inf", ".nan", "nan", "inf", "1e400", "+-1", "1 2", "~", "''",
                          "true", "7px", "[1]", "{a: 1}"}) {
    const std::string data = std::string("[700.5, ") + bad + ", 376.25, 0, 701.125, 240.5, 0, 0, 1]";
    auto p = parse_ros_camera_info(with_k(data));
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_NE(p.error().find("line 7: camera_matrix.data"), std::string::npos) << bad << ": " << p.error();
  }
}

// A decimal-comma locale (de_DE) must not change a single number: the C locale of the
// process (as QApplication sets it) and the C++ global locale (what yaml-cpp 0.7's
// as<double>() would read through). The C++ locale is built here, so the test runs where
// de_DE.UTF-8 is not installed; the C locale is set when it is.
struct CommaDecimal : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(RosCameraInfoYaml, NumbersDoNotDependOnTheLocale) {
  auto ref = parse_ros_camera_info(kCanonical);
  ASSERT_TRUE(ref.ok()) << ref.error();
  const std::locale old_global = std::locale::global(std::locale(std::locale::classic(), new CommaDecimal));
  const std::string old_c = std::setlocale(LC_ALL, nullptr);
  const bool german = std::setlocale(LC_ALL, "de_DE.UTF-8") != nullptr;
  auto r = parse_ros_camera_info(kCanonical);
  std::setlocale(LC_ALL, old_c.c_str());
  std::locale::global(old_global);
  if (!german) std::cout << "(de_DE.UTF-8 is not installed: C++ global locale only)\n";
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_TRUE(bit_same(r->K, ref->K));
  EXPECT_TRUE(bit_same(r->D, ref->D));
  EXPECT_TRUE(bit_same(r->P, ref->P));
  EXPECT_EQ(r->D.at<double>(0, 0), -0.1);
}

void expect_error(const std::string& text, const std::string& needle) {
  auto p = parse_ros_camera_info(text);
  ASSERT_FALSE(p.ok()) << needle;
  EXPECT_NE(p.error().find(needle), std::string::npos) << p.error();
  EXPECT_EQ(p.error().find('\n'), std::string::npos) << p.error();
}

TEST(RosCameraInfoYaml, ErrorsAreOneLineWithTheLine) {
  std::string s = kCanonical;
  expect_error(s.replace(s.find("376.25"), 6, "'3,76'"), "line 7: camera_matrix.data: '3,76' is not a number");
  s = kCanonical;  // unquoted, the comma splits the list
  expect_error(s.replace(s.find("376.25"), 6, "3,76"), "line 7: camera_matrix: 10 values for 3x3");
  s = kCanonical;
  expect_error(s.replace(s.find("cols: 4"), 7, "cols: 5"), "line 20: projection_matrix: 12 values for 3x5");
  s = kCanonical;
  expect_error(s.replace(s.find("rows: 1\n  cols: 5"), 17, "rows: 5\n  cols: 1"),
               "line 9: distortion_coefficients is 5x1, expected 1xN");
  s = kCanonical;
  const std::string d5 = "cols: 5\n  data: [-0.1, 0.01, 0.001, -0.002, 0]";
  expect_error(s.replace(s.find(d5), d5.size(), "cols: 3\n  data: [1, 2, 3]"),
               "line 9: distortion_coefficients has 3 values");
  s = kCanonical;
  expect_error(s.replace(s.find("image_height: 480"), 17, "image_height: 480.5"), "line 2: image_height is not a positive integer");
  s = kCanonical;
  expect_error(s.replace(s.find("image_height: 480"), 17, "image_width: 480"), "line 2: image_width is given twice");
  s = kCanonical;
  expect_error(s.replace(s.find("plumb_bob"), 9, "\"fish\\neye\""), "line 8: distortion_model 'fish\\x0aeye' is not supported");
  s = kCanonical;
  expect_error(s.replace(s.find("[1, 0, 0, 0, 1, 0, 0, 0, 1]"), 27, "identity"),
               "line 16: rectification_matrix.data is a scalar, not a [list]");
  s = kCanonical;
  expect_error(s.replace(s.find("camera_name:"), 0, "camera_matrix: 7\n"), "camera_matrix is given twice");
  expect_error(kCanonical + "camera_matrix: [1, 2]\n", "line 21: camera_matrix is given twice");
  expect_error("image_width: 752\nimage_height: 480\ncamera_matrix: [1, 2]\n",
               "line 3: camera_matrix is missing or lacks rows/cols/data");
  // Syntax errors: yaml-cpp's message and line.
  expect_error("image_width: 640\nimage_height: 480\ncamera_matrix:\n  data: [1, 2", "line 4: YAML: list not closed");
  expect_error("image_width: 640\n  image_height: 480\n", "line 2: YAML: ");
  expect_error("a: {b: 1\n", "YAML: map not closed with '}'");
  expect_error("a: *nowhere\n", "YAML: the referenced anchor is not defined");
  expect_error("- 1\n- 2\n", "line 1: the document is not 'key: value' lines (it is a sequence)");
  expect_error("# only a comment\n", "empty file");
  expect_error("---\n...\n", "empty file");
}

TEST(RosCameraInfoYaml, ImportErrorsNameTheFile) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("palpation_ros_yaml_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string left = (dir / "left.yaml").string(), right = (dir / "right.yaml").string();
  std::string s = kCanonical;
  std::ofstream(left) << s.replace(s.find("701.125"), 7, "7O1.125");
  std::ofstream(right) << kCanonical;
  auto r = import_ros_camera_info(left, right);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), left + ": line 7: camera_matrix.data: '7O1.125' is not a number");
  std::ofstream(left) << "camera_matrix: [1,\n";
  r = import_ros_camera_info(left, right);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().rfind(left + ": line ", 0), 0u) << r.error();
  EXPECT_NE(r.error().find("YAML: "), std::string::npos) << r.error();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace palpation::tracking
