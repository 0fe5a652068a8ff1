#pragma once
// 3-D tool-tip tracker of thesis Algorithm 1 (section 2.3.1.3) on rectified grey stereo pairs:
//   initialise from one click (reference template pair, right match along the epipolar row);
//   per pair: predicted windows -> Fourier-Mellin scale/rotation of each current template ->
//   apparent disparity by phase correlation of the left/right templates -> reference
//   warped by (s, theta) -> gradient NCC in each window -> quadratic subpixel peaks ->
//   [beyond the thesis: homography alignment of each masked reference, from the Kalman
//   prediction and the last accepted shape; docs/tracking.md says why] ->
//   Kalman fusion of apparent and observed disparity -> 3-D point through Q.
// Loss (low NCC, implausible jump, stereo inconsistency, template leaving the image, no
// texture, specular) is a status with no numbers; the next pairs try to reacquire in a
// widened window. All buffers are allocated at initialisation: track() allocates nothing
// of its own in the steady state.

#include "tracking/disparity_kalman.h"
#include "tracking/foreground_mask.h"
#include "tracking/gradient_ncc.h"
#include "tracking/log_polar.h"
#include "tracking/phase_correlation.h"
#include "tracking/template_alignment.h"
#include "tracking/triangulation.h"
#include "tracking/ncc_matcher.h"

#include <core/clock.h>
#include <core/result.h>

#include <opencv2/core.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace palpation::tracking {

enum class TrackStatus { ok, lost, reacquired };
enum class LossReason {
  none,
  low_score,            // NCC below the threshold in the left or right window
  implausible_jump,     // match too far from the Kalman prediction
  stereo_inconsistent,  // rows of left and right matches differ, or apparent vs observed disparity
  left_image,           // the template (or its search window) leaves the image
  low_texture,          // too little gradient energy in the window (textureless)
  specular,             // too many saturated pixels in the template
  bad_transform,        // scale or rotation out of the plausible range
  bad_depth,            // non-positive disparity
  unconfirmed,          // a reacquisition candidate, tracked but not yet confirmed (reacquire_confirm_frames)
};
const char* to_string(TrackStatus s);
const char* to_string(LossReason r);

// How the right view's reference was matched at initialisation (issue 10): between real
// viewpoints the gradient-magnitude template can decorrelate where the intensities still
// match, and an oblique surface needs the affine warp.
enum class InitialMatchMethod { gradient_ncc, intensity_zncc, affine_alignment };
const char* to_string(InitialMatchMethod m);

struct InitialMatch {
  InitialMatchMethod method = InitialMatchMethod::gradient_ncc;
  int template_size = 0;        // px: smaller than the option's when the click is near a border
  double gradient_score = 0.0;  // the scores: NaN when not tried (set by initialize())
  double intensity_score = 0.0;
  double aligned_score = 0.0;
  double left_right_error_px = 0.0;  // back-match of the right reference into the left row (NaN: not checked)
  // The coarse right position was moved this far along the row before the match held (0: not
  // moved): every coarse position sat a period of a repeating texture off (ToolTipTrackerOptions::
  // initial_period_shift).
  double period_shift_px = 0.0;
};

