#pragma once
// Multi-template lung-surface tracker (thesis 3.3, fig. 3.3): each clicked landmark keeps its
// own 50x50 reference, the scale/rotation template update and gradient-NCC matching of the
// tracking library (eq. 2.9-2.16; reused from tracking/, not copied), and its own inter-frame
// motion predictor (BMFLC Kalman, eq. 3.3-3.17) that places the search window (150x150 by
// default instead of 500x500). A low score widens the window; a template that cannot be found
// is lost with a reason and reacquired in a widened window. Templates are independent: they
// run in parallel (cv::parallel_for_) and give the same numbers as a serial run.

#include "surface/motion_predictor.h"

#include <core/result.h>
#include <tracking/gradient_ncc.h>
#include <tracking/log_polar.h>
#include <tracking/template_alignment.h>
#include <tracking/tool_tip_tracker.h>  // TrackStatus, LossReason

#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

namespace palpation::surface {

using tracking::LossReason;
using tracking::TrackStatus;

enum class PredictorKind { bmflc, constant_velocity, none };
const char* to_string(PredictorKind p);

struct SurfaceTrackerOptions {
  int template_size_px = 50;   // thesis 3.3: 50x50
  int window_px = 150;         // search window side around the predicted centre (thesis: 150)
  int max_window_px = 500;     // a low score widens the window (x widen_factor) up to this (thesis: 500)
  double widen_factor = 2.0;
  double min_score = 0.6;      // gradient NCC needed for ok
  double reacquire_min_score = 0.75;  // stricter while lost (the wide window holds more look-alikes)
  // Aligned intensity ZNCC needed when the refinement runs (it then decides ok / lost).
  double min_aligned_score = 0.8;
  double min_mean_gradient = 3.0;     // texture energy of the template area (grey levels / px)
  double saturation_level = 250.0;    // grey level counted as specular
  double max_saturated_fraction = 0.2;
  // Refinement of the NCC match by the tracking library's inverse-compositional alignment
  // (it also gives the template update's scale and rotation each frame). Affine by default:
  // the lung stretches anisotropically (a similarity cannot follow that, and its centre is
  // then biased by a few tenths of a pixel).
  bool refine_alignment = true;
  tracking::TemplateAlignmentOptions alignment = [] {
    tracking::TemplateAlignmentOptions o;
    o.template_size = 50;
    o.affine = true;
    o.min_mask = 0.05;  // with the Gaussian weights below: out to ~2.4 sigma
    o.max_shift_px = 3.0;
    o.max_rotation_change_deg = 6.0;
    o.min_zncc = 0.5;
    return o;
  }();
  // Gaussian weights (sigma, px) on the aligned pixels, centred on the landmark: the surface
  // deforms non-affinely across a 50x50 template near a stiffness change (the stiff patch's
  // edge), and the centre's own motion is what is tracked. 0: uniform weights.
  double alignment_weight_sigma_px = 8.0;
  // Without the refinement: Fourier-Mellin scale/rotation update every this many frames
  // (one pass from the last estimate; staggered over the templates).
  int log_polar_every_frames = 5;
  double min_scale = 0.6, max_scale = 1.6;  // plausible scale relative to the reference
  PredictorKind predictor = PredictorKind::bmflc;  // which one places the window (both always run)
  BmflcOptions bmflc;
  ConstantVelocityOptions constant_velocity;
  int threads = 2;             // 1: serial; more: cv::parallel_for_ over the templates
  // Two clicks closer than this are the same template (refused).
  double min_separation_px = 2.0;
  tracking::GradientOptions gradient;
  tracking::NccOptions ncc;
};

// One template in one frame.
struct TemplateSample {
  TrackStatus status = TrackStatus::lost;
  LossReason reason = LossReason::none;
  cv::Point2d position_px{0, 0};     // NaN when lost
  cv::Point2d predicted_px{0, 0};    // window centre from the active predictor (before matching)
  cv::Point2d predicted_bmflc_px{0, 0};  // both predictors' forecasts for this frame (NaN: none yet)
  cv::Point2d predicted_cv_px{0, 0};
  double score = 0.0;                // NCC at the match (aligned ZNCC when refined); NaN if not matched
  double scale = 1.0, rotation_deg = 0.0;  // template update relative to the reference (counter-clockwise)
  cv::Rect window;                   // last search window used
  bool widened = false;              // the window was widened this frame
  bool has_position() const { return status != TrackStatus::lost; }
};

class SurfaceTracker {
 public:
  // Refuses bad options (a BMFLC frequency above Nyquist, a window smaller than the template).
  static Result<SurfaceTracker> create(const SurfaceTrackerOptions& options);
  SurfaceTracker(SurfaceTracker&&) noexcept;
  SurfaceTracker& operator=(SurfaceTracker&&) noexcept;
  ~SurfaceTracker();

  const SurfaceTrackerOptions& options() const;
  // Templates at the clicks (template i = click i) on the first frame (CV_8UC1). Refuses a
  // template reaching out of the image, two clicks on the same spot and a textureless or
  // specular template, naming the click. Returns frame 0's samples (the clicks themselves).
  // Whether a template at `click` can be tracked in `grey` (border, texture, highlight); the
  // one-line reason when not. initialize() refuses what this refuses.
  Status check_template(const cv::Mat& grey, cv::Point2d click) const;
  Result<std::vector<TemplateSample>> initialize(const cv::Mat& grey, const std::vector<cv::Point2d>& clicks);
  // The next frame (CV_8UC1, same size); one sample per template.
  std::vector<TemplateSample> track(const cv::Mat& grey);
  int template_count() const;
  long long frame() const;  // frames seen, including the first

 private:
  struct Impl;
  explicit SurfaceTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::surface
