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
  // The NCC surface of the last match (window minus template plus one on each side).
  const cv::Mat& surface() const { return surface_; }

 private:
  void correlate(const cv::Mat& window, const cv::Mat& templ);
  cv::Mat templ_padded_, window_padded_, templ_spectrum_, window_spectrum_, product_, correlation_;
  cv::Mat sum_, sqsum_, surface_;
};

}  // namespace palpation::tracking
