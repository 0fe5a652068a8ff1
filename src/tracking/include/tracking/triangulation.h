#pragma once
// 3-D localisation from a rectified stereo correspondence (thesis 2.3.1.3.6): z = f b / d
// (eq. 2.17), X and Y through the disparity-to-depth matrix Q of cv::stereoRectify.
// The tracker depends only on this small struct, not on the calibration code.

#include <core/result.h>

#include <opencv2/core.hpp>

namespace palpation::tracking {

// Rectified pair geometry in the convention of cv::stereoRectify (horizontal rig):
//   P1 = [f 0 cx 0; 0 f cy 0; 0 0 1 0],  P2 = [f 0 cx_right Tx f; 0 f cy 0; 0 0 1 0]
//   Q  = [1 0 0 -cx; 0 1 0 -cy; 0 0 0 f; 0 0 -1/Tx (cx - cx_right)/Tx],  baseline = -Tx.
struct RectifiedGeometry {
  double focal_px = 0.0;    // f of the rectified cameras
  double cx = 0.0;          // principal point of the rectified left camera
  double cy = 0.0;
  double cx_right = 0.0;    // principal point column of the rectified right camera
  double baseline = 0.0;    // > 0, in the calibration's length unit (normally mm)
  int width = 0;            // rectified image size (0 = unknown)
  int height = 0;

  // Q of this geometry (CV_64F 4x4).
  cv::Matx44d q() const;
  // Disparity at which the two principal rays meet: d = f b / z + (cx - cx_right).
  double disparity_at_depth(double z) const { return focal_px * baseline / z + (cx - cx_right); }
};

// From Q (4x4, any float type), validated: a vertical rig, zero focal or baseline is an error.
Result<RectifiedGeometry> geometry_from_q(const cv::Mat& Q);
// From the rectified projections P1, P2 (3x4).
Result<RectifiedGeometry> geometry_from_projections(const cv::Mat& P1, const cv::Mat& P2);

struct TriangulatedPoint {
  bool valid = false;        // false for non-positive effective disparity (point at or behind infinity)
  cv::Point3d position;      // rectified left camera frame; NaN when !valid
};

// [X Y Z W]^T = Q [x y d 1]^T, point = (X, Y, Z) / W; Z = f b / (d - (cx - cx_right)) (eq. 2.17).
TriangulatedPoint triangulate(const RectifiedGeometry& geometry, double x_left, double y_left, double disparity_px);

}  // namespace palpation::tracking
