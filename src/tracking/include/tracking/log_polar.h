#pragma once
// Scale and rotation of the current template relative to the reference by Fourier-Mellin
// registration (thesis 2.3.1.3.3, eq. 2.9-2.10): the DFT magnitude of a template is
// invariant to its translation, and in log-polar coordinates a scaling by s and a rotation
// by theta of the template become a shift (-ln s, theta) of its magnitude spectrum, which
// phase correlation recovers. Working on the magnitude (not on the template itself) makes
// the estimate insensitive to the few pixels by which the predicted window is off centre.

#include "tracking/phase_correlation.h"

#include <opencv2/core.hpp>

namespace palpation::tracking {

struct LogPolarOptions {
  int template_size = 64;   // side of the (square) templates compared, px
  int radii = 64;           // log-radius samples (columns of the log-polar image)
  int angles = 128;         // angle samples over 360 degrees (rows); the magnitude repeats every 180
  // Outer radius of the log-polar map as a fraction of the Nyquist radius (size / 2): the
  // outermost frequencies are mostly noise and aliasing.
  double max_radius_fraction = 0.9;
  // Reddy-Chatterji high-pass on the magnitude, so the strong but shift-free low
  // frequencies do not dominate the log-polar correlation.
  bool high_pass = true;
  PhaseCorrelationOptions correlation{true, 1.0, 0.5, 0.25};
  // Registration passes when no prior estimate is given. One pass against the plain reference
  // is biased towards s = 1 (the fixed Hann window, about -10 % of ln s); each further pass
  // registers against the reference warped by the estimate so far and halves the residual.
  int passes = 4;
};

struct ScaleRotation {
  double scale = 1.0;         // current size / reference size
  double rotation_deg = 0.0;  // current rotated counter-clockwise on screen (OpenCV's getRotationMatrix2D sense)
  double response = 0.0;      // log-polar phase-correlation peak, 1 = perfect
};

class LogPolarRegistration {
 public:
  LogPolarRegistration() = default;
  explicit LogPolarRegistration(const LogPolarOptions& options);

  const LogPolarOptions& options() const { return options_; }
  // Reference patch (square, single channel, at least template_size; larger patches give
  // the refinement passes real texture where a shrunk or rotated template needs it). Its
  // central template's log-polar spectrum is kept.
  void set_reference(const cv::Mat& reference_patch);
  // With a soft foreground mask of the patch (CV_32F 0..1, same size): the mask is warped
  // with the reference and weights both templates, so background that does not move with
  // the tool does not pull the estimate.
  void set_reference(const cv::Mat& reference_patch, const cv::Mat& mask_patch);
  // Scale and rotation of `current` (template_size square) relative to the reference,
  // options().passes passes from the identity.
  ScaleRotation estimate(const cv::Mat& current);
  // `passes` passes starting from `prior` (e.g. the previous frame's estimate: a tracker
  // needs one pass per frame, the residual is then only the frame-to-frame change).
  ScaleRotation estimate(const cv::Mat& current, const ScaleRotation& prior, int passes);

  // Windowed, high-passed DFT magnitude with the zero frequency at (size/2, size/2).
  void magnitude_spectrum(const cv::Mat& templ, cv::Mat& magnitude, const cv::Mat& weight = cv::Mat());
  // Bilinear log-polar resampling of a centred magnitude spectrum (radii x angles).
  void log_polar(const cv::Mat& magnitude, cv::Mat& log_polar_image) const;
  // Columns per unit of ln(radius), i.e. the log-polar scale factor.
  double log_base() const;

 private:
  LogPolarOptions options_;
  PhaseCorrelator correlator_;
  cv::Mat reference_patch_, mask_patch_, warped_, warped_mask_, weight_;
  cv::Mat window_, high_pass_, work_, spectrum_, planes_[2], magnitude_, shifted_, polar_, polar_current_;
};

// The updated template (eq. 2.9-2.10): the reference patch scaled by `scale` and rotated
// counter-clockwise by `rotation_deg` about its centre, resampled bilinearly into `out`
// (out_size square, centred on the same point). Drift-free: always from the reference.
void warp_reference(const cv::Mat& reference_patch, double scale, double rotation_deg, int out_size, cv::Mat& out);
// warp_reference()'s map (reference pixel -> out pixel) for a reference of in_size and an out of
// out_size, both square: where a point of the reference lands in the warped one.
cv::Matx23d reference_warp_matrix(double scale, double rotation_deg, int in_size, int out_size);

}  // namespace palpation::tracking
