// Stage scenario (thesis 2.3.1.3.6, fig. 2.16-2.18): the jaw clamped on a speckled plate on a
// linear stage that moves along the optical axis in a 16 mm triangular wave, in front of a
// static bench. Depth accuracy is judged against stage_displacement_mm(t).
#include "sim/counter_rng.h"
#include "sim/scene.h"
#include "sim/textures.h"

#include <core/result.h>

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <memory>
#include <mutex>

namespace palpation::hal::sim {

namespace {

constexpr double kNearMm = 40.0;       // stage position 0
constexpr double kStrokeMm = 16.0;     // thesis: triangular wave of 16 mm
constexpr double kBenchMm = 95.0;      // static background
constexpr double kPlateMm = 26.0;      // plate side
constexpr double kPlateTpm = 20.0;     // plate texels per mm
constexpr double kBenchTpm = 7.0;

class StageScene final : public Scene {
 public:
  StageScene(const SimRigOptions& o, const StereoModel& m) : options_(o), model_(m) {
    if (o.occlusion) occluder_ = OccluderScript(o.occlusion_start_s >= 0 ? o.occlusion_start_s : 0.4 * o.seconds,
                                                o.occlusion_duration_s);
    reference_ = pose(0.0);
  }

  double stage_displacement_mm(double t_s) const override {
    // Triangular wave 0 -> 16 -> 0 mm, starting at 0 (nearest to the camera).
    const double phase = t_s / options_.stage_period_s - std::floor(t_s / options_.stage_period_s);
    return kStrokeMm * (phase < 0.5 ? 2.0 * phase : 2.0 - 2.0 * phase);
  }

  ToolTruth tool_truth(double t_s) const override {
    const ToolPose p = pose(t_s);
    ToolTruth t = tool_truth_from_pose(model_, p, reference_);
    ToolPose occ;
    if (occluder_.pose(t_s, model_, p.tip_mm, occ) &&
        (occluder_.covers(model_, SourceId::Left, occ, p.tip_mm) || occluder_.covers(model_, SourceId::Right, occ, p.tip_mm))) {
      t.visible = false;
    }
    return t;
  }

  void render_clean(double t_s, SourceId eye, cv::Mat& bgr) const override {
    ensure_textures();
    bgr.create(model_.height, model_.width, CV_8UC3);
    // Bench: fronto-parallel, centred on the optical axis.
    PlanarPose bench;
    bench.origin_mm = cv::Vec3d(-0.5 * (bench_.cols - 1) / kBenchTpm, -0.5 * (bench_.rows - 1) / kBenchTpm, kBenchMm);
    bench.step_u_mm = cv::Vec3d(1.0 / kBenchTpm, 0, 0);
    bench.step_v_mm = cv::Vec3d(0, 1.0 / kBenchTpm, 0);
    draw_opaque_layer(bench_, texel_to_image(model_, eye, bench), cv::Scalar(60, 60, 60), bgr);
    // Plate on the carriage, 1 mm behind the jaw.
    const ToolPose tool = pose(t_s);
    PlanarPose plate;
    plate.origin_mm = tool.tip_mm + cv::Vec3d(-0.35 * kPlateMm, -0.5 * kPlateMm, 1.0);
    plate.step_u_mm = cv::Vec3d(1.0 / kPlateTpm, 0, 0);
    plate.step_v_mm = cv::Vec3d(0, 1.0 / kPlateTpm, 0);
    composite_sprite(plate_, texel_to_image(model_, eye, plate), 1, bgr);
    draw_tool(model_, eye, needle_driver_sprites(), tool, bgr);
    ToolPose occ;
    if (occluder_.pose(t_s, model_, tool.tip_mm, occ)) occluder_.draw(model_, eye, occ, bgr);
  }

 private:
  ToolPose pose(double t_s) const {
    ToolPose p;
    p.tip_mm = cv::Vec3d(-3.0, 1.5, kNearMm + stage_displacement_mm(t_s));  // moves along the optical axis only
    const double tilt = -8.0 * M_PI / 180.0;
    p.axis = cv::Vec3d(std::cos(tilt), std::sin(tilt), 0.0);
    p.lateral = p.axis.cross(cv::Vec3d(0, 0, -1));
    return p;
  }

  void ensure_textures() const {
    std::call_once(once_, [this] {
      const int plate_px = static_cast<int>(kPlateMm * kPlateTpm) + 1;
      const cv::Mat plate_bgr = plate_texture(cv::Size(plate_px, plate_px), kPlateTpm,
                                              stream_key(options_.seed, RngStream::StageTexture));
      cv::cvtColor(plate_bgr, plate_, cv::COLOR_BGR2BGRA);  // opaque square sprite (alpha 255)
      bench_ = bench_texture(cv::Size(static_cast<int>(130 * kBenchTpm), static_cast<int>(100 * kBenchTpm)), kBenchTpm,
                             hash_key(stream_key(options_.seed, RngStream::StageTexture), 2));
    });
  }

  SimRigOptions options_;
  StereoModel model_;
  OccluderScript occluder_;
  ToolPose reference_;
  mutable std::once_flag once_;
  mutable cv::Mat plate_, bench_;
};

}  // namespace

Result<std::unique_ptr<Scene>> make_stage_scene(const SimRigOptions& options, const StereoModel& model) {
  return Result<std::unique_ptr<Scene>>(std::unique_ptr<Scene>(new StageScene(options, model)));
}

}  // namespace palpation::hal::sim
