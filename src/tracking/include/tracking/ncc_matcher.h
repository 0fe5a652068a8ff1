#pragma once
// NccMatcher: the gradient NCC of gradient_ncc.h (eq. 2.13-2.16) computed for many templates
// per frame.

#include "tracking/gradient_ncc.h"

#include <opencv2/core.hpp>

namespace palpation::tracking {

// The unmasked match_ncc computed faster, for callers that match many templates per
// frame (the surface tracker): the zero-mean NCC by single-precision DFTs into buffers kept
// across calls. cv::matchTemplate correlates float images through double-precision DFTs and
// allocates its DFT buffers on every call; here the template's mean is removed before the
// transform (and the window's mean, which a zero-mean template ignores), so the correlation is
// the NCC's numerator itself, with no large terms cancelling: the surface agrees with
// cv::TM_CCOEFF_NORMED to about 1e-6. Other methods fall back to match_ncc. One instance per
// thread (its buffers are its state).
class NccMatcher {
 public:
  NccMatch match(const cv::Mat& window, const cv::Mat& templ, const NccOptions& options = {});
  // Many templates against one window (the reacquisition's bank of hypotheses, all matched
  // over the same half-resolution window): set_window() transforms the window and sums it
  // once, and each match_in_window() then costs the template's transform, one spectrum
  // product and one inverse transform. TM_CCOEFF_NORMED only; `window` CV_32F.
  void set_window(const cv::Mat& window);
  NccMatch match_in_window(const cv::Mat& templ, const NccOptions& options = {});
  // The NCC surface of the last match (window minus template plus one on each side).
  const cv::Mat& surface() const { return surface_; }

 private:
  void prepare_window(const cv::Mat& window);
  void correlate_template(const cv::Mat& templ);
  NccMatch peak_of_surface(const NccOptions& options);
  cv::Mat templ_padded_, window_padded_, templ_spectrum_, window_spectrum_, product_, correlation_;
  cv::Mat sum_, sqsum_, surface_;
  cv::Size window_size_;   // of the window prepared (empty: none)
  double window_spread_ = 0.0;  // its mean squared deviation
};

}  // namespace palpation::tracking
