#include "tracking/instrument_end.h"

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

std::optional<cv::Point2d> instrument_end_in_mask(const cv::Mat& mask, double margin_px) {
  CV_Assert(mask.type() == CV_32F);
  // Centroid and second moments of the pixels above one half (one pass each, no buffers).
  double n = 0, sx = 0, sy = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const float* m = mask.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x)
      if (m[x] > 0.5f) n += 1, sx += x, sy += y;
  }
  if (n < 20) return std::nullopt;
  const cv::Point2d c(sx / n, sy / n);
  double mu20 = 0, mu02 = 0, mu11 = 0;
  for (int y = 0; y < mask.rows; ++y) {
    const float* m = mask.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x)
      if (m[x] > 0.5f) mu20 += (x - c.x) * (x - c.x), mu02 += (y - c.y) * (y - c.y), mu11 += (x - c.x) * (y - c.y);
  }
  const double angle = 0.5 * std::atan2(2.0 * mu11, mu20 - mu02);  // principal axis
  const cv::Point2d a(std::cos(angle), std::sin(angle));
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (int y = 0; y < mask.rows; ++y) {
    const float* m = mask.ptr<float>(y);
    for (int x = 0; x < mask.cols; ++x)
      if (m[x] > 0.5f) {
        const double t = (x - c.x) * a.x + (y - c.y) * a.y;
        lo = std::min(lo, t), hi = std::max(hi, t);
      }
  }
  auto inside = [&](cv::Point2d p) {
    return p.x >= margin_px && p.y >= margin_px && p.x <= mask.cols - 1 - margin_px && p.y <= mask.rows - 1 - margin_px;
  };
  const cv::Point2d e0 = c + lo * a, e1 = c + hi * a;
  const bool in0 = inside(e0), in1 = inside(e1);
  if (in0 == in1) return std::nullopt;
  return in0 ? e0 : e1;
}

}  // namespace palpation::tracking