struct ToolTipTrackerOptions {
  int template_size = 64;                 // square template side, px (64: DFT-optimal, about the jaw's size at 50 mm)
  // Near a border the template shrinks in steps of 8 px down to this (clicks closer to the
  // border than half of it plus one pixel are refused): 32 px still matched Cones at 0.16 px
  // median (docs/tracking.md).
  int min_template_size = 32;
  int search_margin_px = 10;              // window = template + this on each side, around the prediction (> max_jump_px: a match further away is refused anyway)
  int reacquire_margin_px = 60;           // widened window around the last good position while lost
  double min_disparity_px = 1.0;          // plausible disparity range for the initial right match
  double max_disparity_px = 250.0;
  int row_tolerance_px = 2;               // rows searched above/below the epipolar row at initialisation
  double min_score = 0.7;                 // NCC needed in both windows to report ok
  double reacquire_min_score = 0.85;      // stricter, since the widened window holds more distractors
  double reacquire_growth_px_per_s = 150.0;  // the reacquisition margin grows this much per second lost
  // With the refinement: NCC proposes a candidate at this score, and the aligned ZNCC must
  // reach reacquire_min_aligned_score (stricter than min_aligned_score, for the same reason).
  double reacquire_candidate_score = 0.6;
  double reacquire_min_aligned_score = 0.93;
  // While lost, search with a bank of (s, theta) hypotheses around the last estimate (the tool
  // keeps turning and changing depth behind an occluder or out of view), a few per frame at
  // half resolution; the best candidate is verified at full resolution by the alignment from
  // that hypothesis in both views (reacquire_hypothesis_min_aligned_score), rows and
  // disparity. false: the last (s, theta) only (the behaviour before issue 10).
  bool reacquire_hypotheses = true;
  // Rotations within +/- (span + rate * time lost) of the last one (capped at max_rotation_deg):
  // on the rig the tool turns up to ~50 deg while hidden for 1.5-2 s.
  double reacquire_rotation_span_deg = 16.0;
  double reacquire_rotation_rate_deg_per_s = 30.0;
  double reacquire_rotation_step_deg = 8.0;
  // Scales last * step^k, |k| <= reacquire_scale_steps (0.75-1.33 of the last). 10 % steps:
  // Fourier-Mellin at the candidate (below) reaches the pose from 5 % off, and the cycle is half
  // as long as with 5 % steps (bench_reacquire: 1.05 x 6 before session 16).
  double reacquire_scale_step = 1.1;
  int reacquire_scale_steps = 3;
  // Re-estimate (s, theta) by Fourier-Mellin at the best hypothesis's place (kept when within
  // 10 % and 10 deg of it).
  bool reacquire_log_polar = true;
  double reacquire_log_polar_max_log_scale_change = 0.1;   // ... kept when |ln(s / s_hypothesis)| is below this
  double reacquire_log_polar_max_rotation_change_deg = 10.0;  // ... and the rotation changes less than this
  // An estimate further from the hypothesis than that (but within the scale and rotation
  // limits) is verified as a second start when the hypothesis's own fails: from a hypothesis
  // two or three bank steps off, Fourier-Mellin often gives the true pose (bench_reacquire
  // --trace), which the limits above would throw away.
  bool reacquire_log_polar_second_start = true;
  // Every searching frame, Fourier-Mellin at this many of the best half-resolution places of
  // the bank's hypotheses (whatever their score), each estimate then tried as one more
  // hypothesis: a direct (s, theta) estimate that does not wait for the bank's cycle to come
  // round to the pose (bench_reacquire, docs/tracking.md "Session 16"). 0: the bank only.
  int reacquire_log_polar_places = 1;
  // A reacquired candidate is tracked this many further frames, reported lost (unconfirmed),
  // before the first is reported reacquired: a look-alike elsewhere on the instrument seen
  // while the tracked point is still covered does not survive them.
  int reacquire_confirm_frames = 2;
  int reacquire_hypotheses_per_frame = 6;
  // How many of a frame's hypotheses are verified at full resolution, best half-resolution NCC
  // first (distinct places only), until one passes: with one, a look-alike that outscores the
  // true pose at half resolution costs the frame (bench_reacquire: 2 against 1, docs/tracking.md).
  int reacquire_verify_candidates = 2;
  double reacquire_max_disparity_change = 0.2; // |d - d_last| <= this * d_last + 3 px
  // The candidate's neighbourhood (+/- this, full resolution) is searched for its best NCC
  // peaks, and each is verified: both views aligned, the right from the row's gradient NCC
  // peaks (up to reacquire_right_peaks, within reacquire_right_peak_margin of the best; the
  // serrations repeat along the row). On a serrated jaw a place some periods off can align as
  // well as the true one: the jaw-end check below decides where it applies; otherwise only the
  // NCC-best peak is accepted, and not when another verified place is within
  // reacquire_ambiguity_margin of its NCC.
  int reacquire_verify_margin_px = 12;
  int reacquire_verify_peaks = 3;
  int reacquire_right_peaks = 3;
  double reacquire_right_peak_margin = 0.05;
  // Gate on a candidate's aligned ZNCC in both views while lost (on the rig the true pose
  // aligns at 0.996-0.998; look-alikes elsewhere on the instrument reached 0.92-0.97).
  double reacquire_hypothesis_min_aligned_score = 0.98;
  // Another verified place whose NCC comes within this of the best peak's: ambiguous.
  double reacquire_ambiguity_margin = 0.03;
  // Jaw-end check: the serrations repeat along the jaw, so a place a serration or two along it
  // aligns nearly as well as the true one (0.98+ on the rig); the jaw's end does not repeat.
  // Where the instrument mask ends inside the reference (2n px, instrument_end.h), a window of
  // +/- jaw_end_radius_px of the warped reference's gradient around that end is searched
  // +/- jaw_end_search_px around where a candidate's pose puts it, in both views. A verified
  // candidate whose end is found further than the tolerance away is refused; one whose end
  // agrees in both views is accepted, the best aligned such, even when it is not the
  // NCC-best peak. The frames that confirm a reacquisition are checked the same way and must
  // align at reacquire_hypothesis_min_aligned_score. Where no end lies inside the
  // reference, the NCC-best rule above decides.
  bool reacquire_jaw_end_check = true;
  double reacquire_jaw_end_tolerance_px = 3.0;  // the true place: 0.2-2.1 px (pose error); a serration: 4-9 px
  int jaw_end_radius_px = 12;
  int jaw_end_search_px = 10;
  // The tracking step checks the end the same way on a frame whose match moved at least this
  // far from the last one (0: never): a tool withdrawn along its axis faster than the jump
  // limit slides the match a serration or more along the jaw per frame, where it aligns at
  // 0.98-0.999 (the rig's exit, seed 2 at 3.0 s: 8, 31 and 70 px behind the tip on three
  // frames). Slower frames skip it (the cost, docs/tracking.md). Disagreeing: lost, implausible_jump.
  double jaw_end_check_min_step_px = 3.0;
  // A candidate adopted within this time of the previous adoption (typically one whose
  // confirming frames failed) starts the Kalman filter moving at the velocity between the two:
  // a tool found while it moves fast (re-entering the view, 8-10 px per frame) is otherwise
  // lost by the tracking step's jump limit on the next frame, and found again, frame after
  // frame. 0: off.
  double reacquire_velocity_window_s = 0.1;
  double max_jump_px = 6.0;               // |match - prediction| beyond this is implausible
  // On the frames confirming a reacquisition the Kalman filter has just been restarted at rest,
  // and a tool found while it moves is 6-8 px from that prediction on the next frame
  // (bench_reacquire --trace). Where the reference holds the jaw's end those frames must pass
  // the jaw-end check (which tells a serration off from the true place) and may be this far
  // from the prediction; elsewhere max_jump_px applies.
  double confirm_max_jump_px = 10.0;
  // |observed disparity - predicted| beyond this is implausible: one view slipping by a period
  // of a serrated jaw (the other staying) changes the disparity by that period (~6-8 px) at
  // once, while real depth motion changes it by well under a pixel per frame.
  double max_disparity_jump_px = 2.0;
  double max_row_difference_px = 1.0;     // |y_left - y_right| on rectified images
  double max_disparity_disagreement_px = 1.5;  // |apparent - observed| beyond this: apparent not fused
  double min_mean_gradient = 3.0;         // texture energy (mean smoothed |grad|, grey levels/px) of the template area
  double saturation_level = 250.0;        // grey level counted as specular
  double max_saturated_fraction = 0.25;   // more saturated pixels than this in the template: specular
  double min_scale = 0.5, max_scale = 2.0;       // plausible apparent scale relative to the reference
  double max_rotation_deg = 90.0;                // Fourier-Mellin's range
  int log_polar_passes_per_frame = 1;     // registration passes from the predicted estimate
  // Start the registration from the constant-rate extrapolation of the last two estimates
  // (ln s and theta), so one pass per frame does not lag behind a steady rotation.
  bool extrapolate_transform = true;
  // Mask the background out of the templates (stereo consistency at initialisation).
  bool foreground_mask = true;
  // NCC over the mask only (mean and variance of template and window under the mask).
  bool masked_ncc = true;
  // With a colour left image at initialisation: the instrument's pixels by chroma (grey
  // steel against red tissue), preferred to the stereo masks when trusted.
  bool colour_mask = true;
  ToolColourMaskOptions colour;
  ForegroundMaskOptions mask;
  // Refine each side's match and (s, theta) by aligning its masked reference to the view
  // (template_alignment.h, warp model in `alignment`), from the Kalman prediction and the
  // last accepted shape, else from the NCC match; kept only when both sides converge.
  bool refine_alignment = true;
  // Refine the right reference's position at initialisation by aligning the left reference
  // to the right image (it fixes every later disparity).
  bool refine_stereo_reference = true;
  // ZNCC of the aligned intensities (under the mask) needed in both views for an ok frame
  // when the refinement is used; it then also stands for the NCC score.
  double min_aligned_score = 0.85;
  // Per frame: a homography (affine + perspective), since the jaw is a plane seen in
  // perspective, foreshortened differently in each pose (a similarity fit is pulled up to
  // ~3 px along the jaw there, an affine one's Jacobian sits at the mask's centroid).
  TemplateAlignmentOptions alignment = [] {
    TemplateAlignmentOptions o;
    o.affine = true;
    o.perspective = true;
    // Only pixels well inside the instrument: the soft mask's grown, blurred border band mixes
    // in tissue that does not move with the tool (on the rig it biased scale by 1-3 %).
    o.min_mask = 0.98;
    return o;
  }();
  // At initialisation, left reference -> right image: affine, since a tilted jaw's disparity
  // varies across the template (the similarity would return its gradient-weighted mean).
  // Robust: without a colour mask the template can hold a background at another depth.
  TemplateAlignmentOptions stereo_alignment = [] {
    TemplateAlignmentOptions o;
    o.affine = true;
    o.robust = true;
    return o;
  }();
  // With the refinement, the apparent disparity (phase correlation of the whole masked
  // templates) carries that same mean-over-the-jaw bias (about -0.5 px on the rig's tilted
  // jaw): fused with this noise instead of the observed disparity's.
  double refined_apparent_disparity_sigma_px = 0.5;
  // Initial right match when the gradient NCC stays below min_score: intensity ZNCC of the
  // (masked) grey template in the same window, then the robust affine alignment of the left
  // reference; each must reach its score, and a fallback's match must come back to the click
  // (right reference searched in the left row) within max_left_right_error_px.
  double initial_min_intensity_score = 0.8;
  double initial_min_aligned_score = 0.8;
  double max_left_right_error_px = 1.0;
  // On a repeating texture (the rig's serrated jaw: ~8 px) SGBM and the grey patches can all put
  // the coarse match a period off; every fine method then finds the look-alike there, and its
  // right reference matches back that period away from the click. With this on, the coarse
  // position moved back by that offset is tried once, under the same checks (the back-match
  // there must come back to the click).
  bool initial_period_shift = true;
  InitialDisparityOptions initial;
  GradientOptions gradient;
  NccOptions ncc;
  LogPolarOptions log_polar;
  PhaseCorrelationOptions disparity_correlation;
  DisparityKalmanOptions kalman;
};

