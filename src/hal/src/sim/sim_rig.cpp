#include <hal/sim/sim_rig.h>

#include "sim/counter_rng.h"
#include "sim/fbg_simulator.h"
#include "sim/phantom_scene.h"
#include "sim/planar_render.h"
#include "sim/scene.h"

#include <cmath>
#include <string>

namespace palpation::hal::sim {

Result<Scenario> parse_scenario(const std::string& name) {
  if (name == "phantom") return Scenario::Phantom;
  if (name == "lung") return Scenario::Lung;
  if (name == "stage") return Scenario::Stage;
  return Result<Scenario>::failure("unknown scenario '" + name + "' (expected phantom, lung or stage)");
}

Result<TumorShape> parse_tumor(const std::string& name) {
  if (name == "oval") return TumorShape::Oval;
  if (name == "arbitrary") return TumorShape::Arbitrary;
  if (name == "multi") return TumorShape::Multi;
  if (name == "none") return TumorShape::None;
  return Result<TumorShape>::failure("unknown tumor shape '" + name + "' (expected oval, arbitrary, multi or none)");
}

Result<bool> parse_operator(const std::string& name) {
  if (name == "steady") return false;
  if (name == "variable") return true;
  return Result<bool>::failure("unknown operator '" + name + "' (expected steady or variable)");
}

const char* to_string(Scenario s) {
  switch (s) {
    case Scenario::Phantom: return "phantom";
    case Scenario::Lung: return "lung";
    case Scenario::Stage: return "stage";
  }
  return "unknown";
}

const char* to_string(TumorShape t) {
  switch (t) {
    case TumorShape::Oval: return "oval";
    case TumorShape::Arbitrary: return "arbitrary";
    case TumorShape::Multi: return "multi";
    case TumorShape::None: return "none";
  }
  return "unknown";
}

std::int64_t SimRig::frame_count() const {
  const auto& o = options();
  return std::max<std::int64_t>(1, std::llround(o.seconds * o.fps));
}

double SimRig::duration_s() const { return static_cast<double>(frame_count()) / options().fps; }

// Scene factories live in their own files.
Result<std::unique_ptr<Scene>> make_lung_scene(const SimRigOptions& options, const StereoModel& model);
Result<std::unique_ptr<Scene>> make_stage_scene(const SimRigOptions& options, const StereoModel& model);

namespace {

Status validate(const SimRigOptions& o) {
  const auto bad = [](const std::string& what) { return Status::failure("sim rig: " + what); };
  if (!(o.seconds > 0) || !std::isfinite(o.seconds)) return bad("seconds must be > 0");
  if (!(o.fps > 0) || o.fps > 1000) return bad("fps must be in (0, 1000]");
  if (!(o.force_rate_hz > 0) || o.force_rate_hz > 100000) return bad("force_rate_hz must be in (0, 100000]");
  if (!(o.target_force_n > 0)) return bad("target_force_n must be > 0");
  if (!(o.operator_error_n >= 0) || o.operator_error_n >= o.target_force_n) {
    return bad("operator_error_n must be >= 0 and below target_force_n");
  }
  if (!(o.image_noise_sigma >= 0) || o.image_noise_sigma > 100) return bad("image_noise_sigma must be in [0, 100]");
  if (!(o.force_noise_n >= 0)) return bad("force_noise_n must be >= 0");
  if (!(std::abs(o.force_time_offset_s) <= 1.0)) return bad("force_time_offset_s must be in [-1, 1] s");
  if (!(o.soft_k > 0) || !(o.stiff_k > 0)) return bad("soft_k and stiff_k must be > 0");
  if (!(o.hc_n > 0) || o.hc_n > 5) return bad("hc_n must be in (0, 5]");
  if (!(o.hc_lambda_ratio >= 0)) return bad("hc_lambda_ratio must be >= 0");
  if (!(o.tool_rotation_deg >= 0) || o.tool_rotation_deg > 90) return bad("tool_rotation_deg must be in [0, 90]");
  if (!(o.occlusion_duration_s > 0)) return bad("occlusion_duration_s must be > 0");
  if (!std::isfinite(o.tool_exit_start_s)) return bad("tool_exit_start_s must be finite (< 0: at 40 % of seconds)");
  if (!(o.tool_exit_duration_s > 0) || !std::isfinite(o.tool_exit_duration_s)) return bad("tool_exit_duration_s must be > 0");
  if (!(std::abs(o.tool_exit_rotation_deg) <= 60)) return bad("tool_exit_rotation_deg must be in [-60, 60]");
  if (!(o.tool_exit_scale >= 1.0 && o.tool_exit_scale <= 1.6)) {
    return bad("tool_exit_scale must be in [1, 1.6] (the tool comes back nearer the camera, above the tissue)");
  }
  if (!(o.tool_exit_offset_mm >= 0 && o.tool_exit_offset_mm <= 10)) return bad("tool_exit_offset_mm must be in [0, 10]");
  if (o.tool_exit && o.scenario != Scenario::Phantom) return bad("tool_exit is simulated in the phantom scenario only");
  if (!(o.stage_period_s > 0)) return bad("stage_period_s must be > 0");
  if (o.presses < 0) return bad("presses must be >= 0");
  if (o.image_width < 320 || o.image_width > 1920 || o.image_height < 240 || o.image_height > 1080)
    return bad("image size must be within 320x240 .. 1920x1080");
  if ((o.image_width != 640 || o.image_height != 480) && o.scenario != Scenario::Lung)
    return bad("image sizes other than 640x480 are simulated in the lung scenario only");
  if (o.variability.enabled) {
    const auto& v = o.variability;
    const auto range = [](double lo, double hi, double min_lo) { return lo >= min_lo && hi >= lo && std::isfinite(hi); };
    if (!range(v.load_s_min, v.load_s_max, 0.05)) return bad("variability: load_s_min..max must be a range >= 0.05 s");
    if (!range(v.unload_s_min, v.unload_s_max, 0.05)) return bad("variability: unload_s_min..max must be a range >= 0.05 s");
    if (!range(v.lambda_ratio_min, v.lambda_ratio_max, 0.0)) return bad("variability: lambda_ratio_min..max must be a range >= 0");
    if (!range(v.hc_n_min, v.hc_n_max, 0.5) || v.hc_n_max > 5) return bad("variability: hc_n_min..max must be a range within [0.5, 5]");
    if (!(v.depth_spread >= 0) || v.depth_spread >= 0.5) return bad("variability: depth_spread must be in [0, 0.5)");
  }
  return Status::success();
}

class SimRigImpl final : public SimRig {
 public:
  SimRigImpl(const SimRigOptions& options, const StereoModel& model, std::unique_ptr<Scene> scene)
      : options_(options),
        model_(model),
        scene_(std::move(scene)),
        fbg_(options.seed, options.seconds, options.force_noise_n),
        gain_(vignetting_gain(cv::Size(model_.width, model_.height), 0.82)),
        noise_key_(stream_key(options.seed, RngStream::ImageNoise)) {}

