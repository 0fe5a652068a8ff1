#include "sim/planar_render.h"

#include "sim/counter_rng.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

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
  // Scratch buffers live per thread: no page-faulting allocation per frame (perf-notes.md).
  thread_local cv::Mat canvas, small;
  cv::warpPerspective(sprite_bgra_premul, canvas, cv::Mat(canvas_to_texel), cv::Size(roi.width * s, roi.height * s),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  const cv::Mat* down = &canvas;
  if (s > 1) {
    cv::resize(canvas, small, roi.size(), 0, 0, cv::INTER_AREA);
    down = &small;
  }
  for (int y = 0; y < roi.height; ++y) {
    const cv::Vec4b* src = down->ptr<cv::Vec4b>(y);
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

namespace {

// Inverse of the standard normal CDF (P. J. Acklam's rational approximation, |rel. error| < 1.2e-9).
double normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                             1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00};
  const double lo = 0.02425;
  if (p < lo) {
    const double q = std::sqrt(-2 * std::log(p));
    return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
           ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  if (p > 1 - lo) return -normal_quantile(1 - p);
  const double q = p - 0.5, r = q * q;
  return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
         (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
}

// 65536 equiprobable standard-normal values: a 16-bit uniform index gives an N(0, 1) sample.
const std::vector<float>& normal_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (std::size_t i = 0; i < t.size(); ++i) t[i] = static_cast<float>(normal_quantile((i + 0.5) / 65536.0));
    return t;
  }();
  return table;
}

}  // namespace

void apply_sensor_model(const cv::Mat& gain, double noise_sigma, std::uint64_t noise_key, cv::Mat& image_bgr) {
  CV_Assert(gain.size() == image_bgr.size() && image_bgr.type() == CV_8UC3);
  // Per-pixel noise from a counter hash of (key, pixel): independent samples and no sequential
  // generator, so a frame's noise is the same whatever was rendered before. One 64-bit hash per
  // pixel gives three 16-bit indices into the normal table (one per channel).
  const std::vector<float>& table = normal_table();
  const float sigma = static_cast<float>(noise_sigma);
  for (int y = 0; y < image_bgr.rows; ++y) {
    cv::Vec3b* p = image_bgr.ptr<cv::Vec3b>(y);
    const float* g = gain.ptr<float>(y);
    const std::uint64_t row_key = mix64(noise_key ^ (static_cast<std::uint64_t>(y) << 32));
    if (sigma > 0) {
      for (int x = 0; x < image_bgr.cols; ++x) {
        const std::uint64_t h = mix64(row_key + static_cast<std::uint64_t>(x));
        p[x][0] = cv::saturate_cast<uchar>(p[x][0] * g[x] + sigma * table[h & 0xFFFF]);
        p[x][1] = cv::saturate_cast<uchar>(p[x][1] * g[x] + sigma * table[(h >> 16) & 0xFFFF]);
        p[x][2] = cv::saturate_cast<uchar>(p[x][2] * g[x] + sigma * table[(h >> 32) & 0xFFFF]);
      }
    } else {
      for (int x = 0; x < image_bgr.cols; ++x) {
        for (int c = 0; c < 3; ++c) p[x][c] = cv::saturate_cast<uchar>(p[x][c] * g[x]);
      }
    }
  }
}

}  // namespace palpation::hal::sim
