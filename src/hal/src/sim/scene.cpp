#include "sim/scene.h"

#include <cmath>

namespace palpation::hal::sim {

namespace {

double wrap_deg(double a) {
  while (a > 180.0) a -= 360.0;
  while (a <= -180.0) a += 360.0;
  return a;
}

}  // namespace

ToolTruth tool_truth_from_pose(const StereoModel& model, const ToolPose& pose, const ToolPose& reference) {
  ToolTruth t;
  t.tip_mm = cv::Point3d(pose.tip_mm[0], pose.tip_mm[1], pose.tip_mm[2]);
  t.left_px = model.project_left(t.tip_mm);
  t.right_px = model.project_right(t.tip_mm);
  t.disparity_px = t.left_px.x - t.right_px.x;
  const cv::Matx22d j = tip_jacobian_left(model, pose);
  const cv::Matx22d j0 = tip_jacobian_left(model, reference);
  t.scale = std::sqrt(std::abs(cv::determinant(j)) / std::abs(cv::determinant(j0)));
  const double ang = std::atan2(j(1, 0), j(0, 0)) * 180.0 / M_PI;
  const double ang0 = std::atan2(j0(1, 0), j0(0, 0)) * 180.0 / M_PI;
  t.rotation_deg = wrap_deg(ang - ang0);
  const double m = kVisibleMarginPx;
  const auto inside = [&](const cv::Point2d& p) {
    return p.x >= m && p.y >= m && p.x <= model.width - 1 - m && p.y <= model.height - 1 - m;
  };
  t.visible = pose.tip_mm[2] > 0 && inside(t.left_px) && inside(t.right_px);
  return t;
}

OccluderScript::OccluderScript(double t_full_s, double duration_s)
    : enabled_(true), t_full_s_(t_full_s), duration_s_(duration_s) {}

bool OccluderScript::pose(double t_s, const StereoModel& model, const cv::Vec3d& tip_mm, ToolPose& out) const {
  if (!enabled_) return false;
  const double t_in = t_full_s_ - slide_s_;
  const double t_out = t_full_s_ + duration_s_ + slide_s_;
  if (t_s <= t_in || t_s >= t_out) return false;
  const double far_mm = 16.0;  // lateral offset at which it has left the view
  double offset;
  if (t_s < t_full_s_) {
    offset = far_mm * (t_full_s_ - t_s) / slide_s_;
  } else if (t_s <= t_full_s_ + duration_s_) {
    offset = 0.0;
  } else {
    offset = -far_mm * (t_s - t_full_s_ - duration_s_) / slide_s_;
  }
  // On the ray from the midpoint between the eyes through the tip, nearer the camera: it covers
  // the tip in both eyes despite its larger disparity.
  const cv::Vec3d mid(0.5 * model.baseline_mm, 0, 0);
  const double z_occ = 0.72 * tip_mm[2];
  const cv::Vec3d on_ray = mid + (tip_mm - mid) * (z_occ / tip_mm[2]);
  const double tilt = 12.0 * M_PI / 180.0;
  out.axis = cv::Vec3d(std::sin(tilt), -std::cos(tilt), 0.0);  // shaft goes up and out of the image
  out.lateral = cv::Vec3d(std::cos(tilt), std::sin(tilt), 0.0);
  // Its distal end lies 12 mm below the tip's ray; the sprite's reference point is at sx = kTrackedSxMm.
  out.tip_mm = on_ray + cv::Vec3d(offset, 0, 0) - (12.0 - kTrackedSxMm) * out.axis;
  return true;
}

bool OccluderScript::covers(const StereoModel& model, SourceId eye, const ToolPose& occ, const cv::Vec3d& p_mm) const {
  // Ray eye -> point meets the occluder's plane (z = const) in front of the point?
  const cv::Vec3d c = eye_centre_mm(model, eye);
  const double z_occ = occ.tip_mm[2];
  if (z_occ >= p_mm[2]) return false;
  const cv::Vec3d q = c + (p_mm - c) * (z_occ / p_mm[2]);
  const cv::Vec3d end = occ.tip_mm - kTrackedSxMm * occ.axis;  // sx = 0
  const double sx = (q - end).dot(occ.axis);
  const double sy = (q - end).dot(occ.lateral);
  return sx >= 0 && sx <= kLengthMm && std::abs(sy) < 0.5 * kDiameterMm;
}

void OccluderScript::draw(const StereoModel& model, SourceId eye, const ToolPose& occ, cv::Mat& image_bgr) const {
  static const SpriteLayer sprite = make_occluder_sprite(kDiameterMm, kLengthMm);  // same for every rig
  draw_sprite(model, eye, sprite, occ, image_bgr);
}

}  // namespace palpation::hal::sim