  const SimRigOptions& options() const override { return options_; }
  const StereoModel& model() const override { return model_; }

  void render_eye(std::int64_t frame, SourceId eye, cv::Mat& bgr) const override {
    const double t = static_cast<double>(frame) / options_.fps;
    scene_->render_clean(t, eye, bgr);
    // Noise from (seed, frame, eye) only: frames are identical whatever was rendered before.
    const std::uint64_t key = hash_key(noise_key_, static_cast<std::uint64_t>(frame), static_cast<std::uint64_t>(eye));
    apply_sensor_model(gain_, options_.image_noise_sigma, key, bgr);
  }

  void render(std::int64_t frame, cv::Mat& left_bgr, cv::Mat& right_bgr) const override {
    render_eye(frame, SourceId::Left, left_bgr);
    render_eye(frame, SourceId::Right, right_bgr);
  }

  ForceSample force_sample(std::uint64_t serial) const override {
    const double t = static_cast<double>(serial) / options_.force_rate_hz;
    ForceSample s = fbg_.sample(serial, t, scene_->contact_force_n(t));
    s.time_s = t + options_.force_time_offset_s;  // the interrogator's clock (see SimRigOptions)
    return s;
  }

  std::vector<ForceSample> force_samples(double t0_s, double t1_s) const override {
    std::vector<ForceSample> out;
    if (!(t1_s > t0_s)) return out;
    const double rate = options_.force_rate_hz;
    const auto first_at_or_after = [rate](double t) {
      if (t <= 0) return std::int64_t{0};
      auto k = static_cast<std::int64_t>(std::ceil(t * rate));
      while (k > 0 && static_cast<double>(k - 1) / rate >= t) --k;
      while (static_cast<double>(k) / rate < t) ++k;
      return k;
    };
    // Selected by stamped time: serial k is stamped k / rate + offset (never before t = 0).
    const double off = options_.force_time_offset_s;
    const std::int64_t k0 = first_at_or_after(std::max(0.0, t0_s) - off), k1 = first_at_or_after(t1_s - off);
    out.reserve(static_cast<std::size_t>(std::max<std::int64_t>(0, k1 - k0)));
    for (std::int64_t k = k0; k < k1; ++k) out.push_back(force_sample(static_cast<std::uint64_t>(k)));
    return out;
  }

