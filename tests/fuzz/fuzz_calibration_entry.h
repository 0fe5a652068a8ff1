#pragma once
// The fuzz entry for the ROS camera_info reader (tracking::parse_ros_camera_info, yaml-cpp),
// shared by the libFuzzer target fuzz_ros_camera_info.cpp (clang, PALPATION_BUILD_FUZZ=ON)
// and the corpus test that runs every file of tests/fuzz/corpus/ros_camera_info/ through it in
// the normal build (src/tracking/tests/calibration_fuzz_corpus_test.cpp). For any input: no
// crash (the sanitizers watch), a one-line error, or a camera_info whose shapes and values
// hold what the reader promises and that, written back as YAML, reads back bit for bit.
// Returns "" or what went wrong.

#include <core/numbers.h>
#include <tracking/calibration_io.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace palpation::fuzz {

// A YAML double-quoted scalar holding exactly `s` (bytes >= 0x80 are written as they are).
inline std::string ros_quoted(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    const auto u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (u < 0x20 || u == 0x7f) {
      static const char hex[] = "0123456789abcdef";
      out += "\\x";
      out += hex[u >> 4];
      out += hex[u & 15];
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

inline std::string ros_matrix_yaml(const char* name, const cv::Mat& m) {
  std::string s = std::string(name) + ":\n  rows: " + std::to_string(m.rows) + "\n  cols: " + std::to_string(m.cols) +
                  "\n  data: [";
  for (int i = 0; i < m.rows * m.cols; ++i) s += (i ? ", " : "") + numbers::format_round_trip(m.at<double>(i / m.cols, i % m.cols));
  return s + "]\n";
}

// camera_calibration_parsers' layout.
inline std::string ros_camera_info_yaml(const tracking::RosCameraInfo& c) {
  return "image_width: " + std::to_string(c.image_size.width) + "\nimage_height: " +
         std::to_string(c.image_size.height) + "\ncamera_name: " + ros_quoted(c.camera_name) + "\n" +
         ros_matrix_yaml("camera_matrix", c.K) + "distortion_model: " + ros_quoted(c.distortion_model) + "\n" +
         ros_matrix_yaml("distortion_coefficients", c.D) + ros_matrix_yaml("rectification_matrix", c.R) +
         ros_matrix_yaml("projection_matrix", c.P);
}

inline bool ros_bit_same(const cv::Mat& a, const cv::Mat& b) {
  return a.type() == b.type() && a.size() == b.size() && a.isContinuous() && b.isContinuous() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

inline std::string ros_matrix_problem(const cv::Mat& m, int rows, int cols, const char* name) {
  if (m.type() != CV_64F || m.rows != rows || (cols > 0 && m.cols != cols)) return std::string(name) + " has the wrong shape";
  for (int i = 0; i < m.rows * m.cols; ++i)
    if (!std::isfinite(m.at<double>(i / m.cols, i % m.cols))) return std::string(name) + " holds a non-finite value";
  return "";
}

inline std::string ros_camera_info_one_input(const std::uint8_t* data, std::size_t size) {
  const std::string text = size ? std::string(reinterpret_cast<const char*>(data), size) : std::string();
  auto info = tracking::parse_ros_camera_info(text);
  if (!info) {
    const std::string& e = info.error();
    if (e.empty() || e.find('\n') != std::string::npos || e.find('\r') != std::string::npos)
      return "error is not one line: " + e;
    return "";
  }
  if (info->image_size.width < 1 || info->image_size.height < 1 || info->image_size.width > 100000 ||
      info->image_size.height > 100000)
    return "image size out of range";
  if (info->distortion_model != "" && info->distortion_model != "plumb_bob" &&
      info->distortion_model != "rational_polynomial")
    return "unsupported distortion_model accepted";
  for (const std::string& p : {ros_matrix_problem(info->K, 3, 3, "K"), ros_matrix_problem(info->D, 1, -1, "D"),
                               ros_matrix_problem(info->R, 3, 3, "R"), ros_matrix_problem(info->P, 3, 4, "P")})
    if (!p.empty()) return p;
  const int n = info->D.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14) return "D has " + std::to_string(n) + " values";
  const std::string written = ros_camera_info_yaml(*info);
  auto back = tracking::parse_ros_camera_info(written);
  if (!back) return "written camera_info is refused: " + back.error();
  if (back->image_size != info->image_size || back->camera_name != info->camera_name ||
      back->distortion_model != info->distortion_model || !ros_bit_same(back->K, info->K) ||
      !ros_bit_same(back->D, info->D) || !ros_bit_same(back->R, info->R) || !ros_bit_same(back->P, info->P))
    return "camera_info changes when written and read back";
  return "";
}

}  // namespace palpation::fuzz
