#pragma once
// Synthetic palpation sessions with known truth, for the stiffness tests and benchmark.
// A tilted tissue plane seen by a pinhole camera; presses along the plane normal on a jittered
// grid of image points; force from the Hunt-Crossley law (eq. 2.19) with K from an inclusion
// mask (oval, arbitrary, several lumps or none); operator peak error, force and position noise.
// Header-only test support (not part of the library).

#include <stiffness/palpation_log.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace palpation::stiffness::synthetic {

enum class Shape { Oval, Arbitrary, Multi, None };
inline const char* to_string(Shape s) {
  switch (s) {
    case Shape::Oval: return "oval";
    case Shape::Arbitrary: return "arbitrary";
    case Shape::Multi: return "multi";
    case Shape::None: return "none";
  }
  return "?";
}

struct Options {
  Shape shape = Shape::Oval;
  unsigned seed = 1;
  cv::Size image{640, 480};
  cv::Rect2d area{120, 90, 400, 300};  // palpated area on the image
  int cols = 6, rows = 5;               // press grid (jittered)
  double jitter_fraction = 0.2;         // of the grid spacing
  double soft_k = 0.25, stiff_k = 0.72; // HC K, N / mm^n (simulator defaults)
  double hc_n = 1.5;
  double lambda_ratio = 0.05;           // lambda = ratio * K
  double tissue_cv = 0.03;              // point-to-point K variability
  double edge_blur_px = 3.0;            // K blends across the inclusion edge over this
  double target_force_n = 8.0;
  double operator_error_n = 1.0;        // uniform +/-
  double load_s_min = 0.9, load_s_max = 1.2;    // loading time per press, uniform
  double unload_s_min = 0.5, unload_s_max = 0.7;
  double force_noise_n = 0.05;
  double position_noise_mm = 0.03;
  double pixel_noise_px = 0.2;
  double baseline_n = 0.3;              // untared sensor offset
  double rate_hz = 500.0;
  double plane_tilt_deg = 25.0;         // plane normal vs camera axis
  double distance_mm = 120.0;
  double focal_px = 800.0;
  std::vector<double> peak_override_n;  // per press (NaN = normal), e.g. a weak press
  int double_press_index = -1;          // this press relaxes half-way and presses again
};

struct PressTruth {
  cv::Point2d contact_px;
  double k = 0, n = 0, lambda = 0;
  double peak_force_n = 0;
  double d_max_mm = 0;          // maximum indentation
  double depth_at_target_mm = std::nan("");
  bool stiff = false;           // contact pixel inside the inclusion
  double t_contact_s = 0;
};

struct Session {
  PalpationLog log;
  std::vector<PressTruth> presses;
  cv::Mat mask;                 // CV_8U, 255 inside the inclusion(s)
  cv::Vec3d normal_in;          // pressing direction
  int lumps = 0;
};

inline cv::Mat make_mask(const Options& o, std::mt19937& rng) {
  cv::Mat m = cv::Mat::zeros(o.image, CV_8U);
  std::uniform_real_distribution<double> u(0, 1);
  const cv::Point2d c0(o.area.x + o.area.width * (0.35 + 0.3 * u(rng)), o.area.y + o.area.height * (0.35 + 0.3 * u(rng)));
  switch (o.shape) {
    case Shape::Oval: {
      const cv::Size2d ax(o.area.width * (0.18 + 0.07 * u(rng)), o.area.height * (0.17 + 0.07 * u(rng)));
      cv::ellipse(m, cv::RotatedRect(cv::Point2f(c0), cv::Size2f(2 * ax.width, 2 * ax.height), static_cast<float>(180 * u(rng))), 255, -1);
      break;
    }
    case Shape::Arbitrary: {
      const double r0 = std::min(o.area.width, o.area.height) * 0.24;
      const double a = 6.28 * u(rng), b = 6.28 * u(rng), c = 6.28 * u(rng);
      std::vector<cv::Point> poly;
      for (int i = 0; i < 90; ++i) {
        const double t = 2 * CV_PI * i / 90;
        const double r = r0 * (1 + 0.3 * std::sin(2 * t + a) + 0.15 * std::sin(3 * t + b) + 0.08 * std::cos(5 * t + c));
        poly.emplace_back(cvRound(c0.x + 1.2 * r * std::cos(t)), cvRound(c0.y + r * std::sin(t)));
      }
      cv::fillPoly(m, std::vector<std::vector<cv::Point>>{poly}, 255);
      break;
    }
    case Shape::Multi: {
      const double r = std::min(o.area.width, o.area.height) * (0.14 + 0.03 * u(rng));
      const double cy1 = o.area.y + o.area.height * (0.3 + 0.4 * u(rng));
      const double cy2 = o.area.y + o.area.height * (0.3 + 0.4 * u(rng));
      cv::circle(m, cv::Point(cvRound(o.area.x + o.area.width * 0.22), cvRound(cy1)), cvRound(r), 255, -1);
      cv::circle(m, cv::Point(cvRound(o.area.x + o.area.width * 0.78), cvRound(cy2)), cvRound(r), 255, -1);
      break;
    }
    case Shape::None: break;
  }
  return m;
}