  const FbgCalibration& fbg_calibration() const override { return fbg_.calibration(); }

  cv::Vec2d true_lateral_force_n(double t_s) const override {
    const Eigen::Vector2d f = fbg_.lateral_force_n(scene_->contact_force_n(t_s));
    return {f.x(), f.y()};
  }

  ToolTruth tool_truth(double t_s) const override { return scene_->tool_truth(t_s); }
  std::vector<PressTruth> presses() const override { return scene_->presses(); }
  std::vector<LandmarkTruth> landmarks(double t_s) const override { return scene_->landmarks(t_s); }
  cv::Mat stiffness_map_left() const override { return scene_->stiffness_map_left().clone(); }
  cv::Mat inclusion_mask_left() const override { return scene_->inclusion_mask_left().clone(); }
  double stage_displacement_mm(double t_s) const override { return scene_->stage_displacement_mm(t_s); }

 private:
  SimRigOptions options_;
  StereoModel model_;
  std::unique_ptr<Scene> scene_;
  FbgSimulator fbg_;
  cv::Mat gain_;
  std::uint64_t noise_key_;
};

}  // namespace

Result<std::shared_ptr<const SimRig>> SimRig::create(const SimRigOptions& options) {
  using R = Result<std::shared_ptr<const SimRig>>;
  if (Status st = validate(options); !st) return R::failure(st.error());
  StereoModel model;
  model.width = options.image_width;
  model.height = options.image_height;
  model.cx = 0.5 * (model.width - 1);
  model.cy = 0.5 * (model.height - 1);
  std::unique_ptr<Scene> scene;
  switch (options.scenario) {
    case Scenario::Phantom: {
      auto s = PhantomScene::create(options, model);
      if (!s) return R::failure("sim rig: " + s.error());
      scene = std::move(s.value());
      break;
    }
    case Scenario::Lung: {
      auto s = make_lung_scene(options, model);
      if (!s) return R::failure("sim rig: " + s.error());
      scene = std::move(s.value());
      break;
    }
    case Scenario::Stage: {
      auto s = make_stage_scene(options, model);
      if (!s) return R::failure("sim rig: " + s.error());
      scene = std::move(s.value());
      break;
    }
  }
  return R(std::shared_ptr<const SimRig>(std::make_shared<SimRigImpl>(options, model, std::move(scene))));
}

}  // namespace palpation::hal::sim
