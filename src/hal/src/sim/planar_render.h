#pragma once
// Rendering of planar textured layers through the stereo model. A layer is a texture whose
// texel (i, j) sits at origin + i * step_u + j * step_v in the left camera frame (mm); its
// image in either eye is then an exact homography, so the geometry of what is drawn is the
// geometry the ground truth uses.

#include <hal/sim/stereo_model.h>
#include <hal/types.h>

#include <opencv2/core.hpp>

#include <cstdint>

namespace palpation::hal::sim {

struct PlanarPose {
  cv::Vec3d origin_mm;   // centre of texel (0, 0)
  cv::Vec3d step_u_mm;   // 3-D offset of one texel along the texture's x
  cv::Vec3d step_v_mm;   // 3-D offset of one texel along the texture's y
};

// Optical centre of an eye in the left camera frame.
cv::Vec3d eye_centre_mm(const StereoModel& model, SourceId eye);

// Pixel (continuous, integer = pixel centre) of a 3-D point in an eye.
cv::Point2d project(const StereoModel& model, SourceId eye, const cv::Vec3d& p_mm);

// Homography texel -> image pixel of a planar layer seen by one eye.
cv::Matx33d texel_to_image(const StereoModel& model, SourceId eye, const PlanarPose& pose);

// Ray through an image pixel of an eye hits the plane (point, normal): the 3-D point.
// Returns false when the ray is parallel to or points away from the plane.
bool intersect_ray_plane(const StereoModel& model, SourceId eye, const cv::Point2d& px, const cv::Vec3d& plane_point,
                         const cv::Vec3d& plane_normal, cv::Vec3d& hit_mm);

// Fills the whole image with an opaque layer (bilinear; outside the texture: `border`).
void draw_opaque_layer(const cv::Mat& texture_bgr, const cv::Matx33d& texel_to_px, const cv::Scalar& border,
                       cv::Mat& image_bgr);

// Composites a premultiplied-alpha BGRA sprite over the image, rendered at `supersample`
// times the image resolution inside the sprite's bounding box and box-filtered down
// (INTER_AREA), so edges and sub-pixel positions are anti-aliased honestly.
void composite_sprite(const cv::Mat& sprite_bgra_premul, const cv::Matx33d& texel_to_px, int supersample,
                      cv::Mat& image_bgr);

// Mild optical vignetting: gain per pixel (CV_32F), 1 at the centre.
cv::Mat vignetting_gain(const cv::Size& size, double corner_gain);

// image = saturate(image * gain + N(0, sigma)) with noise drawn from `noise_key` only.
void apply_sensor_model(const cv::Mat& gain, double noise_sigma, std::uint64_t noise_key, cv::Mat& image_bgr);

}  // namespace palpation::hal::sim
