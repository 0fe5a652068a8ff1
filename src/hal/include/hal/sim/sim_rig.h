#pragma once
// The simulated da Vinci rig: a seeded, deterministic scene rendered through the stereo
// model at any time t, with the force an FBG-sensorized tool would measure and the ground
// truth of everything. Pure function of (options, t): rendering frame k twice gives the
// same pixels, whatever was rendered in between.
//
// Scenarios (thesis ch. 2-3):
//  - Phantom: a textured silicone plane (tilted; its normal is NOT the camera axis) with
//    stiffer inclusions of a configurable shape; a tool with a metallic jaw performs scripted
//    palpation presses along the plane normal at sampled points up to the target force
//    (+/- operator error); indentation follows Hunt-Crossley F = K x^n + lambda x^n xdot
//    with K from the local stiffness map.
//  - Lung: a surface with landmark texture moving and stretching quasi-periodically
//    (respiratory 0.17-0.35 Hz and cardiac ~1.6 Hz components); a stiffer patch stretches less.
//  - Stage: a textured target on a linear stage moving in depth in a 16 mm triangular
//    wave (thesis fig. 2.16-2.18).

#include <core/result.h>
#include <hal/force_model.h>
#include <hal/sim/stereo_model.h>
#include <hal/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace palpation::hal::sim {

enum class Scenario { Phantom, Lung, Stage };
enum class TumorShape { Oval, Arbitrary, Multi, None };

// How much a press varies from the next one (phantom scenario, issue 9). Steady (the default):
// every press loads in the same time, one lambda ratio, one exponent, one K per tissue.
// Variable: drawn per press, uniformly within the ranges, as a real operator and real tissue
// give them: loading 2-3 s and unloading 0.6-1 s (the indentation speed at the target crossing
// varies 2x), lambda 4-10 % of K, the HC exponent 1.2-1.6, and the depth a point reaches at the
// target force +/-10 % around its tissue's (healthy tissue is not uniform). The peak error is
// operator_error_n either way (+/-1 N; +/-2 N on a bad day).
struct OperatorVariability {
  bool enabled = false;
  double load_s_min = 2.0, load_s_max = 3.0;
  double unload_s_min = 0.6, unload_s_max = 1.0;
  double lambda_ratio_min = 0.04, lambda_ratio_max = 0.10;  // lambda / K, s/mm
  double hc_n_min = 1.2, hc_n_max = 1.6;
  double depth_spread = 0.10;  // elastic depth at the target force: tissue's * U(1 - s, 1 + s)
  static OperatorVariability variable() {
    OperatorVariability v;
    v.enabled = true;
    return v;
  }
};
Result<bool> parse_operator(const std::string& name);  // "steady" -> false | "variable" -> true

Result<Scenario> parse_scenario(const std::string& name);     // "phantom" | "lung" | "stage"
Result<TumorShape> parse_tumor(const std::string& name);      // "oval" | "arbitrary" | "multi" | "none"
const char* to_string(Scenario s);
const char* to_string(TumorShape t);

struct SimRigOptions {
  Scenario scenario = Scenario::Phantom;
  TumorShape tumor = TumorShape::Oval;  // phantom only
  std::uint64_t seed = 1;
  double seconds = 30.0;                // length of the scripted run
  double fps = 30.0;                    // camera frame rate
  double force_rate_hz = 1000.0;        // interrogator sample rate (thesis: 1 kHz)
  double target_force_n = 8.0;          // operator aims for this peak force (thesis 2.6)
  double operator_error_n = 1.0;        // peak force error, uniform +/- this (thesis: +/-1 N)
  int presses = 0;                      // palpation points; 0 = as many as fit in `seconds`
  double image_noise_sigma = 2.0;       // Gaussian pixel noise, grey levels
  double force_noise_n = 0.02;          // force-equivalent wavelength noise
  // Temporal-calibration tests (issue 14 item 5): the interrogator's clock runs this far ahead
  // of the cameras' (s, |.| <= 1): the sample measuring the scene at time t is stamped
  // t + force_time_offset_s (its serial stays t * force_rate_hz). force_samples() selects by
  // the stamped time, so a session written from it really carries the offset. 0 = in step.
  double force_time_offset_s = 0.0;
  double soft_k = 0.25;                 // HC K of healthy tissue, N / mm^n
  double stiff_k = 0.72;                // HC K inside an inclusion, N / mm^n
  double hc_n = 1.5;                    // HC exponent
  double hc_lambda_ratio = 0.05;        // lambda = ratio * K (s/mm)
  // Per-press variability of the operator and the tissue. When enabled, soft_k and stiff_k with
  // hc_n define each tissue's elastic depth at the target force, d = (target / K)^(1 / hc_n);
  // a press draws its own n and depth factor and takes K = target / (factor d)^n.
  OperatorVariability variability;
  double tool_rotation_deg = 30.0;      // max in-plane tool rotation during the run
  bool occlusion = false;               // an occluder crosses the tool for a while (tracking tests)
  double occlusion_start_s = -1.0;      // when it fully covers the tracked point; < 0: at 40 % of `seconds`
  double occlusion_duration_s = 1.5;    // how long it stays over the tracked point (it slides in/out in 0.4 s)
  // Tool exit and re-entry (phantom scenario only; tracking tests, issue 10): from
  // tool_exit_start_s the tool is withdrawn fast (0.3 s) through the image border nearest to
  // it, in the phantom's plane, until the tracked point is 96 px outside both images; it stays
  // out for tool_exit_duration_s, then comes back in (0.5 s) through the same border to a pose
  // turned in-image by tool_exit_rotation_deg and scaled by tool_exit_scale (higher above the
  // tissue, i.e. nearer the camera) relative to the pose it left in, tool_exit_offset_mm from
  // where it left (in the plane, along a line of constant depth, towards the image centre);
  // it holds that pose 0.5 s and blends back into its script over 1 s. Presses whose descent
  // to lift would fall in that episode are skipped (not pressed, absent from presses()).
  bool tool_exit = false;
  double tool_exit_start_s = -1.0;      // start of the withdrawal; < 0: at 40 % of `seconds`
  double tool_exit_duration_s = 1.5;    // time spent fully out of view, between withdrawal and re-entry
  double tool_exit_rotation_deg = 25.0; // in-image rotation of the re-entry pose vs the leaving pose, [-60, 60]
  double tool_exit_scale = 1.1;         // apparent scale of the re-entry pose vs the leaving pose, [1, 1.6]
  double tool_exit_offset_mm = 5.0;     // re-entry point's distance from the leaving point on the phantom, [0, 10]
  double stage_period_s = 4.0;          // stage scenario: period of the 16 mm triangular depth wave
  // Image size of both cameras (same focal length, principal point at the centre: a larger
  // sensor sees more of the scene). Lung scenario only for sizes other than 640x480: the
  // surface benchmark's unclipped 500x500 windows (issue 13) need frames larger than 640x480;
  // the phantom and stage scenes are laid out for 640x480.
  int image_width = 640;
  int image_height = 480;
};