struct TrackSample {
  TrackStatus status = TrackStatus::lost;
  LossReason reason = LossReason::none;
  // All NaN when status == lost.
  cv::Point2d left_px, right_px;          // subpixel NCC matches (template centres), rectified px
  double disparity_px = 0.0;              // Kalman-fused
  double disparity_apparent_px = 0.0;     // phase correlation of the templates
  double disparity_observed_px = 0.0;     // x_left - x_right of the matches
  cv::Point3d position;                   // through Q, calibration length unit, rectified left frame
  double scale = 0.0;                     // apparent size relative to the reference (mean of left and right)
  // In image coordinates (x right, y down), relative to the reference: positive turns +x
  // towards +y, i.e. clockwise on screen (the simulated rig's convention; the inverse of
  // cv::getRotationMatrix2D's angle).
  double rotation_deg = 0.0;
  double score = 0.0;                     // min of the left and right NCC peaks (NaN when never matched)
  bool has_values() const { return status != TrackStatus::lost; }
};

// Per-step wall time of the last track() call, for the benchmark's breakdown.
struct TrackTimings {
  enum Step { windows, log_polar, apparent_disparity, warp, gradient, ncc, alignment, kalman_3d, count };
  std::array<double, count> ms{};
  static const char* name(int step);
};

class ToolTipTracker {
 public:
  explicit ToolTipTracker(const ToolTipTrackerOptions& options = {});

