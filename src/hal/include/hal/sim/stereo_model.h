#pragma once
// The simulated stereo endoscope: a rectified pinhole pair (left camera at the origin,
// right camera displaced by +baseline_mm along X; both looking down +Z).
//   u_l = fx X / Z + cx,  u_r = fx (X - b) / Z + cx,  v = fy Y / Z + cy,
//   disparity d = u_l - u_r = fx b / Z  (thesis eq. 2.17).
// Defaults are of the order of the da Vinci SD endoscope at ~50 mm working distance.

#include <opencv2/core.hpp>

namespace palpation::hal::sim {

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
};

}  // namespace palpation::hal::sim
