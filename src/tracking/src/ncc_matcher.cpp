#include "tracking/ncc_matcher.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

void NccMatcher::prepare_window(const cv::Mat& window) {
  // A DFT as large as the window makes the circular correlation exact on the valid positions.
  const int dw = cv::getOptimalDFTSize(window.cols), dh = cv::getOptimalDFTSize(window.rows);
  const cv::Rect w_rect(0, 0, window.cols, window.rows);
  window_size_ = window.size();
  window_padded_.create(dh, dw, CV_32F);
  if (dw > window.cols || dh > window.rows) window_padded_.setTo(0);
  cv::subtract(window, cv::mean(window), window_padded_(w_rect));
  cv::dft(window_padded_, window_spectrum_, 0, window.rows);
  // Window sums and sums of squares per template position (double: no loss on large windows).
  cv::integral(window_padded_(w_rect), sum_, sqsum_, CV_64F, CV_64F);
  const double window_area = static_cast<double>(window.cols) * window.rows;
  window_spread_ = cv::norm(window_padded_(w_rect), cv::NORM_L2SQR) / window_area;
}

void NccMatcher::correlate_template(const cv::Mat& templ) {
  const int tw = templ.cols, th = templ.rows;
  const cv::Size out(window_size_.width - tw + 1, window_size_.height - th + 1);
  const cv::Rect t_rect(0, 0, tw, th);
  templ_padded_.create(window_padded_.size(), CV_32F);
  templ_padded_.setTo(0);
  cv::subtract(templ, cv::mean(templ), templ_padded_(t_rect));
  // Only the template's rows are non-zero, and only `out.height` output rows are needed.
  cv::dft(templ_padded_, templ_spectrum_, 0, th);
  cv::mulSpectrums(window_spectrum_, templ_spectrum_, product_, 0, true);
  cv::dft(product_, correlation_, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_REAL_OUTPUT, out.height);
  const double templ_norm = cv::norm(templ_padded_(t_rect));
  const double area = static_cast<double>(tw) * th;
  // The DFT's rounding error in the correlation grows with the whole window's spread; where a
  // position's own spread is below 1% of it (a flat patch: an occluder, a saturated highlight)
  // the quotient would be that error magnified, so such a position scores 0, as a flat one
  // does in cv::matchTemplate.
  const double min_spread = std::max(1e-4 * window_spread_ * area, 1e-12);
  surface_.create(out, CV_32F);
  for (int y = 0; y < out.height; ++y) {
    const double* s0 = sum_.ptr<double>(y);
    const double* s1 = sum_.ptr<double>(y + th);
    const double* q0 = sqsum_.ptr<double>(y);
    const double* q1 = sqsum_.ptr<double>(y + th);
    const float* c = correlation_.ptr<float>(y);
    float* r = surface_.ptr<float>(y);
    for (int x = 0; x < out.width; ++x) {
      const double s = s1[x + tw] - s1[x] - s0[x + tw] + s0[x];
      const double q = q1[x + tw] - q1[x] - q0[x + tw] + q0[x];
      const double spread = q - s * s / area;
      r[x] = spread > min_spread && templ_norm > 0
                 ? static_cast<float>(std::clamp(c[x] / (std::sqrt(spread) * templ_norm), -1.0, 1.0))
                 : 0.0f;
    }
  }
}

NccMatch NccMatcher::peak_of_surface(const NccOptions& options) {
  NccMatch r;
  double max_value = 0;
  cv::minMaxLoc(surface_, nullptr, &max_value, nullptr, &r.peak);
  r.score = max_value;
  const SubpixelPeak p = subpixel_peak(surface_, r.peak, options.subpixel);
  r.fit = p.status;
  if (p.status != PeakFitStatus::ok) return r;
  r.found = true;
  r.position = cv::Point2d(r.peak.x + p.dx, r.peak.y + p.dy);
  return r;
}

void NccMatcher::set_window(const cv::Mat& window) {
  CV_Assert(window.type() == CV_32F);
  prepare_window(window);
}

NccMatch NccMatcher::match_in_window(const cv::Mat& templ, const NccOptions& options) {
  CV_Assert(templ.type() == CV_32F && options.method == cv::TM_CCOEFF_NORMED);
  if (window_size_.width < templ.cols + 2 || window_size_.height < templ.rows + 2) return {};
  correlate_template(templ);
  return peak_of_surface(options);
}

NccMatch NccMatcher::match(const cv::Mat& window, const cv::Mat& templ, const NccOptions& options) {
  if (options.method != cv::TM_CCOEFF_NORMED || window.type() != CV_32F || templ.type() != CV_32F)
    return match_ncc(window, templ, surface_, options);
  if (window.cols < templ.cols + 2 || window.rows < templ.rows + 2) return {};
  prepare_window(window);
  return match_in_window(templ, options);
}

}  // namespace palpation::tracking
