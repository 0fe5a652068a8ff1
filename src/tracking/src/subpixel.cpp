#include "tracking/subpixel.h"

#include <cmath>

namespace palpation::tracking {

QuadraticCoefficients fit_quadratic_3x3(const cv::Matx33d& z) {
  // z(row, col) = z(v + 1, u + 1). Normal equations of eq. 2.14 on the 3x3 grid, solved once
  // symbolically: d, e, c are first/cross differences, a, b second differences, f the
  // smoothed centre.
  double col_minus = 0, col_zero = 0, col_plus = 0;  // sums over v for u = -1, 0, 1
  double row_minus = 0, row_zero = 0, row_plus = 0;  // sums over u for v = -1, 0, 1
  for (int i = 0; i < 3; ++i) {
    col_minus += z(i, 0);
    col_zero += z(i, 1);
    col_plus += z(i, 2);
    row_minus += z(0, i);
    row_zero += z(1, i);
    row_plus += z(2, i);
  }
  QuadraticCoefficients q;
  q.d = (col_plus - col_minus) / 6.0;
  q.e = (row_plus - row_minus) / 6.0;
  q.c = (z(2, 2) - z(0, 2) - z(2, 0) + z(0, 0)) / 4.0;
  q.a = (col_plus + col_minus) / 6.0 - col_zero / 3.0;
  q.b = (row_plus + row_minus) / 6.0 - row_zero / 3.0;
  const double corners = z(0, 0) + z(0, 2) + z(2, 0) + z(2, 2);
  const double edges = z(0, 1) + z(1, 0) + z(1, 2) + z(2, 1);
  q.f = (5.0 * z(1, 1) + 2.0 * edges - corners) / 9.0;
  return q;
}

SubpixelPeak quadratic_peak(const cv::Matx33d& z, const SubpixelOptions& options) {
  SubpixelPeak peak;
  peak.coeffs = fit_quadratic_3x3(z);
  peak.value = z(1, 1);
  const QuadraticCoefficients& q = peak.coeffs;
  const double denom = q.c * q.c - 4.0 * q.a * q.b;
  // A maximum needs a negative-definite Hessian: a < 0 and 4ab - c^2 > 0.
  if (!(denom < -options.min_curvature) || !(q.a < 0.0) || !(q.b < 0.0)) {
    peak.status = PeakFitStatus::not_a_maximum;
    return peak;
  }
  const double u = (2.0 * q.d * q.b - q.c * q.e) / denom;  // eq. 2.15
  const double v = (2.0 * q.a * q.e - q.d * q.c) / denom;  // eq. 2.16
  if (!std::isfinite(u) || !std::isfinite(v) || std::abs(u) > options.max_offset ||
      std::abs(v) > options.max_offset) {
    peak.status = PeakFitStatus::outside;
    return peak;
  }
  peak.status = PeakFitStatus::ok;
  peak.dx = u;
  peak.dy = v;
  peak.value = q.a * u * u + q.b * v * v + q.c * u * v + q.d * u + q.e * v + q.f;
  return peak;
}

SubpixelPeak subpixel_peak(const cv::Mat& surface, cv::Point p, const SubpixelOptions& options) {
  CV_Assert(surface.type() == CV_32F);
  if (p.x < 1 || p.y < 1 || p.x > surface.cols - 2 || p.y > surface.rows - 2) {
    SubpixelPeak peak;
    peak.status = PeakFitStatus::at_border;
    if (p.x >= 0 && p.y >= 0 && p.x < surface.cols && p.y < surface.rows) peak.value = surface.at<float>(p);
    return peak;
  }
  cv::Matx33d z;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) z(r, c) = surface.at<float>(p.y - 1 + r, p.x - 1 + c);
  return quadratic_peak(z, options);
}

}  // namespace palpation::tracking