inline Session generate(const Options& o) {
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  Session s;
  s.mask = make_mask(o, rng);
  s.lumps = o.shape == Shape::Multi ? 2 : (o.shape == Shape::None ? 0 : 1);
  cv::Mat soft_mask;
  s.mask.convertTo(soft_mask, CV_32F, 1.0 / 255);
  if (o.edge_blur_px > 0) cv::GaussianBlur(soft_mask, soft_mask, cv::Size(0, 0), o.edge_blur_px);

  const double tilt = o.plane_tilt_deg * CV_PI / 180, phi = 2 * CV_PI * u(rng);
  s.normal_in = cv::Vec3d(std::sin(tilt) * std::cos(phi), std::sin(tilt) * std::sin(phi), std::cos(tilt));
  const cv::Vec3d p0(0, 0, o.distance_mm);
  const double cx = o.image.width / 2.0, cy = o.image.height / 2.0;
  auto backproject = [&](cv::Point2d px) {
    const cv::Vec3d r((px.x - cx) / o.focal_px, (px.y - cy) / o.focal_px, 1.0);
    return r * (p0.dot(s.normal_in) / r.dot(s.normal_in));
  };
  auto project = [&](const cv::Vec3d& p) { return cv::Point2d(o.focal_px * p[0] / p[2] + cx, o.focal_px * p[1] / p[2] + cy); };

  const double dt = 1.0 / o.rate_hz;
  double t = 0;
  auto emit = [&](const cv::Vec3d& p, double f) {
    s.log.time_s.push_back(t);
    s.log.force_n.push_back(f + o.baseline_n + o.force_noise_n * g(rng));
    s.log.tool_mm.emplace_back(p[0] + o.position_noise_mm * g(rng), p[1] + o.position_noise_mm * g(rng),
                               p[2] + o.position_noise_mm * g(rng));
    const cv::Point2d q = project(p);
    s.log.image_px.emplace_back(q.x + o.pixel_noise_px * g(rng), q.y + o.pixel_noise_px * g(rng));
    t += dt;
  };
  const double lift_mm = 4.0;
  // start at rest above the first point
  const double sx = o.area.width / std::max(o.cols - 1, 1), sy = o.area.height / std::max(o.rows - 1, 1);
  int idx = 0;
  for (int r = 0; r < o.rows; ++r)
    for (int c = 0; c < o.cols; ++c, ++idx) {
      const cv::Point2d px(o.area.x + c * sx + o.jitter_fraction * sx * (2 * u(rng) - 1),
                           o.area.y + r * sy + o.jitter_fraction * sy * (2 * u(rng) - 1));
      const cv::Vec3d contact = backproject(px);
      PressTruth pt;
      pt.contact_px = px;
      const int ix = std::clamp(cvRound(px.x), 0, o.image.width - 1), iy = std::clamp(cvRound(px.y), 0, o.image.height - 1);
      pt.stiff = s.mask.at<uchar>(iy, ix) > 127;
      const double blend = soft_mask.at<float>(iy, ix);
      pt.k = (o.soft_k + (o.stiff_k - o.soft_k) * blend) * std::exp(o.tissue_cv * g(rng));
      pt.n = o.hc_n;
      pt.lambda = o.lambda_ratio * pt.k;
      double peak = o.target_force_n + o.operator_error_n * (2 * u(rng) - 1);
      if (static_cast<std::size_t>(idx) < o.peak_override_n.size() && std::isfinite(o.peak_override_n[static_cast<std::size_t>(idx)]))
        peak = o.peak_override_n[static_cast<std::size_t>(idx)];
      const double tl = o.load_s_min + (o.load_s_max - o.load_s_min) * u(rng);
      const double tu = o.unload_s_min + (o.unload_s_max - o.unload_s_min) * u(rng);
      auto xdot_load = [&](double xm, double tt) { return xm * 0.5 * CV_PI / tl * std::sin(CV_PI * tt / tl); };
      auto x_load = [&](double xm, double tt) { return xm * 0.5 * (1 - std::cos(CV_PI * tt / tl)); };
      auto f_hc = [&](double x, double xd) { return x > 0 ? std::max(0.0, pt.k * std::pow(x, pt.n) + pt.lambda * std::pow(x, pt.n) * xd) : 0.0; };
      auto max_load_force = [&](double xm) {
        double m = 0;
        for (double tt = 0; tt <= tl; tt += dt) m = std::max(m, f_hc(x_load(xm, tt), xdot_load(xm, tt)));
        return m;
      };
      double lo = 0, hi = 40;  // x_max giving the wanted peak (bisection)
      for (int it = 0; it < 50; ++it) {
        const double mid = 0.5 * (lo + hi);
        (max_load_force(mid) < peak ? lo : hi) = mid;
      }
      const double xm = 0.5 * (lo + hi);
      // approach from above, along the normal
      const double ta = 0.3, rest = 0.35 + 0.2 * u(rng);
      for (double tt = 0; tt < rest; tt += dt) emit(contact - s.normal_in * lift_mm, 0);
      for (double tt = 0; tt < ta; tt += dt) emit(contact - s.normal_in * (lift_mm * (1 - tt / ta)), 0);
      pt.t_contact_s = t;
      double fpk = -1;
      bool crossed = false;
      double prev_f = 0, prev_x = 0;
      const bool dbl = idx == o.double_press_index;
      for (double tt = 0; tt <= tl; tt += dt) {
        double x = x_load(xm, tt), xd = xdot_load(xm, tt);
        if (dbl && tt > 0.5 * tl && tt < 0.8 * tl) {  // relax to 40% depth and come back
          const double w = std::sin(CV_PI * (tt - 0.5 * tl) / (0.3 * tl));
          x *= 1 - 0.45 * w;
          xd = 0;
        }
        const double f = f_hc(x, xd);
        fpk = std::max(fpk, f);
        pt.d_max_mm = std::max(pt.d_max_mm, x);
        if (!crossed && f >= o.target_force_n) {
          crossed = true;
          pt.depth_at_target_mm = prev_x + (o.target_force_n - prev_f) / (f - prev_f) * (x - prev_x);
        }
        prev_f = f;
        prev_x = x;
        emit(contact + s.normal_in * x, f);
      }
      pt.peak_force_n = fpk;
      for (double tt = dt; tt <= tu; tt += dt) {
        const double x = xm * 0.5 * (1 + std::cos(CV_PI * tt / tu));
        const double xd = -xm * 0.5 * CV_PI / tu * std::sin(CV_PI * tt / tu);
        emit(contact + s.normal_in * x, f_hc(x, xd));
      }
      for (double tt = 0; tt < ta; tt += dt) emit(contact - s.normal_in * (lift_mm * tt / ta), 0);
      s.presses.push_back(pt);
    }
  for (double tt = 0; tt < 0.4; tt += dt) emit(backproject(s.presses.back().contact_px) - s.normal_in * lift_mm, 0);
  return s;
}

// A re-touch: a half-sine force bump of `peak_n` over `duration_s` starting at `start_s`, as
// when the viscous tissue catches up for a moment with a tool retracting fast (the position
// is left as it is: the tool is about still at the end of the unloading).
inline PalpationLog with_force_bump(PalpationLog log, double start_s, double peak_n, double duration_s) {
  for (std::size_t i = 0; i < log.size(); ++i) {
    const double f = (log.time_s[i] - start_s) / duration_s;
    if (f > 0 && f < 1) log.force_n[i] += peak_n * std::sin(CV_PI * f);
  }
  return log;
}

}  // namespace palpation::stiffness::synthetic