  const ToolTipTrackerOptions& options() const { return options_; }
  // Initialisation (Algorithm 1, step 1): `click` in rectified left pixels. An error when the
  // template does not fit in the image, has no texture, or has no right match. `left_bgr`
  // (optional, CV_8UC3, the rectified colour left image) lets the tool be masked by colour.
  Result<TrackSample> initialize(const cv::Mat& left_grey, const cv::Mat& right_grey, cv::Point2d click,
                                 const RectifiedGeometry& geometry, const cv::Mat& left_bgr = cv::Mat());
  // Which foreground mask the templates carry (for reports): "colour", "stereo" or "none".
  const char* mask_source() const { return mask_source_; }
  // How the last successful initialize() matched the right view, with what template size.
  const InitialMatch& initial_match() const { return initial_match_; }
  bool initialised() const { return initialised_; }
  // One stereo pair dt_s after the previous one (Algorithm 1, step 2).
  TrackSample track(const cv::Mat& left_grey, const cv::Mat& right_grey, double dt_s);
  // Per-step timings of track() are measured only with a clock set (the benchmark's).
  void set_profiling_clock(const Clock* clock) { profiling_clock_ = clock; }
  const TrackTimings& timings() const { return timings_; }
  bool is_lost() const { return lost_; }
  // What the last track() call tried while lost (diagnostics: bench_reacquire --trace): each
  // hypothesis (left view, the internal counter-clockwise rotation) with the template-centre
  // pixel of its best half-resolution match and that score, and the verdict on each of those
  // verified at full resolution (LossReason::none: adopted). Empty after a frame not searched.
  struct ReacquisitionProbe {
    struct Tried {
      ScaleRotation pose;
      cv::Point2d left_px;
      double half_score = 0.0;
    };
    std::vector<Tried> tried;
    std::vector<std::pair<std::size_t, LossReason>> verified;  // index into tried, verdict
    // Every full-resolution peak looked at by those verifications, in order: its left NCC, the
    // right NCC, the aligned ZNCC (NaN where it did not get that far) and where it stopped.
    struct Peak {
      cv::Point2d left_px, right_px;  // right: the row match (NaN before it)
      double left_ncc = 0.0, right_ncc = std::nan(""), aligned = std::nan("");
      const char* stopped = "";
      struct Alignment {
        AlignmentStatus left_status;
        double left_zncc;
        AlignmentStatus right_status;
        double right_zncc;
        cv::Point2d right_centre;  // where the right alignment ended
      };
      std::vector<Alignment> alignments;  // every alignment of both views tried from this peak
      // Jaw-end check of a verified place, per view (left, right): the end window's best
      // offset from where the candidate puts it, and its NCC (NaN: not applicable).
      double end_score[2] = {std::nan(""), std::nan("")};
      cv::Point2d end_offset[2];
    };
    std::vector<Peak> peaks;
    // Per verification: the hypothesis, Fourier-Mellin's estimate at the candidate, the pose
    // kept after it (the estimate when near enough) and after the rotation climb.
    struct Poses {
      ScaleRotation hypothesis, log_polar, kept, climbed;
    };
    std::vector<Poses> poses;
  };
  const ReacquisitionProbe& last_reacquisition() const { return probe_; }

