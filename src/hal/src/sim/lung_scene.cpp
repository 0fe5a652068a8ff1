// Lung scenario (thesis ch. 3): a deflated-lung surface ~60 mm away that moves and stretches
// quasi-periodically with respiration (0.17-0.35 Hz) and the heart beat (~1.6 Hz). A stiffer
// patch (a tumour under the pleura) stretches three times less. Rendered by inverse mapping
// every pixel to material coordinates (cv::remap); landmarks are projected forward through the
// same deformation.
#include "sim/counter_rng.h"
#include "sim/scene.h"
#include "sim/textures.h"

#include <core/result.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <vector>

namespace palpation::hal::sim {

namespace {

constexpr double kDepthMm = 60.0;
constexpr double kTexTpm = 12.0;          // material texture texels per mm
constexpr double kTexHalfA = 42.0, kTexHalfB = 34.0;
constexpr double kEdgeMm = 1.0;           // logistic width of the patch edges
constexpr double kDamping = 3.0;          // strain inside the patch = strain outside / 3
constexpr int kGridStep = 4;              // inverse map computed every 4 px, bilinear in between

double logistic(double x) { return 1.0 / (1.0 + std::exp(-x)); }
double softplus(double x) { return x > 30 ? x : std::log1p(std::exp(x)); }

cv::Matx33d rot_x(double a) { return {1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)}; }
cv::Matx33d rot_y(double a) { return {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)}; }

// Smooth box [lo, hi] (1 inside, logistic edges) and its integral from 0, tabulated once so
// that rendering (inverse map) and landmarks (forward map) evaluate the very same function cheaply.
class SmoothBox {
 public:
  SmoothBox() = default;
  SmoothBox(double lo, double hi) {
    const auto box = [lo, hi](double x) { return logistic((x - lo) / kEdgeMm) - logistic((x - hi) / kEdgeMm); };
    const auto prim = [lo, hi](double x) {
      return kEdgeMm * (softplus((x - lo) / kEdgeMm) - softplus((x - hi) / kEdgeMm));
    };
    const double p0 = prim(0.0);
    value_.resize(kN);
    integral_.resize(kN);
    for (int i = 0; i < kN; ++i) {
      const double x = kMin + i * kStep;
      value_[static_cast<std::size_t>(i)] = box(x);
      integral_[static_cast<std::size_t>(i)] = prim(x) - p0;
    }
  }
  double value(double x) const { return lerp(value_, x); }
  double integral(double x) const { return lerp(integral_, x); }

 private:
  static constexpr double kMin = -100.0, kStep = 0.005;
  static constexpr int kN = 40001;  // [-100, 100] mm
  static double lerp(const std::vector<double>& t, double x) {
    const double f = std::clamp((x - kMin) / kStep, 0.0, kN - 1.000001);
    const auto i = static_cast<std::size_t>(f);
    const double w = f - static_cast<double>(i);
    return t[i] + (t[i + 1] - t[i]) * w;
  }
  std::vector<double> value_, integral_;
};

