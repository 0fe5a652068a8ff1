#pragma once
// The needle-driver jaw (and its shaft) as planar premultiplied-BGRA sprites in tool
// coordinates: sx along the shaft from the distal end of the jaw (mm), sy across it (mm).
// The tracked tip point is sx = kTrackedSxMm, sy = 0, on the jaws' closing line, where the
// serrations, the jaw outline and the tissue around it give a template texture in every pose.

#include "sim/planar_render.h"

#include <opencv2/core.hpp>

namespace palpation::hal::sim {

inline constexpr double kTrackedSxMm = 2.0;

// Pose of the tool in the left camera frame.
struct ToolPose {
  cv::Vec3d tip_mm;   // tracked point
  cv::Vec3d axis;     // unit, along the shaft away from the jaw tip
  cv::Vec3d lateral;  // unit, across the jaw (axis x towards-camera normal), image "down" for an unrotated tool
};

struct SpriteLayer {
  cv::Mat bgra_premul;     // CV_8UC4
  double texels_per_mm = 1.0;
  cv::Point2d origin_mm;   // tool coordinates (sx, sy) of texel (0, 0)
  int supersample = 1;     // render factor (fine detail needs more)
};

struct ToolSprites {
  SpriteLayer shaft;   // dark shaft and wrist, drawn first
  SpriteLayer jaw;     // metallic jaw and clevis, drawn over the shaft
};

ToolSprites make_needle_driver_sprites();
// The same sprites, built once per process (they do not depend on the seed).
const ToolSprites& needle_driver_sprites();
// A second, plain instrument shaft used as an occluder (diameter `diameter_mm`).
SpriteLayer make_occluder_sprite(double diameter_mm, double length_mm);

// Placement of a sprite layer for a pose: texel (i, j) -> 3-D.
PlanarPose sprite_pose(const SpriteLayer& layer, const ToolPose& pose);

void draw_sprite(const StereoModel& model, SourceId eye, const SpriteLayer& layer, const ToolPose& pose, cv::Mat& image_bgr);
void draw_tool(const StereoModel& model, SourceId eye, const ToolSprites& sprites, const ToolPose& pose, cv::Mat& image_bgr);

// Local image Jacobian d(pixel)/d(sx, sy) of the left-eye projection at the tracked point:
// its determinant gives the apparent scale, its first column the in-image shaft direction.
cv::Matx22d tip_jacobian_left(const StereoModel& model, const ToolPose& pose);

}  // namespace palpation::hal::sim
