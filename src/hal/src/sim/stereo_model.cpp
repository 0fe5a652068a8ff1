// Rectified pinhole pair in OpenCV's stereoRectify conventions.
#include <hal/sim/stereo_model.h>

#include <opencv2/core/persistence.hpp>

namespace palpation::hal::sim {

cv::Point2d StereoModel::project_left(const cv::Point3d& p_mm) const {
  return {fx * p_mm.x / p_mm.z + cx, fy * p_mm.y / p_mm.z + cy};
}

cv::Point2d StereoModel::project_right(const cv::Point3d& p_mm) const {
  // Right optical centre at (+b, 0, 0); same intrinsics, rows aligned (eq. 2.17).
  return {fx * (p_mm.x - baseline_mm) / p_mm.z + cx, fy * p_mm.y / p_mm.z + cy};
}

cv::Mat StereoModel::K() const {
  return (cv::Mat_<double>(3, 3) << fx, 0, cx, 0, fy, cy, 0, 0, 1);
}

cv::Mat StereoModel::Q() const {
  // stereoRectify: Q = [1 0 0 -cx; 0 1 0 -cy; 0 0 0 f; 0 0 -1/Tx (cx-cx')/Tx], Tx = -b.
  const double tx = -baseline_mm;
  return (cv::Mat_<double>(4, 4) << 1, 0, 0, -cx,  //
          0, 1, 0, -cy,                            //
          0, 0, 0, fx,                             //
          0, 0, -1.0 / tx, 0.0);
}

cv::Mat StereoModel::P1() const {
  return (cv::Mat_<double>(3, 4) << fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0);
}

cv::Mat StereoModel::P2() const {
  return (cv::Mat_<double>(3, 4) << fx, 0, cx, -fx * baseline_mm, 0, fy, cy, 0, 0, 0, 1, 0);
}

cv::Point3d StereoModel::triangulate(const cv::Point2d& left_px, double disparity_px) const {
  const double z = fx * baseline_mm / disparity_px;
  return {(left_px.x - cx) * z / fx, (left_px.y - cy) * z / fy, z};
}

StereoCalibration StereoModel::calibration() const {
  StereoCalibration c;
  c.image_width = width;
  c.image_height = height;
  c.K1 = K();
  c.K2 = K();
  c.D1 = cv::Mat::zeros(1, 5, CV_64F);
  c.D2 = cv::Mat::zeros(1, 5, CV_64F);
  c.R = cv::Mat::eye(3, 3, CV_64F);
  // X_right = R X_left + T with the right camera at +b: T = (-b, 0, 0) (mm).
  c.T = (cv::Mat_<double>(3, 1) << -baseline_mm, 0, 0);
  const double tx = -baseline_mm;
  const cv::Mat tx_cross = (cv::Mat_<double>(3, 3) << 0, 0, 0, 0, 0, -tx, 0, tx, 0);  // [T]x
  c.E = tx_cross * c.R;
  c.F = c.K2.inv().t() * c.E * c.K1.inv();
  c.R1 = cv::Mat::eye(3, 3, CV_64F);
  c.R2 = cv::Mat::eye(3, 3, CV_64F);
  c.P1 = P1();
  c.P2 = P2();
  c.Q = Q();
  return c;
}

bool write_calibration_yaml(const StereoCalibration& c, const std::string& path) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
  if (!fs.isOpened()) return false;
  fs << "image_width" << c.image_width << "image_height" << c.image_height;
  fs << "K1" << c.K1 << "D1" << c.D1 << "K2" << c.K2 << "D2" << c.D2;
  fs << "R" << c.R << "T" << c.T << "E" << c.E << "F" << c.F;
  fs << "R1" << c.R1 << "R2" << c.R2 << "P1" << c.P1 << "P2" << c.P2 << "Q" << c.Q;
  return true;
}

}  // namespace palpation::hal::sim
