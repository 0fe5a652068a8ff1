#pragma once
// Run-time rectification (thesis Algorithm 1, stereoRemap): remaps each incoming pair with
// tables precomputed once by initUndistortRectifyMap (CV_16SC2 + interpolation table, the
// fastest layout for cv::remap).

#include <core/result.h>
#include <tracking/calibration.h>

#include <opencv2/core.hpp>

namespace palpation::tracking {

struct RectifierOptions {
  int interpolation = 1;  // cv::INTER_LINEAR (1); cv::INTER_NEAREST (0) is faster and blockier
  int border_value = 0;   // grey level outside the source image
};

class StereoRectifier {
 public:
  StereoRectifier() = default;
  // Builds the tables. `camera_size` is the size of the images that will be passed to
  // rectify(); it must equal the calibration's image size (else an error naming both).
  static Result<StereoRectifier> create(const StereoCalibration& calib, cv::Size camera_size,
                                        const RectifierOptions& options = {});

  // Remaps one pair (any depth/channels cv::remap takes; both the same size as the camera).
  // out_left/out_right are reused when they already have the right size and type, so a
  // caller that keeps them across frames allocates nothing per frame.
  Status rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& out_left, cv::Mat& out_right) const;
  // Remaps a single image of one side (0 = left, 1 = right).
  Status rectify_one(int side, const cv::Mat& in, cv::Mat& out) const;

  bool ready() const { return !map_left1_.empty(); }
  cv::Size image_size() const { return size_; }
  const StereoCalibration& calibration() const { return calib_; }
  // Rectified projection of raw points (for overlays), same as undistortPoints(K, D, R_i, P_i).
  std::vector<cv::Point2f> rectify_points(int side, const std::vector<cv::Point2f>& raw) const;
  // The inverse: where rectified points lie in the raw image (to draw on raw views).
  std::vector<cv::Point2f> raw_points(int side, const std::vector<cv::Point2f>& rectified) const;

 private:
  StereoCalibration calib_;
  RectifierOptions options_;
  cv::Size size_;
  cv::Mat map_left1_, map_left2_, map_right1_, map_right2_;
};

}  // namespace palpation::tracking
