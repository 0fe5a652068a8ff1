#include "tracking/rectifier.h"

#include "tracking/calibration_io.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace palpation::tracking {

Result<StereoRectifier> StereoRectifier::create(const StereoCalibration& calib, cv::Size camera_size,
                                                const RectifierOptions& options) {
  using R = Result<StereoRectifier>;
  if (auto st = validate_calibration(calib); !st) return R::failure(st.error());
  if (auto st = check_image_size(calib, camera_size); !st) return R::failure(st.error());
  StereoRectifier r;
  r.calib_ = calib;
  r.options_ = options;
  r.size_ = camera_size;
  try {
    cv::initUndistortRectifyMap(calib.K1, calib.D1, calib.R1, calib.P1, camera_size, CV_16SC2, r.map_left1_,
                                r.map_left2_);
    cv::initUndistortRectifyMap(calib.K2, calib.D2, calib.R2, calib.P2, camera_size, CV_16SC2, r.map_right1_,
                                r.map_right2_);
  } catch (const cv::Exception& ex) {
    return R::failure(std::string("cannot build the rectification maps: ") + ex.err);
  }
  return r;
}

Status StereoRectifier::rectify_one(int side, const cv::Mat& in, cv::Mat& out) const {
  if (!ready()) return Status::failure("rectifier has no calibration");
  if (side != 0 && side != 1) return Status::failure("side must be 0 (left) or 1 (right)");
  if (in.size() != size_)
    return Status::failure(std::string(side == 0 ? "left" : "right") + " image is " + std::to_string(in.cols) + "x" +
                           std::to_string(in.rows) + " but the calibration is for " + std::to_string(size_.width) +
                           "x" + std::to_string(size_.height));
  if (in.data == out.data) return Status::failure("rectify cannot work in place: pass a separate output image");
  const cv::Mat& m1 = side == 0 ? map_left1_ : map_right1_;
  const cv::Mat& m2 = side == 0 ? map_left2_ : map_right2_;
  // remap reuses `out` when its size and type already match: no allocation in the steady state.
  cv::remap(in, out, m1, m2, options_.interpolation, cv::BORDER_CONSTANT, cv::Scalar::all(options_.border_value));
  return Status::success();
}

Status StereoRectifier::rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& out_left, cv::Mat& out_right) const {
  if (auto st = rectify_one(0, left, out_left); !st) return st;
  return rectify_one(1, right, out_right);
}

std::vector<cv::Point2f> StereoRectifier::rectify_points(int side, const std::vector<cv::Point2f>& raw) const {
  std::vector<cv::Point2f> out;
  if (!ready() || raw.empty()) return out;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12);
  if (side == 0)
    cv::undistortPoints(raw, out, calib_.K1, calib_.D1, calib_.R1, calib_.P1, crit);
  else
    cv::undistortPoints(raw, out, calib_.K2, calib_.D2, calib_.R2, calib_.P2, crit);
  return out;
}

std::vector<cv::Point2f> StereoRectifier::raw_points(int side, const std::vector<cv::Point2f>& rectified) const {
  std::vector<cv::Point2f> out;
  if (!ready() || rectified.empty()) return out;
  const cv::Mat& K = side == 0 ? calib_.K1 : calib_.K2;
  const cv::Mat& D = side == 0 ? calib_.D1 : calib_.D2;
  const cv::Mat& Ri = side == 0 ? calib_.R1 : calib_.R2;
  const cv::Mat& P = side == 0 ? calib_.P1 : calib_.P2;
  // Rectified pixel -> ray in the rectified camera (P's 3x3 part), rotated back by R_i^T
  // into the raw camera, then projected with its intrinsics and distortion.
  const double fx = P.at<double>(0, 0), fy = P.at<double>(1, 1), cx = P.at<double>(0, 2), cy = P.at<double>(1, 2);
  std::vector<cv::Point3d> rays;
  rays.reserve(rectified.size());
  for (const auto& p : rectified) rays.emplace_back((p.x - cx) / fx, (p.y - cy) / fy, 1.0);
  cv::Mat rvec;
  cv::Rodrigues(Ri.t(), rvec);
  std::vector<cv::Point2d> projected;
  cv::projectPoints(rays, rvec, cv::Mat::zeros(3, 1, CV_64F), K, D, projected);
  for (const auto& p : projected) out.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
  return out;
}

}  // namespace palpation::tracking
