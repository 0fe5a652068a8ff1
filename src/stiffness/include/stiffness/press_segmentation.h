#pragma once
// Palpation event segmentation (thesis 2.5-2.6, fig. 2.24): the force stream is tared, each
// press is found by a hysteresis threshold above the noise, refined back to the contact
// onset and forward to the release, and the tool displacement is projected on the pressing
// direction estimated from the press itself (PCA of the loaded-phase motion), not on the
// camera axis: the tissue surface is rarely facing the camera.

#include <core/result.h>
#include <stiffness/palpation_log.h>
#include <stiffness/smoothing.h>

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace palpation::stiffness {

struct SegmentationOptions {
  double target_force_n = 8.0;        // the force the operator aims for (thesis 2.6: 8 N)
  double target_tolerance_n = 1.5;    // |peak - target| above this is flagged too hard / too soft
  double min_peak_fraction = 0.5;     // a press whose peak stays below this * target is rejected (weak)
  double contact_sigma = 6.0;         // contact threshold = max(min_contact_n, this * noise sigma) above the tare
  double min_contact_n = 0.2;         // floor of the contact threshold (noise-free logs)
  double onset_sigma = 2.0;           // onset/release refined to where the force is within this * sigma of the tare
  double release_hysteresis = 0.5;    // contact ends when the force falls below this * contact threshold
  double merge_gap_s = 0.15;          // contacts closer than this are one press (double if both peaks are prominent)
  double double_press_prominence = 0.25;  // a second force peak rising this * peak above the dip = double press
  double tare_window_s = 0.3;         // quiet window before the onset used for the local tare
  double pre_contact_s = 0.15;        // samples kept before the onset (the fit uses them to place the contact)
  double post_release_s = 0.05;       // samples kept after the release
  LocalPolynomialOptions depth_smoothing{0.05, 2};   // smoothed depth and its derivative (xdot)
  LocalPolynomialOptions force_smoothing{0.015, 2};  // smoothed force for peak and crossings
};

enum PressFlag : unsigned {
  kPressOk = 0,
  kPressWeak = 1u << 0,        // never reached min_peak_fraction * target: rejected
  kPressDouble = 1u << 1,      // two force peaks or two contacts merged: kept, flagged
  kPressTooHard = 1u << 2,     // peak above target + tolerance
  kPressTooSoft = 1u << 3,     // peak below target - tolerance
  kPressTruncated = 1u << 4,   // the log ends (or starts) inside the press: rejected
};
// "ok", or the flags joined by '|': "too_soft|double_press".
std::string press_flags_to_string(unsigned flags);
inline bool press_rejected(unsigned flags) { return (flags & (kPressWeak | kPressTruncated)) != 0; }

// One palpated point. Arrays cover [onset - pre_contact_s, release + post_release_s].
struct PressEvent {
  int index = 0;                     // 1-based, in time order
  unsigned flags = kPressOk;
  double t_contact_s = 0.0, t_peak_s = 0.0, t_release_s = 0.0;
  double tare_n = 0.0;               // force baseline subtracted for this press
  double peak_force_n = 0.0;         // tared, smoothed
  cv::Point2d contact_px;            // tool tip in the image at contact
  cv::Point3d contact_mm;            // tool tip at contact
  cv::Vec3d direction;               // unit pressing direction, into the tissue
  double direction_spread = 0.0;     // RMS off-axis motion / RMS on-axis motion during the press (0 = straight)
  std::size_t onset = 0, peak = 0, release = 0;  // indices into the arrays below
  std::vector<double> time_s;
  std::vector<double> force_n;       // tared
  std::vector<double> force_smooth_n;
  std::vector<double> depth_mm;      // displacement along `direction` since the onset sample (raw)
  std::vector<double> depth_smooth_mm;
  std::vector<double> velocity_mm_s; // derivative of the smoothed depth
  std::vector<cv::Point2d> image_px; // tool tip in the image
};

struct Segmentation {
  std::vector<PressEvent> presses;  // accepted and rejected, in time order
  double baseline_n = 0.0;          // global tare
  double noise_sigma_n = 0.0;       // force noise estimate
  double contact_threshold_n = 0.0;
  std::vector<std::string> warnings;
};

// Robust force baseline from the quiet periods: iteratively the median of the samples within
// 3 sigma of the current estimate, started at the 10th percentile (contacts only push up).
double force_baseline(const std::vector<double>& force_n, double sigma_n);

// Unit principal direction of the 3-D points (PCA); `spread` = sqrt(lambda2 + lambda3) / sqrt(lambda1).
cv::Vec3d principal_direction(const std::vector<cv::Point3d>& points, double* spread = nullptr);

// Finds the presses. A log without any contact is not an error: presses is empty and a
// warning says so.
Result<Segmentation> segment_presses(const PalpationLog& log, const SegmentationOptions& options = {});

}  // namespace palpation::stiffness
