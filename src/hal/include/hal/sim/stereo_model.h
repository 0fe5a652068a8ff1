#pragma once
// The simulated stereo endoscope: a rectified pinhole pair (left camera at the origin,
// right camera displaced by +baseline_mm along X; both looking down +Z).
//   u_l = fx X / Z + cx,  u_r = fx (X - b) / Z + cx,  v = fy Y / Z + cy,
//   disparity d = u_l - u_r = fx b / Z  (thesis eq. 2.17).
// Defaults are of the order of the da Vinci SD endoscope at ~50 mm working distance.

#include <opencv2/core.hpp>

#include <string>

namespace palpation::hal::sim {

// The pair's calibration in the layout of data/calib/*.yaml (design.md, Calibration). The
// images are already rectified: R1 = R2 = I, zero distortion, T = (-baseline, 0, 0) mm.
struct StereoCalibration {
  int image_width = 0;
  int image_height = 0;
  cv::Mat K1, D1, K2, D2, R, T, E, F, R1, R2, P1, P2, Q;  // CV_64F
};

struct StereoModel {
  int width = 640;
  int height = 480;
  double fx = 700.0;          // px
  double fy = 700.0;          // px
  double cx = 319.5;          // px
  double cy = 239.5;          // px
  double baseline_mm = 5.0;   // distance between the optical centres

  cv::Point2d project_left(const cv::Point3d& p_mm) const;
  cv::Point2d project_right(const cv::Point3d& p_mm) const;
  double disparity_px(double z_mm) const { return fx * baseline_mm / z_mm; }
  // 4x4 disparity-to-depth matrix as cv::stereoRectify returns it (CV_64F).
  cv::Mat Q() const;
  // 3x4 rectified projection matrices P1, P2 (CV_64F).
  cv::Mat P1() const;
  cv::Mat P2() const;
  // 3x3 intrinsics of either camera (CV_64F).
  cv::Mat K() const;
  // Inverse of the projection: left pixel + disparity -> 3-D point (eq. 2.17).
  cv::Point3d triangulate(const cv::Point2d& left_px, double disparity_px) const;
  // Full calibration record (K1, D1, ..., Q) of this pair.
  StereoCalibration calibration() const;
};

// Writes the calibration as OpenCV FileStorage YAML with the keys of data/calib/*.yaml;
// false when the file cannot be written.
bool write_calibration_yaml(const StereoCalibration& calibration, const std::string& path);

}  // namespace palpation::hal::sim
