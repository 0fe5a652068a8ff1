#pragma once
// Normalised cross-correlation of many templates of one size against one search window
// (cv::TM_CCOEFF_NORMED's surface), for the reacquisition's bank of (s, theta) hypotheses:
// every hypothesis is matched against the same half-resolution window, so the window's
// spectrum and its per-position mean and energy are computed once per frame (set_window), and
// each template then costs one forward and one inverse DFT, on one thread. cv::matchTemplate
// recomputes the window's transform and sums for every template (docs/tracking.md, Speed).
//
// With T' = T - mean(T) over the template's N pixels, at each top-left (x, y):
//   num = sum T'(u,v) I(x+u, y+v)        (a cross-correlation: the DFT product below)
//   den = |T'| * sqrt(sum I^2 - (sum I)^2 / N)   over the window's N pixels there
//   r   = num / den, with matchTemplate's convention where den ~ 0 (flat window or template).
#include <opencv2/core.hpp>

namespace palpation::tracking {

class WindowCorrelator {
 public:
  // `window` CV_32F (copied into the transform), every template `template_size`. A window
  // smaller than the template leaves the correlator empty: best() then finds nothing.
  void set_window(const cv::Mat& window, cv::Size template_size);
  bool empty() const { return result_size_.width <= 0 || result_size_.height <= 0; }
  // The size of the surface: window - template + 1 in each axis.
  cv::Size result_size() const { return result_size_; }

  struct Peak {
    bool found = false;
    double score = -2.0;
    cv::Point at;  // top-left of the template in the window
  };
  // The surface's maximum (the first, in row order, on a tie, as cv::minMaxLoc). `templ` CV_32F
  // of the size given to set_window.
  Peak best(const cv::Mat& templ);
  // The whole surface (CV_32F, result_size()).
  void surface(const cv::Mat& templ, cv::Mat& out);

 private:
  cv::Size template_size_, result_size_, dft_size_;
  cv::Mat window_spectrum_;     // DFT of the zero-padded window
  cv::Mat window_energy_;       // CV_64F: sqrt(sum I^2 - (sum I)^2 / N) per top-left
  cv::Mat sum_, sqsum_;         // the window's integral images
  cv::Mat padded_, spectrum_, product_, correlation_, surface_scratch_;  // per-template scratch
};

}  // namespace palpation::tracking
