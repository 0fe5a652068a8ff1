#pragma once
// Real texture for the step tests: grey images from ../shared/data, and exact known
// transforms of them (subpixel shifts, rotations, scalings) rendered with Lanczos resampling.

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <string>

namespace palpation::tracking::test {

inline std::string shared_data(const std::string& relative) {
  return std::string(PALPATION_SHARED_DATA_DIR) + "/" + relative;
}

// Grey CV_8U image or empty when the shared data folder is absent.
inline cv::Mat load_grey(const std::string& relative) {
  return cv::imread(shared_data(relative), cv::IMREAD_GRAYSCALE);
}

#define PALPATION_REQUIRE_IMAGE(img, rel)                                                      \
  cv::Mat img = ::palpation::tracking::test::load_grey(rel);                                   \
  if (img.empty()) GTEST_SKIP() << "real data not found: " << ::palpation::tracking::test::shared_data(rel)

// The image transformed about `centre` by scale s, counter-clockwise rotation (degrees, screen)
// and then shifted by `shift`: out(x) = in(A^-1 (x - shift)).
inline cv::Mat transformed(const cv::Mat& in, cv::Point2d centre, double scale, double rotation_deg,
                           cv::Point2d shift = {0, 0}) {
  cv::Mat m = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(centre.x), static_cast<float>(centre.y)),
                                      rotation_deg, scale);
  m.at<double>(0, 2) += shift.x;
  m.at<double>(1, 2) += shift.y;
  cv::Mat out;
  cv::warpAffine(in, out, m, in.size(), cv::INTER_LANCZOS4, cv::BORDER_REFLECT);
  return out;
}

// Square patch of side n centred on the pixel grid point c (pixels c-n/2 .. c+n/2-1).
inline cv::Mat patch(const cv::Mat& img, cv::Point c, int n) {
  cv::Mat p;
  img(cv::Rect(c.x - n / 2, c.y - n / 2, n, n)).convertTo(p, CV_32F);
  return p;
}

}  // namespace palpation::tracking::test