class LungScene final : public Scene {
 public:
  LungScene(const SimRigOptions& o, const StereoModel& m) : options_(o), model_(m) {
    KeyedSequence rnd(stream_key(o.seed, RngStream::LungMotion));
    f_resp_hz_ = rnd.uniform(0.17, 0.35);
    f_card_hz_ = rnd.uniform(1.5, 1.7);
    phase2_ = rnd.uniform(0, 2 * M_PI);
    phase_card_ = rnd.uniform(0, 2 * M_PI);
    const cv::Matx33d r = rot_y(-6.0 * M_PI / 180.0) * rot_x(10.0 * M_PI / 180.0);
    e1_ = r * cv::Vec3d(1, 0, 0);
    e2_ = r * cv::Vec3d(0, 1, 0);
    normal_ = r * cv::Vec3d(0, 0, -1);
    centre_ = cv::Vec3d(0.5, -0.5, kDepthMm);

    // Landmarks on a jittered 4x4 grid; the stiff patch covers a 2x2 block of it.
    KeyedSequence lr(stream_key(o.seed, RngStream::Landmarks));
    const double ga[4] = {-15.0, -5.0, 5.0, 15.0}, gb[4] = {-11.0, -3.7, 3.7, 11.0};
    const int pc = lr.uniform() < 0.5 ? 1 : 2;  // patch columns pc, pc+1
    const int pr = lr.uniform() < 0.5 ? 0 : 1;  // patch rows pr, pr+1
    patch_a_ = SmoothBox(ga[pc] - 2.8, ga[pc + 1] + 2.8);
    patch_b_ = SmoothBox(gb[pr] - 2.2, gb[pr + 1] + 2.2);
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        landmarks_.push_back({ga[i] + lr.uniform(-1.0, 1.0), gb[j] + lr.uniform(-0.8, 0.8)});
      }
    }
  }

  std::vector<LandmarkTruth> landmarks(double t_s) const override {
    const Motion mo = motion(t_s);
    std::vector<LandmarkTruth> out;
    for (std::size_t i = 0; i < landmarks_.size(); ++i) {
      const cv::Point2d& m = landmarks_[i];
      LandmarkTruth l;
      l.id = static_cast<int>(i);
      const cv::Point2d s = deform(m.x, m.y, mo);
      const cv::Vec3d p = mo.centre + s.x * e1_ + s.y * e2_;
      l.p_mm = cv::Point3d(p[0], p[1], p[2]);
      l.left_px = model_.project_left(l.p_mm);
      l.right_px = model_.project_right(l.p_mm);
      l.in_stiff_patch = patch_a_.value(m.x) * patch_b_.value(m.y) > 0.5;
      out.push_back(l);
    }
    return out;
  }

  void render_clean(double t_s, SourceId eye, cv::Mat& bgr) const override {
    const cv::Mat& tex = texture();
    const Motion mo = motion(t_s);
    // Inverse map on a coarse grid: pixel -> ray hit on the plane -> surface coords -> material.
    const int gw = (model_.width + kGridStep - 1) / kGridStep + 1, gh = (model_.height + kGridStep - 1) / kGridStep + 1;
    thread_local cv::Mat coarse, map;
    coarse.create(gh, gw, CV_32FC2);
    const cv::Vec3d c = eye_centre_mm(model_, eye);
    for (int gy = 0; gy < gh; ++gy) {
      for (int gx = 0; gx < gw; ++gx) {
        const cv::Vec3d dir((gx * kGridStep - model_.cx) / model_.fx, (gy * kGridStep - model_.cy) / model_.fy, 1.0);
        const double s = normal_.dot(mo.centre - c) / normal_.dot(dir);
        const cv::Vec3d hit = c + s * dir - mo.centre;
        const cv::Point2d mat = undeform(hit.dot(e1_), hit.dot(e2_), mo);
        coarse.at<cv::Vec2f>(gy, gx) = cv::Vec2f(static_cast<float>((mat.x + kTexHalfA) * kTexTpm),
                                                 static_cast<float>((mat.y + kTexHalfB) * kTexTpm));
      }
    }
    map.create(model_.height, model_.width, CV_32FC2);
    const float inv = 1.0f / kGridStep;
    for (int y = 0; y < model_.height; ++y) {
      const int gy = y / kGridStep;
      const float fy = (y - gy * kGridStep) * inv;
      const cv::Vec2f* r0 = coarse.ptr<cv::Vec2f>(gy);
      const cv::Vec2f* r1 = coarse.ptr<cv::Vec2f>(gy + 1);
      cv::Vec2f* out = map.ptr<cv::Vec2f>(y);
      for (int x = 0; x < model_.width; ++x) {
        const int gx = x / kGridStep;
        const float fx = (x - gx * kGridStep) * inv;
        out[x] = (r0[gx] * (1 - fx) + r0[gx + 1] * fx) * (1 - fy) + (r1[gx] * (1 - fx) + r1[gx + 1] * fx) * fy;
      }
    }
    cv::remap(tex, bgr, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  }

 private:
  struct Motion {
    cv::Vec3d centre;      // plane origin at t
    double shift_a = 0, shift_b = 0;  // rigid in-plane translation (mm)
    double strain_a = 0, strain_b = 0;
  };

  Motion motion(double t_s) const {
    // Respiration: raised cosine plus a second harmonic (quasi-periodic); heart: a sinusoid.
    const double w = 2 * M_PI * f_resp_hz_ * t_s;
    const double resp = 0.5 * (1 - std::cos(w)) + 0.12 * std::sin(2 * w + phase2_);
    const double card = std::sin(2 * M_PI * f_card_hz_ * t_s + phase_card_);
    Motion m;
    m.centre = centre_ + (2.0 * resp + 0.3 * card) * normal_;  // inflation brings it nearer
    m.shift_a = 2.2 * resp + 0.35 * card;
    m.shift_b = 3.0 * resp + 0.45 * card;
    m.strain_a = 0.06 * resp + 0.008 * card;
    m.strain_b = 0.04 * resp + 0.006 * card;
    return m;
  }

  // Material (a, b) -> surface coordinates: rigid shift plus a stretch whose local strain is
  // strain * (1 + gamma * other coordinate) outside the patch and a third of it inside.
  cv::Point2d deform(double a, double b, const Motion& m) const {
    const double k = (kDamping - 1.0) / kDamping;
    const double ua = m.strain_a * (1 + 0.012 * b) * (a - k * patch_b_.value(b) * patch_a_.integral(a));
    const double ub = m.strain_b * (1 + 0.010 * a) * (b - k * patch_a_.value(a) * patch_b_.integral(b));
    return {a + ua + m.shift_a, b + ub + m.shift_b};
  }

  // Inverse of deform by fixed-point iteration (the displacement gradient is small: contraction).
  cv::Point2d undeform(double p, double q, const Motion& m) const {
    cv::Point2d x(p - m.shift_a, q - m.shift_b);
    for (int it = 0; it < 6; ++it) {
      const cv::Point2d d = deform(x.x, x.y, m);
      x += cv::Point2d(p - d.x, q - d.y);
    }
    return x;
  }

  const cv::Mat& texture() const {
    std::call_once(once_, [this] {
      texture_ = lung_texture(cv::Size(static_cast<int>(2 * kTexHalfA * kTexTpm) + 1, static_cast<int>(2 * kTexHalfB * kTexTpm) + 1),
                              kTexTpm, stream_key(options_.seed, RngStream::LungTexture));
    });
    return texture_;
  }

  SimRigOptions options_;
  StereoModel model_;
  double f_resp_hz_ = 0.25, f_card_hz_ = 1.6, phase2_ = 0, phase_card_ = 0;
  cv::Vec3d centre_, e1_, e2_, normal_;
  SmoothBox patch_a_, patch_b_;
  std::vector<cv::Point2d> landmarks_;  // material coordinates (mm)
  mutable std::once_flag once_;
  mutable cv::Mat texture_;
};

}  // namespace

Result<std::unique_ptr<Scene>> make_lung_scene(const SimRigOptions& options, const StereoModel& model) {
  return Result<std::unique_ptr<Scene>>(std::unique_ptr<Scene>(new LungScene(options, model)));
}

}  // namespace palpation::hal::sim