// Ground truth of the tool at time t (camera frame = rectified left camera, mm).
struct ToolTruth {
  cv::Point3d tip_mm;          // tracked point on the jaw
  cv::Point2d left_px;         // projection in the rectified left image
  cv::Point2d right_px;        // projection in the rectified right image
  double disparity_px = 0.0;
  double scale = 1.0;          // apparent size relative to the first frame
  double rotation_deg = 0.0;   // in-image rotation relative to the first frame
  bool visible = true;         // false while occluded, or when the 64 px template area around the point leaves either image
  bool in_contact = false;
  int press_index = -1;        // which scripted press, -1 between presses
  double indentation_mm = 0.0; // along the plane normal, 0 when not in contact
  double force_n = 0.0;        // true contact force magnitude
};

// One scripted press (phantom scenario).
struct PressTruth {
  int index = 0;
  cv::Point3d contact_mm;      // where the tip meets the undeformed surface
  cv::Point2d contact_left_px; // its projection in the left image
  double t_contact_s = 0.0;
  double t_peak_s = 0.0;
  double t_release_s = 0.0;
  double peak_force_n = 0.0;   // actually reached (target +/- operator error)
  double d_max_mm = 0.0;       // indentation at the peak
  double max_indentation_mm = 0.0;  // deepest indentation (reached after the force peak: HC viscosity)
  double hc_k = 0.0;           // local K
  double hc_n = 0.0;
  double hc_lambda = 0.0;
  double load_s = 0.0;         // loading and unloading durations of this press
  double unload_s = 0.0;
  double elastic_depth_at_target_mm = 0.0;  // (target_force_n / K)^(1/n): the elastic depth at the target force
  bool stiff = false;          // inside an inclusion
};

struct LandmarkTruth {         // lung scenario
  int id = 0;
  cv::Point2d left_px;
  cv::Point2d right_px;
  cv::Point3d p_mm;
  bool in_stiff_patch = false;
};

class SimRig {
 public:
  static Result<std::shared_ptr<const SimRig>> create(const SimRigOptions& options);
  virtual ~SimRig() = default;

  virtual const SimRigOptions& options() const = 0;
  virtual const StereoModel& model() const = 0;
  std::int64_t frame_count() const;  // frames in `seconds` at `fps`

  // Renders the rectified left and right BGR images at frame index k (t = k / fps).
  virtual void render(std::int64_t frame, cv::Mat& left_bgr, cv::Mat& right_bgr) const = 0;
  // All interrogator samples with time in [t0_s, t1_s), serials counting from 0 at t = 0.
  virtual std::vector<ForceSample> force_samples(double t0_s, double t1_s) const = 0;

  virtual ToolTruth tool_truth(double t_s) const = 0;                    // phantom, stage (lung: visible = false)
  virtual std::vector<PressTruth> presses() const = 0;                   // phantom
  virtual std::vector<LandmarkTruth> landmarks(double t_s) const = 0;    // lung
  // Stiffness map over the left image (CV_32F, HC K per pixel where the phantom is seen) and
  // the inclusion mask (CV_8U, 255 inside); empty for other scenarios.
  virtual cv::Mat stiffness_map_left() const = 0;
  virtual cv::Mat inclusion_mask_left() const = 0;
  // Stage scenario: true displacement of the target along the depth axis (mm, 0..16; NaN otherwise).
  virtual double stage_displacement_mm(double t_s) const = 0;

  // Scene time of the whole run: frame_count() / fps.
  double duration_s() const;
  // One eye of frame k: the same pixels render() gives for that eye (half the work).
  virtual void render_eye(std::int64_t frame, SourceId eye, cv::Mat& bgr) const = 0;
  // The interrogator sample with this serial (time serial / force_rate_hz).
  virtual ForceSample force_sample(std::uint64_t serial) const = 0;
  // The rig's FBG calibration: apply_force_model(fbg_calibration(), s) reproduces s.fx_n, s.fy_n.
  virtual const FbgCalibration& fbg_calibration() const = 0;
  // Noise-free lateral force (fx, fy) in the tool's sensing frame at t (N): the contact force
  // (along the phantom normal, perpendicular to the shaft) at a fixed roll angle of the tool.
  virtual cv::Vec2d true_lateral_force_n(double t_s) const = 0;
};

}  // namespace palpation::hal::sim
