#pragma once
// Phantom scenario: a tilted, textured silicone plane with stiff inclusions and the
// needle driver palpating it at scripted points (thesis 2.4-2.6).

#include "sim/inclusion_field.h"
#include "sim/scene.h"

#include <core/result.h>

#include <memory>
#include <mutex>
#include <vector>

namespace palpation::hal::sim {

// Timing of one press (s); the sum is the press period.
struct PressTiming {
  double travel_s = 0.65;   // hover to hover, with a small arc
  double descend_s = 0.30;  // hover height down to the surface
  double load_s = 1.10;     // loading (slower than unloading, as in the thesis)
  double unload_s = 0.40;
  double lift_s = 0.25;
  double period_s() const { return travel_s + descend_s + load_s + unload_s + lift_s; }
  PressTiming scaled(double f) const {
    return {travel_s * f, descend_s * f, load_s * f, unload_s * f, lift_s * f};
  }
};

// Hunt-Crossley press with the loading profile x = A (1 - (1 - tau)^2), tau in [0, 1]: the
// operator slows down as the force builds up. F = K x^n + lambda x^n xdot (eq. 2.19).
struct HcPress {
  double k = 0, n = 1.5, lambda = 0;
  double amplitude_mm = 0;  // deepest indentation A
  double s_peak = 0;        // 1 - tau at the force peak
  double load_s = 1.0, unload_s = 0.4;
  // Solves A so that the peak force of the loading phase equals target_n.
  static HcPress solve(double k, double n, double lambda, double target_n, double load_s, double unload_s);
  double peak_force_n() const;
  double peak_indentation_mm() const { return amplitude_mm * (1.0 - s_peak * s_peak); }
  double peak_time_s() const { return (1.0 - s_peak) * load_s; }  // after contact
  // Indentation, its rate and the force at time `t` after contact (loading then unloading).
  void state(double t_s, double& x_mm, double& xdot_mm_s, double& force_n) const;
  double contact_duration_s() const { return load_s + unload_s; }
};

class PhantomScene final : public Scene {
 public:
  static Result<std::unique_ptr<PhantomScene>> create(const SimRigOptions& options, const StereoModel& model);

  void render_clean(double t_s, SourceId eye, cv::Mat& bgr) const override;
  ToolTruth tool_truth(double t_s) const override;
  std::vector<PressTruth> presses() const override;
  cv::Mat stiffness_map_left() const override;
  cv::Mat inclusion_mask_left() const override;
  double contact_force_n(double t_s) const override;

  // Geometry, public for the documentation and tests.
  cv::Vec3d plane_point(double u_mm, double v_mm) const { return centre_ + u_mm * e1_ + v_mm * e2_; }
  cv::Vec3d normal() const { return normal_; }  // towards the camera

 private:
  struct PlannedPress {
    double u = 0, v = 0, theta = 0;  // contact point (plane mm) and in-plane tool angle (rad)
    double target_n = 0;
    double t_start_s = 0;            // start of its travel phase
    PressTiming timing;              // this press's phases (the same for all unless variable)
    bool stiff = false;
    bool skipped = false;            // falls in the tool exit: the tool hovers, no contact
    HcPress hc;
  };
  // The tool's placement: pose_at(u, v, theta, height_mm), moved by `near_mm` along the tool
  // exit's fixed line of sight (towards the camera; 0 in the script).
  struct Placement {
    double u = 0, v = 0, theta = 0, h = 0, near_mm = 0;
  };
  struct Motion {
    ToolPose pose;
    Placement at;
    double x_mm = 0, force_n = 0;
    int press = -1;
  };
  // Tool exit and re-entry (SimRigOptions::tool_exit): withdrawal from `leave` by `out` (plane
  // mm) over [t0, t_out), out of view until t_in, re-entry from `back` + `in` to `back` until
  // t_back, held until t_blend, blended back into the script until t_end.
  struct ExitPlan {
    bool enabled = false;
    double t0 = 0, t_out = 0, t_in = 0, t_back = 0, t_blend = 0, t_end = 0;
    Placement leave, back;
    double out_du = 0, out_dv = 0, in_du = 0, in_dv = 0;
    cv::Vec3d towards_camera{0, 0, -1};  // unit, along the left eye's ray through the re-entry point
  };

  PhantomScene(const SimRigOptions& options, const StereoModel& model);
  Motion script(double t_s) const;   // the press script alone
  Motion motion(double t_s) const;   // the script with the tool exit
  ToolPose pose_at(const Placement& a) const;
  Status plan_exit();
  ToolPose pose_at(double u, double v, double theta, double height_mm) const;
  void shade_indentation(const PlannedPress& p, double x_mm, SourceId eye, cv::Mat& bgr) const;
  double plane_angle_for_image_rotation(double u, double v, double image_rot_rad, const PlannedPress& first) const;

  SimRigOptions options_;
  StereoModel model_;
  cv::Vec3d centre_, e1_, e2_, normal_;
  InclusionField field_;
  PressTiming timing_;
  double lead_in_s_ = 0.5;
  double hover_mm_ = 4.0;
  double arc_mm_ = 2.0;
  std::vector<PlannedPress> plan_;
  ToolPose reference_pose_;
  // Texture over plane coordinates [u0, u0 + w / tpm] x [v0, v0 + h / tpm].
  double u0_mm_ = -36, v0_mm_ = -32, texels_per_mm_ = 14;
  cv::Size texture_size_;
  OccluderScript occluder_;
  ExitPlan exit_;
  // Built on first use (thread-safe): a rig used only for truth or force never pays for them.
  const cv::Mat& texture() const;
  void build_truth_maps() const;
  mutable std::once_flag texture_once_, maps_once_;
  mutable std::shared_ptr<const cv::Mat> texture_;
  mutable cv::Mat stiffness_left_, mask_left_;
};

}  // namespace palpation::hal::sim
