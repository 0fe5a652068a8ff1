#pragma once
// Helpers shared by the simulated-rig tests: NCC patch search with the thesis's sub-pixel fit.

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>

namespace sim_test {

inline cv::Mat grey(const cv::Mat& bgr) {
  cv::Mat g;
  cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
  g.convertTo(g, CV_32F);
  return g;
}

// NCC search of `patch` (odd size) in `image` around `guess`; sub-pixel peak by a 2-D quadratic
// least-squares fit over the 3x3 neighbourhood (eq. 2.14-2.16).
inline cv::Point2d find_patch(const cv::Mat& image, const cv::Mat& patch, cv::Point guess, int radius, double* score = nullptr) {
  const int h = patch.rows / 2;
  const cv::Rect win(guess.x - h - radius, guess.y - h - radius, patch.cols + 2 * radius, patch.rows + 2 * radius);
  cv::Mat res;
  cv::matchTemplate(image(win), patch, res, cv::TM_CCOEFF_NORMED);
  double mx;
  cv::Point loc;
  cv::minMaxLoc(res, nullptr, &mx, nullptr, &loc);
  if (score) *score = mx;
  cv::Mat a(9, 6, CV_64F), b(9, 1, CV_64F);
  int r = 0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx, ++r) {
      const int yy = std::clamp(loc.y + dy, 0, res.rows - 1), xx = std::clamp(loc.x + dx, 0, res.cols - 1);
      a.at<double>(r, 0) = dx * dx;
      a.at<double>(r, 1) = dy * dy;
      a.at<double>(r, 2) = dx * dy;
      a.at<double>(r, 3) = dx;
      a.at<double>(r, 4) = dy;
      a.at<double>(r, 5) = 1;
      b.at<double>(r) = res.at<float>(yy, xx);
    }
  }
  cv::Mat c;
  cv::solve(a, b, c, cv::DECOMP_SVD);
  const double ca = c.at<double>(0), cb = c.at<double>(1), cc = c.at<double>(2), cd = c.at<double>(3), ce = c.at<double>(4);
  const double den = cc * cc - 4 * ca * cb;
  const double sx = (2 * cb * cd - cc * ce) / den, sy = (2 * ca * ce - cd * cc) / den;  // eq. 2.15, 2.16
  return {win.x + h + loc.x + sx, win.y + h + loc.y + sy};
}


}  // namespace sim_test
