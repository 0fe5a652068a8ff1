#pragma once
// Phase correlation (thesis eq. 2.6-2.8): the normalised cross-power spectrum of two
// translated copies is a pure phase ramp whose inverse transform peaks at the shift.
//
// Own implementation instead of cv::phaseCorrelate because (1) cv::phaseCorrelate multiplies
// its window into the inputs in place for DFT-optimal sizes, (2) it allocates per call, and
// (3) its 5x5 centroid is biased towards integer shifts. Here the normalised cross-power
// spectrum is weighted by a Gaussian low-pass, so the correlation peak is a sampled Gaussian
// and a three-point log-parabola locates it without bias for a pure shift.

#include <opencv2/core.hpp>

namespace palpation::tracking {

struct PhaseCorrelationOptions {
  bool hann_window = true;        // taper the inputs so the periodic DFT sees no edge step
  double peak_sigma_px = 1.0;     // width of the Gaussian peak the spectral weighting produces
  // Search the peak only for |shift| <= this fraction of the size per axis (0.5 = everywhere);
  // the log-polar rotation axis uses 0.25 to skip the 180-degree twin of the spectrum peak.
  double max_shift_fraction_x = 0.5;
  double max_shift_fraction_y = 0.5;
};

struct PhaseShift {
  cv::Point2d shift;      // b(x) ~ a(x - shift): the content of b is moved by +shift
  double response = 0.0;  // peak height of the weighted correlation, 1 = perfect match
};

// Preallocates everything for one input size, so correlate() allocates nothing.
class PhaseCorrelator {
 public:
  PhaseCorrelator() = default;
  PhaseCorrelator(cv::Size size, const PhaseCorrelationOptions& options = {});

  cv::Size size() const { return size_; }
  // a, b: single-channel, size(), any depth (converted). Inputs are not modified.
  PhaseShift correlate(const cv::Mat& a, const cv::Mat& b);
  // With per-pixel weights (CV_32F, size(), 0..1) multiplied into the window: pixels of the
  // background around a tool can be left out (soft foreground masks).
  PhaseShift correlate(const cv::Mat& a, const cv::Mat& weight_a, const cv::Mat& b, const cv::Mat& weight_b);
  // Spectrum of `a` (windowed) kept for repeated correlate_with_reference() calls.
  void set_reference(const cv::Mat& a);
  PhaseShift correlate_with_reference(const cv::Mat& b);

 private:
  void forward(const cv::Mat& in, cv::Mat& spectrum, const cv::Mat& weight = cv::Mat());
  PhaseShift correlate_spectra(const cv::Mat& spec_a, const cv::Mat& spec_b);

  cv::Size size_;
  PhaseCorrelationOptions options_;
  cv::Mat window_;      // CV_32F Hann (or ones)
  cv::Mat weight_;      // CV_32F Gaussian low-pass per DFT bin
  cv::Mat work_;        // CV_32F windowed input
  cv::Mat weight_work_; // CV_32F window x weight
  cv::Mat spec_a_, spec_b_, spec_ref_, cross_;  // CV_32FC2
  cv::Mat surface_;     // CV_32F correlation surface
};

// Convenience: one correlation with a temporary correlator.
PhaseShift phase_correlate(const cv::Mat& a, const cv::Mat& b, const PhaseCorrelationOptions& options = {});

// Three-point Gaussian (log-parabola) peak offset from samples left, centre, right; falls
// back to a parabola when a sample is not positive. Result in [-1, 1].
double gaussian_peak_offset(double left, double centre, double right);

}  // namespace palpation::tracking
