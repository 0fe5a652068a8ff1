#pragma once
// Subpixel peak of a correlation surface (thesis 2.3.1.3.5): a six-coefficient quadratic
// NCC(u, v) = a u^2 + b v^2 + c u v + d u + e v + f (eq. 2.14) fitted by least squares to the
// 3x3 neighbourhood of the integer maximum, and its stationary point in closed form
// (eq. 2.15-2.16, Gleason et al.).

#include <opencv2/core.hpp>

namespace palpation::tracking {

enum class PeakFitStatus {
  ok,             // a proper maximum inside the 3x3 neighbourhood
  not_a_maximum,  // the fitted quadratic is flat, a saddle or a minimum (c^2 - 4ab >= 0 or a > 0)
  outside,        // the stationary point lies more than `max_offset` from the centre sample
  at_border,      // the integer peak has no full 3x3 neighbourhood in the surface
};

struct QuadraticCoefficients {
  double a = 0, b = 0, c = 0, d = 0, e = 0, f = 0;  // eq. 2.14
};

struct SubpixelPeak {
  PeakFitStatus status = PeakFitStatus::not_a_maximum;
  double dx = 0.0;      // offset of the maximum from the centre sample (u axis = columns)
  double dy = 0.0;      // (v axis = rows); both 0 when status != ok
  double value = 0.0;   // fitted surface value at the maximum (centre sample when not ok)
  QuadraticCoefficients coeffs;
};

struct SubpixelOptions {
  // Largest accepted |dx|, |dy| in samples; a true maximum next to the centre sample lies
  // within half a sample, 1 leaves room for noise but rejects extrapolation.
  double max_offset = 1.0;
  // |c^2 - 4ab| below this counts as degenerate (a flat or ridge-shaped surface).
  double min_curvature = 1e-12;
};

// Least-squares fit of eq. 2.14 to z(v+1, u+1), u, v in {-1, 0, 1} (closed form: the 3x3
// design matrix is orthogonal after centring, so each coefficient is a fixed stencil).
QuadraticCoefficients fit_quadratic_3x3(const cv::Matx33d& z);

// eq. 2.15-2.16 on the fitted coefficients, with the degenerate cases guarded.
SubpixelPeak quadratic_peak(const cv::Matx33d& z, const SubpixelOptions& options = {});

// The subpixel maximum of `surface` (CV_32F) around its integer maximum `peak`.
SubpixelPeak subpixel_peak(const cv::Mat& surface, cv::Point peak, const SubpixelOptions& options = {});

}  // namespace palpation::tracking
