#pragma once
// One simulated scene (phantom, lung, stage): renders the noise-free images and answers
// every ground-truth question from the same geometry that it renders.

#include <hal/sim/sim_rig.h>

#include "sim/tool_sprite.h"

#include <limits>
#include <vector>

namespace palpation::hal::sim {

class Scene {
 public:
  virtual ~Scene() = default;
  // Noise-free image of one eye at scene time t (CV_8UC3, model size).
  virtual void render_clean(double t_s, SourceId eye, cv::Mat& bgr) const = 0;
  virtual ToolTruth tool_truth(double) const { ToolTruth t; t.visible = false; return t; }
  virtual std::vector<PressTruth> presses() const { return {}; }
  virtual std::vector<LandmarkTruth> landmarks(double) const { return {}; }
  virtual cv::Mat stiffness_map_left() const { return {}; }
  virtual cv::Mat inclusion_mask_left() const { return {}; }
  virtual double stage_displacement_mm(double) const { return std::numeric_limits<double>::quiet_NaN(); }
  // Magnitude of the tool-tissue contact force (N) at t; 0 without contact.
  virtual double contact_force_n(double) const { return 0.0; }
};

// Half the side of the template area around the tracked point that must lie inside both
// images for ToolTruth::visible (a 64 px template, the tracker's default).
inline constexpr double kVisibleMarginPx = 32.0;

// Tool truth from a pose: projections, disparity, and scale / rotation of the local image
// Jacobian at the tracked point relative to the reference pose (the first frame's). visible:
// in front of the camera and the kVisibleMarginPx square around the point inside both images.
ToolTruth tool_truth_from_pose(const StereoModel& model, const ToolPose& pose, const ToolPose& reference);

// Second instrument crossing the tool (SimRigOptions::occlusion): fully over the tracked point
// from t_full_s for duration_s, sliding in and out in slide_s before and after.
class OccluderScript {
 public:
  OccluderScript() = default;
  OccluderScript(double t_full_s, double duration_s);
  bool enabled() const { return enabled_; }
  // Pose of the occluder for the tool's tracked point `tip_mm`; false when out of the scene.
  bool pose(double t_s, const StereoModel& model, const cv::Vec3d& tip_mm, ToolPose& out) const;
  // True when the occluder hides the point in the given eye.
  bool covers(const StereoModel& model, SourceId eye, const ToolPose& occluder, const cv::Vec3d& p_mm) const;
  void draw(const StereoModel& model, SourceId eye, const ToolPose& occluder, cv::Mat& image_bgr) const;

 private:
  bool enabled_ = false;
  double t_full_s_ = 0.0;
  double duration_s_ = 0.0;
  double slide_s_ = 0.4;
  static constexpr double kDiameterMm = 5.5;
  static constexpr double kLengthMm = 90.0;
};

}  // namespace palpation::hal::sim
