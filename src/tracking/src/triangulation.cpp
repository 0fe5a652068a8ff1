#include "tracking/triangulation.h"

#include <cmath>
#include <limits>

namespace palpation::tracking {

cv::Matx44d RectifiedGeometry::q() const {
  const double tx = -baseline;
  return cv::Matx44d(1, 0, 0, -cx,                //
                     0, 1, 0, -cy,                //
                     0, 0, 0, focal_px,           //
                     0, 0, -1.0 / tx, (cx - cx_right) / tx);
}

Result<RectifiedGeometry> geometry_from_q(const cv::Mat& Q) {
  if (Q.empty() || Q.rows != 4 || Q.cols != 4 || Q.channels() != 1)
    return Result<RectifiedGeometry>::failure("Q must be a 4x4 matrix");
  cv::Mat q;
  Q.convertTo(q, CV_64F);
  const auto at = [&](int r, int c) { return q.at<double>(r, c); };
  if (std::abs(at(0, 0) - 1.0) > 1e-9 || std::abs(at(1, 1) - 1.0) > 1e-9 || at(3, 2) == 0.0 || at(2, 3) <= 0.0)
    return Result<RectifiedGeometry>::failure("Q is not a horizontal-rig disparity-to-depth matrix");
  RectifiedGeometry g;
  g.cx = -at(0, 3);
  g.cy = -at(1, 3);
  g.focal_px = at(2, 3);
  const double tx = -1.0 / at(3, 2);
  g.baseline = std::abs(tx);
  // Q(3,3) = (cx - cx_right) / Tx; OpenCV's Q for Tx < 0 has Q(3,2) > 0.
  g.cx_right = g.cx - at(3, 3) * tx;
  if (!(g.baseline > 0.0) || !std::isfinite(g.baseline))
    return Result<RectifiedGeometry>::failure("Q has a zero or invalid baseline");
  return g;
}

Result<RectifiedGeometry> geometry_from_projections(const cv::Mat& P1, const cv::Mat& P2) {
  if (P1.rows != 3 || P1.cols != 4 || P2.rows != 3 || P2.cols != 4)
    return Result<RectifiedGeometry>::failure("P1 and P2 must be 3x4 matrices");
  cv::Mat p1, p2;
  P1.convertTo(p1, CV_64F);
  P2.convertTo(p2, CV_64F);
  RectifiedGeometry g;
  g.focal_px = p1.at<double>(0, 0);
  g.cx = p1.at<double>(0, 2);
  g.cy = p1.at<double>(1, 2);
  g.cx_right = p2.at<double>(0, 2);
  if (!(g.focal_px > 0.0)) return Result<RectifiedGeometry>::failure("P1 has a non-positive focal length");
  if (std::abs(p2.at<double>(1, 3)) > 1e-6 * std::abs(p2.at<double>(0, 3)) + 1e-9 ||
      p2.at<double>(0, 3) == 0.0)
    return Result<RectifiedGeometry>::failure("P2 is not a horizontal rectified rig (P2[0,3] = 0 or P2[1,3] != 0)");
  g.baseline = std::abs(p2.at<double>(0, 3) / p2.at<double>(0, 0));
  return g;
}

TriangulatedPoint triangulate(const RectifiedGeometry& geometry, double x_left, double y_left, double disparity_px) {
  const cv::Vec4d h = geometry.q() * cv::Vec4d(x_left, y_left, disparity_px, 1.0);
  TriangulatedPoint p;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (!(h[3] > 0.0) || !std::isfinite(h[3])) {
    p.position = cv::Point3d(nan, nan, nan);
    return p;
  }
  p.valid = true;
  p.position = cv::Point3d(h[0] / h[3], h[1] / h[3], h[2] / h[3]);
  return p;
}

}  // namespace palpation::tracking
