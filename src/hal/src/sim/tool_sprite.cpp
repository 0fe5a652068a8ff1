#include "sim/tool_sprite.h"

#include <algorithm>
#include <cmath>
#include <functional>

namespace palpation::hal::sim {

namespace {

struct Rgba {
  double b = 0, g = 0, r = 0, a = 0;  // straight (not premultiplied) colour, alpha 0..1
};

// Coverage of a texel from a signed distance (mm, negative inside): anti-aliased edge.
double coverage(double sd_mm, double texel_mm) { return std::clamp(0.5 - sd_mm / texel_mm, 0.0, 1.0); }

double box_sd(double sx, double sy, double x0, double x1, double half_w) {
  const double dx = std::max(x0 - sx, sx - x1);
  const double dy = std::abs(sy) - half_w;
  const double ox = std::max(dx, 0.0), oy = std::max(dy, 0.0);
  return std::sqrt(ox * ox + oy * oy) + std::min(std::max(dx, dy), 0.0);
}

cv::Vec3d steel(double t, double base) {
  // Polished cylinder across the jaw: bright core, darker flanks, white specular streak.
  const double lambert = 0.42 + 0.50 * std::sqrt(std::max(0.0, 1.0 - t * t));
  const double spec = 0.65 * std::exp(-std::pow((t + 0.32) / 0.13, 2.0));
  const double v = base * lambert;
  return {std::min(255.0, v * 1.02 + 255.0 * spec), std::min(255.0, v * 1.00 + 255.0 * spec),
          std::min(255.0, v * 0.96 + 255.0 * spec)};
}

double jaw_half_width(double sx) { return 1.25 + 0.10 * std::clamp(sx, 0.0, 11.0); }

// Signed distance to the closed jaws (tapered, rounded distal end), sx in [0, 11.2].
double jaw_sd(double sx, double sy) {
  const double w0 = jaw_half_width(0.0);
  double sd;
  if (sx < w0) {
    sd = std::hypot(sx - w0, sy) - w0;
  } else {
    sd = (std::abs(sy) - jaw_half_width(sx)) / std::sqrt(1.0 + 0.01);
  }
  return std::max(sd, sx - 11.2);
}

Rgba jaw_texel(double sx, double sy, double texel) {
  const double sd_jaw = jaw_sd(sx, sy);
  const double sd_clevis = box_sd(sx, sy, 10.8, 17.6, 2.75);
  const double sd = std::min(sd_jaw, sd_clevis);
  Rgba c;
  c.a = coverage(sd, texel);
  if (c.a <= 0) return c;
  cv::Vec3d col;
  if (sd_jaw <= sd_clevis) {
    const double w = jaw_half_width(sx);
    const double t = std::clamp(sy / w, -1.0, 1.0);
    col = steel(t, 205.0);
    // Herringbone serrations along the jaw (period 0.6 mm), strongest off the centre line.
    const double phase = 6.283185307179586 * (sx + 0.35 * std::abs(sy)) / 0.6;
    const double groove = std::pow(0.5 + 0.5 * std::cos(phase), 3.0);
    const double fade = std::clamp((std::abs(t) - 0.12) / 0.2, 0.0, 1.0) * std::clamp((0.92 - std::abs(t)) / 0.15, 0.0, 1.0);
    col *= 1.0 - 0.45 * groove * fade;
    // The closing line between the two jaws: a dark anti-aliased gap.
    const double gap = coverage(std::abs(sy) - 0.09, texel);
    col *= 1.0 - 0.8 * gap;
  } else {
    const double t = std::clamp(sy / 2.75, -1.0, 1.0);
    col = steel(t, 170.0);
    // Pivot pin with a dark rim and its own highlight; two slots of the clevis.
    const double r = std::hypot(sx - 13.6, sy);
    if (r < 1.05) {
      const double rim = coverage(std::abs(r - 0.95) - 0.1, texel);
      col = col * (1.0 - 0.7 * rim) + cv::Vec3d(40, 40, 40) * 0.0;
      if (r < 0.85) col = steel((sy + 0.3) / 0.85 * 0.8, 190.0);
    }
    const double slot = coverage(std::abs(std::abs(sy) - 1.9) - 0.12, texel) * (sx > 15.0 && sx < 17.2 ? 1.0 : 0.0);
    col *= 1.0 - 0.75 * slot;
  }
  c.b = col[0];
  c.g = col[1];
  c.r = col[2];
  return c;
}

Rgba shaft_texel(double sx, double sy, double texel) {
  const double cone_w = 2.75 + (4.2 - 2.75) * std::clamp((sx - 17.0) / 2.5, 0.0, 1.0);
  const double sd = std::max(std::abs(sy) - cone_w, 16.8 - sx);
  Rgba c;
  c.a = coverage(sd, texel);
  if (c.a <= 0) return c;
  const double t = std::clamp(sy / cone_w, -1.0, 1.0);
  cv::Vec3d col;
  if (sx < 21.0) {
    col = steel(t, 150.0);  // wrist: brushed metal
    const double ring = coverage(std::abs(sx - 20.2) - 0.15, texel);
    col *= 1.0 - 0.6 * ring;
  } else {
    // Black anodised shaft with a soft reflection stripe.
    const double v = 22.0 + 26.0 * std::sqrt(std::max(0.0, 1.0 - t * t)) + 70.0 * std::exp(-std::pow((t + 0.4) / 0.1, 2.0));
    col = cv::Vec3d(v * 1.05, v, v * 0.95);
  }
  c.b = col[0];
  c.g = col[1];
  c.r = col[2];
  return c;
}

SpriteLayer rasterise(double sx0, double sx1, double sy0, double sy1, double texels_per_mm, int supersample,
                      const std::function<Rgba(double, double, double)>& texel_fn) {
  SpriteLayer layer;
  layer.texels_per_mm = texels_per_mm;
  layer.origin_mm = {sx0, sy0};
  layer.supersample = supersample;
  const int w = static_cast<int>(std::ceil((sx1 - sx0) * texels_per_mm)) + 1;
  const int h = static_cast<int>(std::ceil((sy1 - sy0) * texels_per_mm)) + 1;
  layer.bgra_premul.create(h, w, CV_8UC4);
  const double texel = 1.0 / texels_per_mm;
  for (int j = 0; j < h; ++j) {
    cv::Vec4b* row = layer.bgra_premul.ptr<cv::Vec4b>(j);
    for (int i = 0; i < w; ++i) {
      const Rgba c = texel_fn(sx0 + i * texel, sy0 + j * texel, texel);
      row[i] = cv::Vec4b(cv::saturate_cast<uchar>(c.b * c.a), cv::saturate_cast<uchar>(c.g * c.a),
                         cv::saturate_cast<uchar>(c.r * c.a), cv::saturate_cast<uchar>(255.0 * c.a));
    }
  }
  return layer;
}

}  // namespace

ToolSprites make_needle_driver_sprites() {
  ToolSprites s;
  s.jaw = rasterise(-0.4, 18.0, -3.0, 3.0, 24.0, 2, jaw_texel);
  s.shaft = rasterise(16.6, 80.0, -4.4, 4.4, 10.0, 1, shaft_texel);
  return s;
}

const ToolSprites& needle_driver_sprites() {
  static const ToolSprites sprites = make_needle_driver_sprites();
  return sprites;
}

SpriteLayer make_occluder_sprite(double diameter_mm, double length_mm) {
  const double r = 0.5 * diameter_mm;
  return rasterise(0.0, length_mm, -r - 0.3, r + 0.3, 8.0, 1, [r](double sx, double sy, double texel) {
    Rgba c;
    c.a = coverage(std::abs(sy) - r, texel);
    const cv::Vec3d col = steel(sy / r, 150.0) * (0.9 + 0.1 * std::cos(sx * 1.3));
    c.b = col[0];
    c.g = col[1];
    c.r = col[2];
    return c;
  });
}

PlanarPose sprite_pose(const SpriteLayer& layer, const ToolPose& pose) {
  const double step = 1.0 / layer.texels_per_mm;
  PlanarPose p;
  p.origin_mm = pose.tip_mm + (layer.origin_mm.x - kTrackedSxMm) * pose.axis + layer.origin_mm.y * pose.lateral;
  p.step_u_mm = step * pose.axis;
  p.step_v_mm = step * pose.lateral;
  return p;
}

void draw_sprite(const StereoModel& model, SourceId eye, const SpriteLayer& layer, const ToolPose& pose, cv::Mat& image_bgr) {
  composite_sprite(layer.bgra_premul, texel_to_image(model, eye, sprite_pose(layer, pose)), layer.supersample, image_bgr);
}

void draw_tool(const StereoModel& model, SourceId eye, const ToolSprites& sprites, const ToolPose& pose, cv::Mat& image_bgr) {
  draw_sprite(model, eye, sprites.shaft, pose, image_bgr);
  draw_sprite(model, eye, sprites.jaw, pose, image_bgr);
}

cv::Matx22d tip_jacobian_left(const StereoModel& model, const ToolPose& pose) {
  const cv::Vec3d& p = pose.tip_mm;
  const double iz = 1.0 / p[2];
  // d(u, v) / d(X, Y, Z) of the pinhole projection.
  const cv::Matx23d dproj(model.fx * iz, 0, -model.fx * p[0] * iz * iz, 0, model.fy * iz, -model.fy * p[1] * iz * iz);
  const cv::Matx32d axes(pose.axis[0], pose.lateral[0], pose.axis[1], pose.lateral[1], pose.axis[2], pose.lateral[2]);
  return dproj * axes;
}

}  // namespace palpation::hal::sim