 private:
  struct Side {
    cv::Mat reference_grey;      // CV_32F, 2n x 2n, centred on the tracked point at initialisation
    cv::Mat reference_gradient;  // CV_32F, 2n x 2n, Ori of eq. 2.12
    LogPolarRegistration log_polar;
    TemplateAligner aligner;   // masked reference, for the refinement
    cv::Matx22d shape = cv::Matx22d::eye();            // last accepted warp's linear part
    cv::Matx22d candidate_shape = cv::Matx22d::eye();  // this frame's, until the frame is accepted
    cv::Vec2d perspective{0.0, 0.0}, candidate_perspective{0.0, 0.0};  // the homography's, likewise
    bool has_shape = false;
    ScaleRotation transform;     // last estimate relative to the reference
    ScaleRotation previous;      // the one before (for the extrapolated prior)
    cv::Mat mask_patch;          // CV_32F soft foreground mask of the reference patch (2n x 2n)
    // The instrument's end inside mask_patch (instrument_end_in_mask), none without one; set
    // with the stereo references.
    bool has_reference_end = false;
    cv::Point2d reference_end;
    cv::Mat template_gradient;   // warped reference gradient, n x n, background set to the foreground mean
    cv::Mat template_mask;       // warped mask, n x n
    cv::Mat window_gradient;     // search window gradient
    cv::Mat surface;             // NCC surface
  };
  // Sizes every template-sized buffer for an n px template (construction, and initialize()
  // near a border).
  void configure(int template_size);
  // Right-view match of the click for the current template size (the fallback chain above);
  // the right centre, or an error naming the click and the scores. must_match_back: the
  // gradient NCC's match must come back to the click too (as the fallbacks' always do).
  Result<cv::Point2d> match_right(const cv::Mat& left, const cv::Mat& right, cv::Point2d click, cv::Point2d coarse,
                                  const std::string& where, bool must_match_back = false);
  // initialize()'s steps. Coarse right positions of the click for an n px template (SGBM,
  // then grey patches reaching less far left), after the texture and highlight checks.
  static constexpr int kMaxCoarseMatches = 4;
  struct CoarseMatches {
    InitialDisparity sgbm;
    std::vector<cv::Point2d> positions;  // at least one, at most kMaxCoarseMatches
  };
  Result<CoarseMatches> coarse_right_matches(const cv::Mat& left, const cv::Mat& right, cv::Point2d click, int n,
                                             const std::string& where);
  // The reference's foreground mask: the instrument's colour when trusted, else SGBM's or the
  // stereo-consistency mask (needs both references cut); mask_source_ says which.
  void choose_foreground_mask(const cv::Mat& left_bgr, cv::Size image_size, cv::Point2d click,
                              const InitialDisparity& sgbm);
  // Zeroes the mask where the patch around `centre` leaves the image; updates mask_is_full_.
  void clip_mask_to_image(cv::Point2d centre, cv::Size image_size);
  // The right centre: the first coarse position whose fine match holds, within the disparity
  // range, refined by the stereo alignment.
  Result<cv::Point2d> fine_right_match(const cv::Mat& left, const cv::Mat& right, cv::Point2d click,
                                       const std::vector<cv::Point2d>& coarse, const std::string& where);
  // match_right()'s first right match that came back to the left row well (intensity ZNCC >=
  // initial_min_intensity_score) but too far from the click: where, and the back-match's offset
  // along the row (NaN: none). Reset by fine_right_match().
  struct BackMatchMiss {
    cv::Point2d right_px{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
    double offset_px = std::numeric_limits<double>::quiet_NaN();
  } back_miss_;
  // Cuts the right reference at its final centre and sets both sides' registrations and templates.
  void set_stereo_references(const cv::Mat& right, cv::Point2d right_centre);
  // Cuts `centre`'s references on one side.
  void set_reference(Side& side, const cv::Mat& grey, cv::Point2d centre);
  // The updated template of one side for (s, theta): eq. 2.9-2.10 on the gradient and mask.
  void update_template(Side& side, const ScaleRotation& transform);
  // Gradient NCC of side's warped template in `window`; template-centre position in image px.
  // (side.window_gradient must hold the gradient of `window`.)
  NccMatch match_in(Side& side, const cv::Rect& window, cv::Point2d& centre);
  // Window of size template + 2 margin around `centre`, clipped to the image; empty if the
  // template itself does not fit (require_template) or the clipped window is too small.
  cv::Rect window_around(cv::Point2d centre, int margin_x, int margin_y, cv::Size image, bool require_template) const;
  cv::Rect template_rect(cv::Point2d centre) const;
  LossReason appearance_check(const cv::Mat& grey, const cv::Rect& templ, const cv::Mat& window_gradient,
                              const cv::Rect& window) const;
  TrackSample lose(LossReason reason);
  // Refines both sides' matches and transforms in place; the lower of the two aligned ZNCCs,
  // NaN (nothing changed) unless both converge.
  double refine(const cv::Mat& left, const cv::Mat& right, cv::Point2d& cl, cv::Point2d& cr, ScaleRotation& sl,
              ScaleRotation& sr);
  // Both sides keep this frame's alignment shapes (the start of the next alignment).
  void accept_candidate_shapes();
  TrackSample reacquire(const cv::Mat& left, const cv::Mat& right);
  TrackSample reacquire_by_hypotheses(const cv::Mat& left, const cv::Mat& right);
  // reacquire_by_hypotheses()'s steps. A verified place: both views aligned from the
  // hypothesis, stereo-consistent.
  struct ReacquisitionCandidate {
    double z = -2.0, ncc = 0.0, left_ncc = 0.0;  // aligned score, min of the two NCCs, left NCC
    int peak = 0;                                // rank of its left NCC peak (0: the best)
    cv::Point2d cl, cr;
    ScaleRotation sl, sr;
    cv::Matx22d shape_l, shape_r;
    cv::Vec2d persp_l, persp_r;
    int end = 0;  // jaw-end check: 1 agrees in both views, -1 disagrees, 0 not applicable
  };
  struct JawEnd {
    bool applicable = false;
    double score = std::nan("");
    cv::Point2d offset;
  };
  // The reference's warp about its centre: x = c + linear u / (1 + perspective . u), u the
  // offset from the reference's centre (the alignment's model; a similarity has no perspective).
  struct ReferenceWarp {
    cv::Matx22d linear = cv::Matx22d::eye();
    cv::Vec2d perspective{0.0, 0.0};
  };
  static ReferenceWarp warp_of(const ScaleRotation& t);
  // Scale within min_scale..max_scale and |rotation| within max_rotation_deg.
  bool pose_in_range(const ScaleRotation& t) const;
  // Where the end of the jaw inside side's reference, warped by w, is found in `grey`'s
  // gradient around where the reference centred on c puts it.
  JawEnd jaw_end_check(Side& side, const cv::Mat& grey, cv::Point2d c, const ReferenceWarp& w);
  // Both views' checks: 1 both ends where the warps put them, -1 either further than the
  // tolerance, 0 not applicable (no end inside a reference, or its window off the image).
  int jaw_end_agreement(const cv::Mat& left, const cv::Mat& right, cv::Point2d cl, cv::Point2d cr,
                        const ReferenceWarp& wl, const ReferenceWarp& wr, ReacquisitionProbe::Peak* probe);
  cv::Mat end_gradient_, end_window_, end_surface_;
  // The bank of (s, theta) hypotheses around the last estimate, nearest rotation first.
  void build_hypothesis_bank();
  // The best of this frame's hypotheses at half resolution (in half_window_): its score, peak
  // and hypothesis.
  struct HalfResolutionCandidate {
    double score = -2.0;
    cv::Point at;      // top-left of the match in the half-resolution window
    ScaleRotation hypothesis;
    std::size_t tried_index = 0;  // its place among the frame's hypotheses (tried_)
  };
  // This frame's hypotheses at half resolution, the best first, one per place (count <= max);
  // wl: the window's rectangle in `left`.
  std::vector<HalfResolutionCandidate> best_half_resolution_hypotheses(const cv::Mat& left, const cv::Rect& wl,
                                                                       std::size_t active, int max);
  // One hypothesis's half-resolution peak appended to the frame's list.
  static void push_candidate(std::vector<HalfResolutionCandidate>& all, const NccMatch& peak, const ScaleRotation& h);
  // Fourier-Mellin's (s, theta) at the best places of the bank's hypotheses, each tried as one
  // more hypothesis on the same window (reacquire_log_polar_places).
  void add_log_polar_hypotheses(const cv::Mat& left, const cv::Rect& wl, std::vector<HalfResolutionCandidate>& all);
  TrackSample verify_hypothesis(const cv::Mat& left, const cv::Mat& right, const cv::Rect& wl,
                                const HalfResolutionCandidate& c, LossReason& reason);
  // Fourier-Mellin's (s, theta) at `centre` from `best`, when it stays near it.
  // Returns the estimate when it is within the scale and rotation limits but was
  // not kept (too far from the hypothesis), else nullopt.
  std::optional<ScaleRotation> refine_hypothesis_by_log_polar(const cv::Mat& left, cv::Point2d centre,
                                                              ScaleRotation& best);
  // verify_hypothesis()'s full-resolution steps from one start pose.
  TrackSample verify_from_pose(const cv::Mat& left, const cv::Mat& right, cv::Point2d coarse, ScaleRotation best,
                               LossReason& reason);
  // Hill-climbs the rotation on the full-resolution NCC in left_.window_gradient.
  void climb_rotation(ScaleRotation& best);
  // The best peak left in `suppressed` (a copy of `surface`, an NCC surface over `window`),
  // which is then suppressed around it: its score, its top-left in the surface and its
  // template centre in image px, subpixel on `surface`.
  struct SurfacePeak {
    double score = -2.0;
    cv::Point at;
    cv::Point2d centre;
  };
  SurfacePeak take_peak(cv::Mat& suppressed, const cv::Mat& surface, const cv::Rect& window) const;
  // The NCC peaks of left_.surface (window `fl`) that align in both views and are
  // stereo-consistent; `reason` says why the last rejected one was.
  std::vector<ReacquisitionCandidate> verified_peaks(const cv::Mat& left, const cv::Mat& right, const cv::Rect& fl,
                                                     const ScaleRotation& best, LossReason& reason);
  // The NCC-best peak if it was verified and no other verified place comes close; else null
  // (reason set when ambiguous).
  const ReacquisitionCandidate* unambiguous_candidate(const std::vector<ReacquisitionCandidate>& candidates,
                                                      LossReason& reason) const;
  // Restarts tracking at the candidate (appearance check, references' shapes, Kalman).
  TrackSample adopt_candidate(const cv::Mat& left, const cv::Mat& right, const ReacquisitionCandidate& kept);
  // A lost sample for a frame tracked on probation (the tracker itself is not lost).
  TrackSample on_probation();
  // Half-resolution gradient template of `side` for hypothesis `t` (background mean-filled).
  void half_template(Side& side, const ScaleRotation& t, cv::Mat& out);
  TrackSample finish(TrackStatus status, cv::Point2d left, cv::Point2d right, double d_apparent, double d_fused,
                     double score);

