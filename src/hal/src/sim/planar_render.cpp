#include "sim/planar_render.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::hal::sim {

cv::Vec3d eye_centre_mm(const StereoModel& model, SourceId eye) {
  return eye == SourceId::Right ? cv::Vec3d(model.baseline_mm, 0, 0) : cv::Vec3d(0, 0, 0);
}

cv::Point2d project(const StereoModel& model, SourceId eye, const cv::Vec3d& p_mm) {
  const cv::Point3d p(p_mm[0], p_mm[1], p_mm[2]);
  return eye == SourceId::Right ? model.project_right(p) : model.project_left(p);
}

cv::Matx33d texel_to_image(const StereoModel& model, SourceId eye, const PlanarPose& pose) {
  const cv::Matx33d k(model.fx, 0, model.cx, 0, model.fy, model.cy, 0, 0, 1);
  const cv::Vec3d o = pose.origin_mm - eye_centre_mm(model, eye);
  const cv::Matx33d m(pose.step_u_mm[0], pose.step_v_mm[0], o[0],  //
                      pose.step_u_mm[1], pose.step_v_mm[1], o[1],  //
                      pose.step_u_mm[2], pose.step_v_mm[2], o[2]);
  return k * m;
}

bool intersect_ray_plane(const StereoModel& model, SourceId eye, const cv::Point2d& px, const cv::Vec3d& plane_point,
                         const cv::Vec3d& plane_normal, cv::Vec3d& hit_mm) {
  const cv::Vec3d c = eye_centre_mm(model, eye);
  const cv::Vec3d dir((px.x - model.cx) / model.fx, (px.y - model.cy) / model.fy, 1.0);
  const double denom = plane_normal.dot(dir);
  if (std::abs(denom) < 1e-12) return false;
  const double s = plane_normal.dot(plane_point - c) / denom;
  if (s <= 0) return false;
  hit_mm = c + s * dir;
  return true;
}

void draw_opaque_layer(const cv::Mat& texture_bgr, const cv::Matx33d& texel_to_px, const cv::Scalar& border,
                       cv::Mat& image_bgr) {
  const cv::Matx33d px_to_texel = texel_to_px.inv();
  cv::warpPerspective(texture_bgr, image_bgr, cv::Mat(px_to_texel), image_bgr.size(),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, border);
}

namespace {

// Bounding box in the image of the sprite's projected corners; empty when not in view.
cv::Rect projected_bounds(const cv::Size& sprite, const cv::Matx33d& h, const cv::Size& image) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  const double cs[4][2] = {{-0.5, -0.5}, {sprite.width - 0.5, -0.5}, {-0.5, sprite.height - 0.5},
                           {sprite.width - 0.5, sprite.height - 0.5}};
  for (const auto& c : cs) {
    const cv::Vec3d p = h * cv::Vec3d(c[0], c[1], 1.0);
    if (p[2] <= 1e-9) return {};  // a corner behind the camera: sprites here never need that case
    x0 = std::min(x0, p[0] / p[2]);
    x1 = std::max(x1, p[0] / p[2]);
    y0 = std::min(y0, p[1] / p[2]);
    y1 = std::max(y1, p[1] / p[2]);
  }
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0)) - 1);
  const int iy0 = std::max(0, static_cast<int>(std::floor(y0)) - 1);
  const int ix1 = std::min(image.width, static_cast<int>(std::ceil(x1)) + 2);
  const int iy1 = std::min(image.height, static_cast<int>(std::ceil(y1)) + 2);
  if (ix1 <= ix0 || iy1 <= iy0) return {};
  return {ix0, iy0, ix1 - ix0, iy1 - iy0};
}

}  // namespace

void composite_sprite(const cv::Mat& sprite_bgra_premul, const cv::Matx33d& texel_to_px, int supersample,
                      cv::Mat& image_bgr) {
  CV_Assert(sprite_bgra_premul.type() == CV_8UC4 && image_bgr.type() == CV_8UC3 && supersample >= 1);
  const cv::Rect roi = projected_bounds(sprite_bgra_premul.size(), texel_to_px, image_bgr.size());
  if (roi.empty()) return;
  const int s = supersample;
  // Canvas pixel X covers image x = x0 + (X - (s - 1) / 2) / s, so that a box of s x s canvas
  // pixels averages to image pixel x (INTER_AREA with an integer factor is exactly that box).
  const double off = 0.5 * (s - 1);
  const cv::Matx33d image_to_canvas(s, 0, -s * roi.x + off, 0, s, -s * roi.y + off, 0, 0, 1);
  const cv::Matx33d canvas_to_texel = (image_to_canvas * texel_to_px).inv();
  cv::Mat canvas;
  cv::warpPerspective(sprite_bgra_premul, canvas, cv::Mat(canvas_to_texel), cv::Size(roi.width * s, roi.height * s),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::Mat small;
  if (s > 1) {
    cv::resize(canvas, small, roi.size(), 0, 0, cv::INTER_AREA);
  } else {
    small = canvas;
  }
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec4b* src = small.ptr<cv::Vec4b>(y);
    cv::Vec3b* dst = image_bgr.ptr<cv::Vec3b>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      const int a = src[x][3];
      if (a == 0) continue;
      const int inv = 255 - a;
      for (int c = 0; c < 3; ++c) {
        // premultiplied "over": out = src + dst * (1 - alpha)
        const int v = src[x][c] + (dst[x][c] * inv + 127) / 255;
        dst[x][c] = static_cast<uchar>(std::min(255, v));
      }
    }
  }
}

cv::Mat vignetting_gain(const cv::Size& size, double corner_gain) {
  cv::Mat gain(size, CV_32F);
  const double cx = 0.5 * (size.width - 1), cy = 0.5 * (size.height - 1);
  const double r2max = cx * cx + cy * cy;
  for (int y = 0; y < size.height; ++y) {
    float* g = gain.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2max;
      // Smooth radial fall-off reaching corner_gain in the corners (cos^4-like, but milder).
      g[x] = static_cast<float>(1.0 - (1.0 - corner_gain) * r2 * (0.6 + 0.4 * r2));
    }
  }
  return gain;
}

void apply_sensor_model(const cv::Mat& gain, double noise_sigma, std::uint64_t noise_key, cv::Mat& image_bgr) {
  CV_Assert(gain.size() == image_bgr.size() && image_bgr.type() == CV_8UC3);
  cv::Mat noise;
  if (noise_sigma > 0) {
    noise.create(image_bgr.size(), CV_32FC3);
    cv::RNG rng(noise_key);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
  }
  for (int y = 0; y < image_bgr.rows; ++y) {
    cv::Vec3b* p = image_bgr.ptr<cv::Vec3b>(y);
    const float* g = gain.ptr<float>(y);
    const cv::Vec3f* n = noise.empty() ? nullptr : noise.ptr<cv::Vec3f>(y);
    for (int x = 0; x < image_bgr.cols; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float v = p[x][c] * g[x] + (n ? n[x][c] : 0.0f);
        p[x][c] = cv::saturate_cast<uchar>(v);
      }
    }
  }
}

}  // namespace palpation::hal::sim
