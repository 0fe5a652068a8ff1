#pragma once
// The matching method of thesis 2.3.1.3.4: normalised cross-correlation of the
// Gaussian-smoothed gradient-magnitude template against the gradient-magnitude search window
// (eq. 2.11-2.13), with the subpixel quadratic fit of eq. 2.14-2.16 on the NCC peak.

#include "tracking/subpixel.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace palpation::tracking {

struct GradientOptions {
  int sobel_ksize = 3;          // Sobel aperture for the x and y gradients
  int blur_ksize = 7;           // Gaussian kernel side (odd)
  double blur_sigma_px = 1.5;   // G of eq. 2.12: smooths the NCC peak so the quadratic fits it well
  // Pixels the gradient and the blur need around an output pixel.
  int margin() const { return sobel_ksize / 2 + blur_ksize / 2; }
};

// Computes Ori = G * |grad f| (eq. 2.11-2.12) for `roi` of `grey` (CV_8U or CV_32F), using the
// real image around the ROI where it exists (replicated only beyond the image border), into
// `out` (CV_32F, roi.size()). Buffers are reused across calls of the same size.
class GradientMagnitude {
 public:
  explicit GradientMagnitude(const GradientOptions& options = {}) : options_(options) {}
  const GradientOptions& options() const { return options_; }
  void compute(const cv::Mat& grey, const cv::Rect& roi, cv::Mat& out);
  // Whole image (for tests and initialisation).
  void compute(const cv::Mat& grey, cv::Mat& out) { compute(grey, cv::Rect(0, 0, grey.cols, grey.rows), out); }

 private:
  GradientOptions options_;
  cv::Mat padded_, gx_, gy_, magnitude_;
};

struct NccOptions {
  // cv::TM_CCOEFF_NORMED (zero-mean NCC) by default. Eq. 2.13 as printed is the un-centred
  // cv::TM_CCORR_NORMED; on all-positive gradient magnitudes that score is high everywhere
  // (about 0.8 on unrelated texture), so its peak is flat and a loss threshold meaningless.
  int method = cv::TM_CCOEFF_NORMED;
  SubpixelOptions subpixel;
};

struct NccMatch {
  bool found = false;          // a maximum with a full 3x3 neighbourhood and a valid fit
  PeakFitStatus fit = PeakFitStatus::not_a_maximum;
  cv::Point peak;              // integer argmax in the NCC surface (= template top-left in the window)
  cv::Point2d position;        // subpixel template top-left in window coordinates
  double score = 0.0;          // NCC at the integer maximum
};

// eq. 2.13 + eq. 2.14-2.16. `surface` is scratch (reused).
NccMatch match_ncc(const cv::Mat& window, const cv::Mat& templ, cv::Mat& surface, const NccOptions& options = {});
// The same with a CV_32F weight mask of the template's size (the tool's foreground): mean and
// variance of both the template and each window position are taken over the mask only. Filling
// the background with the template mean instead leaves the window's background in the
// denominator, which biases the peak towards positions whose background is flat.
NccMatch match_ncc(const cv::Mat& window, const cv::Mat& templ, const cv::Mat& mask, cv::Mat& surface,
                   const NccOptions& options = {});

// Mean of a gradient-magnitude image: the template's texture energy (grey levels per pixel).
double mean_gradient(const cv::Mat& gradient_magnitude);

}  // namespace palpation::tracking
