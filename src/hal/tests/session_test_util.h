#pragma once
// Helpers shared by the session/replay tests: synthetic frames that differ per frame and
// per eye (so a swapped or repeated frame is caught), and a scratch folder per test.

#include <hal/session/session_writer.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

namespace palpation::hal::session::testing {

// The whole file as bytes (empty when it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::string scratch_dir(const std::string& name) {
  auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path p = std::filesystem::temp_directory_path() /
                            ("palpation_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" +
                             info->name() + "_" + name);
  std::filesystem::remove_all(p);
  return p.string();
}

// Same size, type and every pixel.
inline bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// A textured image unique to (frame, eye): noise plus a moving square and the frame number.
inline cv::Mat synthetic_image(int frame, SourceId eye, int width = 96, int height = 64, bool color = true) {
  cv::Mat img(height, width, color ? CV_8UC3 : CV_8UC1);
  cv::RNG rng(static_cast<std::uint64_t>(frame) * 2 + (eye == SourceId::Right ? 1 : 0) + 7);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  cv::rectangle(img, cv::Rect((frame * 3) % (width - 10), 5, 10, 10), cv::Scalar::all(frame % 256), cv::FILLED);
  return img;
}

inline StereoPair synthetic_pair(int frame, double fps = 30.0, int width = 96, int height = 64, bool color = true) {
  StereoPair p;
  p.index = frame;
  p.left.image = synthetic_image(frame, SourceId::Left, width, height, color);
  p.left.time_s = frame / fps;
  p.left.index = frame;
  p.left.source = SourceId::Left;
  p.right.image = synthetic_image(frame, SourceId::Right, width, height, color);
  p.right.time_s = frame / fps + 0.0004;  // a small, known skew
  p.right.index = frame;
  p.right.source = SourceId::Right;
  return p;
}

inline ForceSample synthetic_force(std::uint64_t serial, double rate_hz = 1000.0) {
  ForceSample s;
  s.serial = serial;
  s.time_s = static_cast<double>(serial) / rate_hz;
  for (int i = 0; i < 4; ++i) s.wavelength_nm[static_cast<std::size_t>(i)] = 1535.0 + 5.0 * i + 1e-4 * static_cast<double>(serial % 97);
  s.fx_n = 0.01 * static_cast<double>(serial % 50);
  s.fy_n = -0.02 * static_cast<double>(serial % 30);
  s.f_n = std::hypot(s.fx_n, s.fy_n);
  s.force_valid = serial % 10 != 3;  // some invalid samples
  if (!s.force_valid) s.fx_n = s.fy_n = s.f_n = std::nan("");
  return s;
}

inline SessionWriterOptions small_options(int width = 96, int height = 64, int frames_per_segment = 10) {
  SessionWriterOptions o;
  o.metadata.fps = 30.0;
  o.metadata.force_rate_hz = 1000.0;
  o.metadata.left_camera = "test:left";
  o.metadata.right_camera = "test:right";
  o.metadata.force_sensor = "test";
  o.metadata.video.width = width;
  o.metadata.video.height = height;
  o.metadata.video.frames_per_segment = frames_per_segment;
  o.calibration_yaml = "%YAML:1.0\n---\nimage_width: 96\nimage_height: 64\n";
  return o;
}

}  // namespace palpation::hal::session::testing