  ToolTipTrackerOptions options_;
  int requested_template_size_ = 64;     // options' template size (initialize() may use a smaller one)
  InitialMatch initial_match_;
  RectifiedGeometry geometry_;
  GradientMagnitude gradient_;
  PhaseCorrelator disparity_correlator_;
  DisparityKalman kalman_;
  Side left_, right_;
  cv::Mat init_gradient_, init_grey_, init_surface_;
  bool initialised_ = false;
  bool lost_ = false;
  bool mask_is_full_ = true;             // foreground mask all ones: plain NCC
  const char* mask_source_ = "none";
  cv::Point2d last_left_, last_right_;   // last good positions (reacquisition centre)
  std::vector<ScaleRotation> bank_;      // reacquisition hypotheses (left view), made at the loss
  size_t bank_next_ = 0;
  // Both sides' accepted shapes and transforms when the bank was made (the pre-loss ones).
  struct LostShapes {
    bool valid = false;
    cv::Matx22d linear[2];
    cv::Vec2d perspective[2];
    ScaleRotation transform[2];
  } lost_shapes_;
  int unconfirmed_frames_ = 0;           // > 0: tracking a reacquisition candidate on probation
  cv::Mat search_gradient_, half_window_, half_template_;
  NccMatcher half_matcher_;  // half_window_'s transform, for this frame's hypotheses
  double since_good_s_ = 0.0;
  // The last adopted reacquisition candidate (x_l, y, d) and the time since.
  cv::Point3d last_adopted_;
  double since_adopted_s_ = HUGE_VAL;
  ReacquisitionProbe probe_;
  ScaleRotation last_log_polar_;
  AlignmentResult last_alignment_[2];
  std::vector<HalfResolutionCandidate> tried_;  // this frame's hypotheses (for probe_)
  TrackTimings timings_;
  const Clock* profiling_clock_ = nullptr;
  double step_start_s_ = 0.0;
  void step_done(TrackTimings::Step step);
};

}  // namespace palpation::tracking
