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
  double min_contact_s = 0.02;        // a contact shorter than this is a noise spike (or an interrogator glitch): dropped
  double double_press_prominence = 0.25;  // a second force peak rising this * peak above the dip = double press
  // A contact that begins within retouch_window_s of the previous press's release and peaks
  // below retouch_peak_fraction * that press's peak is its re-touch, not a press: with fast
  // unloading the tool outruns the viscous tissue (the force drops to zero) and, as the
  // retraction slows, the elastic force comes back for a moment. It is left out of the
  // presses (not listed as a weak one). Measured on the variable-operator bench (unloading
  // 0.6-1 s, lambda 4-10 % of K): 707 such contacts in 720 sessions; in the 20-press ones
  // 0.13-0.47 s after the release, peaks <= 0.19 N (docs/stiffness.md, "Presses", item 8).
  double retouch_window_s = 0.6;
  double retouch_peak_fraction = 0.1;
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

// True when `press` is the re-touch of `previous` (SegmentationOptions::retouch_window_s).
bool is_retouch(const PressEvent& press, const PressEvent& previous, const SegmentationOptions& options);

// The press's scalars (times, indices, force, contact, direction, flags) without its
// per-sample curves: what is kept of a press once its point holds the curves, or shown.
PressEvent press_without_curves(const PressEvent& press);

struct Segmentation {
  std::vector<PressEvent> presses;  // accepted and rejected, in time order
  double baseline_n = 0.0;          // global tare
  double noise_sigma_n = 0.0;       // force noise estimate
  double contact_threshold_n = 0.0;
  std::vector<std::string> warnings;
};

// Force levels of a log (its noise, baseline and the thresholds derived from them). The offline
// analysis takes them from the whole log; the online one from the recent force history.
struct ForceStatistics {
  double noise_sigma_n = 0.0;        // robust_noise_sigma of the force
  double baseline_n = 0.0;           // global tare (force_baseline)
  double contact_threshold_n = 0.0;  // tared force above this starts a contact
  double release_level_n = 0.0;      // ... and below this ends it (release_hysteresis * threshold)
  double onset_level_n = 0.0;        // onset / release are walked out to within this of the local tare
};

// Statistics of a force history (at least 3 samples for a noise estimate).
ForceStatistics force_statistics(const std::vector<double>& force_n, const SegmentationOptions& options = {});

// One contact of the hysteresis threshold: [begin, end) are the samples from where the tared
// force left the release level to where it fell below it again (end = log size when the log
// ends inside it). Contacts closer than merge_gap_s are merged into one; then ones shorter than
// min_contact_s (that have ended) are dropped.
struct Contact {
  std::size_t begin = 0, end = 0;
};
std::vector<Contact> find_contacts(const std::vector<double>& time_s, const std::vector<double>& force_n,
                                   const ForceStatistics& stats, const SegmentationOptions& options = {});

// What one press may use of the log: samples [first, next_begin). The previous press's stored
// window ends before `first`; the next contact begins at `next_begin` (the log size after the
// last contact). A contact that begins at sample 0 began before the log (truncated) unless
// `rest_before_log`: the log is a stretch of a longer stream that starts right after a press's
// stored window, where the force is known to be at rest.
struct PressLimits {
  std::size_t first = 0;
  std::size_t next_begin = 0;
  bool rest_before_log = false;
};

// A press and where its stored window lies in the log: samples [window_begin, window_end).
struct BuiltPress {
  PressEvent event;
  std::size_t window_begin = 0, window_end = 0;
};

// The press of one contact: local tare, onset and release refinement, stored window, smoothed
// force and depth, pressing direction, flags. event.index is left 0 (the caller numbers).
BuiltPress build_press(const PalpationLog& log, const Contact& contact, const PressLimits& limits,
                       const ForceStatistics& stats, const SegmentationOptions& options = {});

// Robust force baseline from the quiet periods: iteratively the median of the samples within
// 3 sigma of the current estimate, started at the 10th percentile (contacts only push up).
double force_baseline(const std::vector<double>& force_n, double sigma_n);

// Unit principal direction of the 3-D points (PCA); `spread` = sqrt(lambda2 + lambda3) / sqrt(lambda1).
cv::Vec3d principal_direction(const std::vector<cv::Point3d>& points, double* spread = nullptr);

// Finds the presses, with the force statistics of the whole log. A log without any contact is
// not an error: presses is empty and a warning says so.
Result<Segmentation> segment_presses(const PalpationLog& log, const SegmentationOptions& options = {});

// The same with given statistics (find_contacts, then build_press for each contact in turn).
Result<Segmentation> segment_presses(const PalpationLog& log, const ForceStatistics& stats,
                                     const SegmentationOptions& options = {});

}  // namespace palpation::stiffness
