#include "sim/phantom_scene.h"

#include "sim/counter_rng.h"
#include "sim/textures.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace palpation::hal::sim {

namespace {

// Palpated region on the plane (mm): covers the inclusion and healthy tissue around it and
// keeps the apparent tool scale within about 0.8-1.3 of the first frame.
constexpr double kHalfU = 12.0;
constexpr double kHalfV = 7.0;

// Tool exit (SimRigOptions::tool_exit): phase durations (s) and how far outside both images
// the tracked point goes (px: its 64 px template area then lies at least 64 px beyond the border).
constexpr double kExitLeaveS = 0.3;
constexpr double kExitEnterS = 0.5;
constexpr double kExitHoldS = 0.5;
constexpr double kExitBlendS = 1.0;
constexpr double kExitOutsidePx = 96.0;

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3.0 - 2.0 * x);
}

cv::Matx33d rot_x(double a) { return {1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a)}; }
cv::Matx33d rot_y(double a) { return {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)}; }

}  // namespace

// ---- Hunt-Crossley press ----------------------------------------------------------------

namespace {

// 1 - tau of the force maximum during loading: maximises (1 - s^2)^n (1 + c s) over s in [0, 1]
// with c = 2 lambda A / (K T); from d/ds = 0: c (1 + 2n) s^2 + 2 n s - c = 0.
double peak_s(double c, double n) {
  if (c <= 1e-12) return 0.0;
  return (-n + std::sqrt(n * n + c * c * (1.0 + 2.0 * n))) / (c * (1.0 + 2.0 * n));
}

}  // namespace

HcPress HcPress::solve(double k, double n, double lambda, double target_n, double load_s, double unload_s) {
  HcPress p;
  p.k = k;
  p.n = n;
  p.lambda = lambda;
  p.load_s = load_s;
  p.unload_s = unload_s;
  if (target_n <= 0 || k <= 0) return p;
  // Peak force grows monotonically with A: bisection.
  double lo = 0.0, hi = 1.0;
  const auto peak_of = [&](double a) {
    HcPress q = p;
    q.amplitude_mm = a;
    q.s_peak = peak_s(2.0 * lambda * a / (k * load_s), n);
    return q.peak_force_n();
  };
  while (peak_of(hi) < target_n && hi < 1e4) hi *= 2.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (peak_of(mid) < target_n ? lo : hi) = mid;
  }
  p.amplitude_mm = 0.5 * (lo + hi);
  p.s_peak = peak_s(2.0 * lambda * p.amplitude_mm / (k * load_s), n);
  return p;
}

double HcPress::peak_force_n() const {
  double x, xdot, f;
  state(peak_time_s(), x, xdot, f);
  return f;
}

void HcPress::state(double t_s, double& x_mm, double& xdot_mm_s, double& force_n) const {
  x_mm = 0.0;
  xdot_mm_s = 0.0;
  force_n = 0.0;
  if (t_s < 0.0 || t_s > load_s + unload_s) return;
  if (t_s <= load_s) {
    const double s = 1.0 - t_s / load_s;
    x_mm = amplitude_mm * (1.0 - s * s);
    xdot_mm_s = 2.0 * amplitude_mm * s / load_s;
  } else {
    const double tau = (t_s - load_s) / unload_s;
    x_mm = 0.5 * amplitude_mm * (1.0 + std::cos(M_PI * tau));
    xdot_mm_s = -0.5 * amplitude_mm * M_PI * std::sin(M_PI * tau) / unload_s;
  }
  const double xn = std::pow(std::max(0.0, x_mm), n);
  // eq. 2.19; the tissue cannot pull the tool: a quick release leaves the surface (F = 0).
  force_n = std::max(0.0, k * xn + lambda * xn * xdot_mm_s);
}

// ---- scene -----------------------------------------------------------------------------

PhantomScene::PhantomScene(const SimRigOptions& options, const StereoModel& model)
    : options_(options),
      model_(model),
      field_(options.tumor, stream_key(options.seed, RngStream::Inclusion), kHalfU, kHalfV) {}

Result<std::unique_ptr<PhantomScene>> PhantomScene::create(const SimRigOptions& options, const StereoModel& model) {
  std::unique_ptr<PhantomScene> s(new PhantomScene(options, model));

  // Plane ~50 mm away, normal 28.5 deg off the optical axis (tilted about X by 25 deg, Y by 14 deg).
  const cv::Matx33d r = rot_y(14.0 * M_PI / 180.0) * rot_x(-25.0 * M_PI / 180.0);
  s->centre_ = cv::Vec3d(1.0, 0.5, 50.0);
  s->e1_ = r * cv::Vec3d(1, 0, 0);
  s->e2_ = r * cv::Vec3d(0, 1, 0);
  s->normal_ = r * cv::Vec3d(0, 0, -1);

  // Press count and timing. A variable operator draws each press's loading and unloading times
  // (and its tissue's n, lambda and depth factor) from a stream of its own, so that the press
  // positions and peak errors of a seed are the same with and without variability.
  KeyedSequence rnd(stream_key(options.seed, RngStream::PressScript));
  KeyedSequence vary(stream_key(options.seed, RngStream::PressVariability));
  const OperatorVariability& var = options.variability;
  const double usable_s = options.seconds - s->lead_in_s_;
  int n = options.presses;
  if (n < 0) return Result<std::unique_ptr<PhantomScene>>::failure("presses must be >= 0, got " + std::to_string(n));
  // Per-press timings: drawn up front for as many presses as could possibly fit.
  std::vector<PressTiming> timings;
  const auto draw_timing = [&] {
    PressTiming t = s->timing_;
    if (var.enabled) {
      t.load_s = vary.uniform(var.load_s_min, var.load_s_max);
      t.unload_s = vary.uniform(var.unload_s_min, var.unload_s_max);
    }
    return t;
  };
  if (n == 0) {
    double used = 0.0;
    for (;;) {
      PressTiming t = draw_timing();
      if (used + t.period_s() > usable_s + 1e-9) break;
      used += t.period_s();
      timings.push_back(t);
    }
    n = static_cast<int>(timings.size());
  } else {
    double needed = 0.0;
    for (int i = 0; i < n; ++i) {
      timings.push_back(draw_timing());
      needed += timings.back().period_s();
    }
    if (needed > usable_s) {
      const double f = usable_s / needed;
      if (f < 0.6) {
        return Result<std::unique_ptr<PhantomScene>>::failure(
            std::to_string(n) + " presses do not fit in " + std::to_string(options.seconds) + " s (need at least " +
            std::to_string(0.6 * needed + s->lead_in_s_) + " s)");
      }
      for (auto& t : timings) t = t.scaled(f);
    }
  }

  // Jittered grid over the palpated region, visited in serpentine order.
  if (n > 0) {
    const int cols = std::max(1, static_cast<int>(std::ceil(std::sqrt(n * kHalfU / kHalfV))));
    const int rows = (n + cols - 1) / cols;
    const double cu = 2.0 * kHalfU / cols, cv = 2.0 * kHalfV / rows;
    const double rot_max = options.tool_rotation_deg * M_PI / 180.0;
    const double sign0 = rnd.uniform() < 0.5 ? -1.0 : 1.0;
    double t_start = s->lead_in_s_;
    for (int i = 0; i < n; ++i) {
      const int row = i / cols;
      const int col = (row % 2 == 0) ? i % cols : cols - 1 - i % cols;
      PlannedPress p;
      p.u = -kHalfU + (col + 0.5) * cu + rnd.uniform(-0.22, 0.22) * cu;
      p.v = -kHalfV + (row + 0.5) * cv + rnd.uniform(-0.22, 0.22) * cv;
      // First press at 0 (the reference orientation), then alternating sides; the in-plane angle
      // is solved so that the IN-IMAGE rotation is the drawn one (the tilt foreshortens angles).
      const double image_rot = i == 0 ? 0.0 : ((i % 2) ? sign0 : -sign0) * rot_max * rnd.uniform(0.35, 0.95);
      p.theta = i == 0 ? 0.0 : s->plane_angle_for_image_rotation(p.u, p.v, image_rot, s->plan_.front());
      p.target_n = options.target_force_n + rnd.uniform(-options.operator_error_n, options.operator_error_n);
      p.target_n = std::max(0.5, p.target_n);
      p.timing = timings[static_cast<std::size_t>(i)];
      p.t_start_s = t_start;
      t_start += p.timing.period_s();
      p.stiff = s->field_.inside(p.u, p.v);
      double k = s->field_.stiffness(p.u, p.v, options.soft_k, options.stiff_k);
      double hc_n = options.hc_n, lambda_ratio = options.hc_lambda_ratio;
      if (var.enabled) {
        // The tissue's elastic depth at the target force, scattered per point, reached with
        // this point's exponent.
        const double depth_mm = std::pow(options.target_force_n / k, 1.0 / options.hc_n) *
                                vary.uniform(1.0 - var.depth_spread, 1.0 + var.depth_spread);
        hc_n = vary.uniform(var.hc_n_min, var.hc_n_max);
        lambda_ratio = vary.uniform(var.lambda_ratio_min, var.lambda_ratio_max);
        k = options.target_force_n / std::pow(depth_mm, hc_n);
      }
      p.hc = HcPress::solve(k, hc_n, lambda_ratio * k, p.target_n, p.timing.load_s, p.timing.unload_s);
      s->plan_.push_back(p);
    }
  }

  s->texture_size_ = cv::Size(static_cast<int>(72 * s->texels_per_mm_) + 1, static_cast<int>(64 * s->texels_per_mm_) + 1);
  if (options.occlusion) {
    const double start = options.occlusion_start_s >= 0 ? options.occlusion_start_s : 0.4 * options.seconds;
    s->occluder_ = OccluderScript(start, options.occlusion_duration_s);
  }
  if (options.tool_exit) {
    if (Status st = s->plan_exit(); !st) return Result<std::unique_ptr<PhantomScene>>::failure(st.error());
  }
  s->reference_pose_ = s->motion(0.0).pose;
  return Result<std::unique_ptr<PhantomScene>>(std::move(s));
}

Status PhantomScene::plan_exit() {
  const SimRigOptions& o = options_;
  ExitPlan e;
  e.enabled = true;
  e.t0 = o.tool_exit_start_s >= 0 ? o.tool_exit_start_s : 0.4 * o.seconds;
  e.t_out = e.t0 + kExitLeaveS;
  e.t_in = e.t_out + o.tool_exit_duration_s;
  e.t_back = e.t_in + kExitEnterS;
  e.t_blend = e.t_back + kExitHoldS;
  e.t_end = e.t_blend + kExitBlendS;
  // No press while the tool is away: a press whose descent .. lift overlaps the episode is skipped.
  for (PlannedPress& p : plan_) {
    const double a = p.t_start_s + p.timing.travel_s, b = p.t_start_s + p.timing.period_s();
    p.skipped = a < e.t_end && b > e.t0;
  }
  e.leave = script(e.t0).at;

  // Signed distance (px) of the tracked point beyond an image border, in the eye where it is
  // least far out (negative: inside). Borders: 0 left, 1 right, 2 top, 3 bottom.
  const double w1 = model_.width - 1, h1 = model_.height - 1;
  const auto beyond = [&](const Placement& a, int border) {
    const cv::Vec3d t = pose_at(a).tip_mm;
    const cv::Point3d p(t[0], t[1], t[2]);
    const cv::Point2d l = model_.project_left(p), r = model_.project_right(p);
    switch (border) {
      case 0: return -std::max(l.x, r.x);
      case 1: return std::min(l.x, r.x) - w1;
      case 2: return -std::max(l.y, r.y);
      default: return std::min(l.y, r.y) - h1;
    }
  };
  const auto moved = [](Placement a, double du, double dv) {
    a.u += du;
    a.v += dv;
    return a;
  };
  int border = 0;
  for (int b = 1; b < 4; ++b) {
    if (beyond(e.leave, b) > beyond(e.leave, border)) border = b;
  }
  static const char* const names[] = {"left", "right", "top", "bottom"};
  // In the phantom's plane, the direction whose image moves straight across `border` (image row
  // constant for left/right, column constant for top/bottom), and the distance along it that
  // takes the point kExitOutsidePx beyond the border in both eyes.
  const auto exit_shift = [&](const Placement& a, double& du, double& dv) {
    const cv::Vec3d p = pose_at(a).tip_mm;
    const int k = border < 2 ? 1 : 0;  // image coordinate kept constant: y (k = 1) or x (k = 0)
    const double c1 = e1_[k] * p[2] - p[k] * e1_[2], c2 = e2_[k] * p[2] - p[k] * e2_[2];
    const double n = std::hypot(c1, c2);
    double a_dir = c2 / n, b_dir = -c1 / n;
    if (beyond(moved(a, a_dir, b_dir), border) < beyond(a, border)) a_dir = -a_dir, b_dir = -b_dir;
    double hi = 4.0;
    while (beyond(moved(a, hi * a_dir, hi * b_dir), border) < kExitOutsidePx) {
      hi *= 2.0;
      if (hi > 500.0) return false;
    }
    double lo = 0.0;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (beyond(moved(a, mid * a_dir, mid * b_dir), border) < kExitOutsidePx ? lo : hi) = mid;
    }
    du = hi * a_dir;
    dv = hi * b_dir;
    return true;
  };
  if (!exit_shift(e.leave, e.out_du, e.out_dv)) {
    return Status::failure(std::string("tool_exit: the tool cannot leave through the ") + names[border] + " border");
  }

  // Re-entry placement: offset along the plane's line of constant depth (towards the image
  // centre), then moved towards the camera along its line of sight (it stays at the same left
  // pixel, higher above the tissue) until it has the scale, then turned in the plane until it
  // has the in-image rotation, both relative to the leaving pose.
  double iu = -e2_[2], iv = e1_[2];
  {
    const double n = std::hypot(iu, iv);
    iu /= n;
    iv /= n;
    const cv::Vec3d p0 = pose_at(e.leave).tip_mm, p1 = pose_at(moved(e.leave, iu, iv)).tip_mm;
    const cv::Point2d l0 = model_.project_left({p0[0], p0[1], p0[2]}), l1 = model_.project_left({p1[0], p1[1], p1[2]});
    const cv::Point2d towards_centre(model_.cx - l0.x, model_.cy - l0.y);
    if ((l1 - l0).dot(towards_centre) < 0) iu = -iu, iv = -iv;
  }
  e.back = moved(e.leave, o.tool_exit_offset_mm * iu, o.tool_exit_offset_mm * iv);
  const auto det_of = [&](const Placement& a) { return std::abs(cv::determinant(tip_jacobian_left(model_, pose_at(a)))); };
  const auto angle_of = [&](const Placement& a) {
    const cv::Matx22d j = tip_jacobian_left(model_, pose_at(a));
    return std::atan2(j(1, 0), j(0, 0));
  };
  const double det_leave = det_of(e.leave), angle_leave = angle_of(e.leave);
  {
    const cv::Vec3d p = pose_at(e.back).tip_mm;
    e.towards_camera = -p / cv::norm(p);
  }
  exit_.towards_camera = e.towards_camera;  // pose_at(Placement) reads it
  const auto scale_at = [&](double near_mm) {
    Placement a = e.back;
    a.near_mm = near_mm;
    return std::sqrt(det_of(a) / det_leave);
  };
  {
    // From 0.5 mm above the tissue to 60 % of the way to the camera.
    const cv::Vec3d p = pose_at(e.back).tip_mm;
    double lo = (0.5 - e.back.h) / e.towards_camera.dot(normal_), hi = 0.6 * cv::norm(p);
    const double target = o.tool_exit_scale;
    if (!(scale_at(lo) <= target && target <= scale_at(hi))) {
      return Status::failure("tool_exit: tool_exit_scale " + std::to_string(target) + " cannot be reached at the re-entry point (" +
                             std::to_string(scale_at(lo)) + " to " + std::to_string(scale_at(hi)) + ")");
    }
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (scale_at(mid) < target ? lo : hi) = mid;
    }
    e.back.near_mm = 0.5 * (lo + hi);
  }
  {
    const auto rot_at = [&](double theta) {
      Placement a = e.back;
      a.theta = theta;
      return std::remainder(angle_of(a) - angle_leave, 2.0 * M_PI);
    };
    const double target = o.tool_exit_rotation_deg * M_PI / 180.0;
    double lo = e.leave.theta - 1.45, hi = e.leave.theta + 1.45;
    if (!(rot_at(lo) <= target && target <= rot_at(hi))) {
      return Status::failure("tool_exit: tool_exit_rotation_deg " + std::to_string(o.tool_exit_rotation_deg) +
                             " cannot be reached at the re-entry point");
    }
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (rot_at(mid) < target ? lo : hi) = mid;
    }
    e.back.theta = 0.5 * (lo + hi);
  }
  for (int b = 0; b < 4; ++b) {
    if (beyond(e.back, b) > -kVisibleMarginPx) {
      return Status::failure(std::string("tool_exit: the re-entry point is too near the ") + names[b] + " border");
    }
  }
  if (!exit_shift(e.back, e.in_du, e.in_dv)) {
    return Status::failure(std::string("tool_exit: the tool cannot come back through the ") + names[border] + " border");
  }
  exit_ = e;
  return Status::success();
}

double PhantomScene::plane_angle_for_image_rotation(double u, double v, double image_rot_rad,
                                                    const PlannedPress& first) const {
  const auto image_angle = [this](const ToolPose& p) {
    const cv::Matx22d j = tip_jacobian_left(model_, p);
    return std::atan2(j(1, 0), j(0, 0));
  };
  const double ref = image_angle(pose_at(first.u, first.v, 0.0, hover_mm_));
  const auto rot_of = [&](double theta) {
    return std::remainder(image_angle(pose_at(u, v, theta, hover_mm_)) - ref, 2.0 * M_PI);
  };
  // Monotonic in theta over this range: bisection.
  double lo = -1.3, hi = 1.3;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (rot_of(mid) < image_rot_rad ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

const cv::Mat& PhantomScene::texture() const {
  // Texture over the plane, generated once from the seed (the inclusion tinted very faintly).
  std::call_once(texture_once_, [this] {
    // The texture depends on the seed (pattern) and the inclusion shape (its faint tint) only.
    const std::uint64_t noise_key = stream_key(options_.seed, RngStream::PhantomTexture);
    const std::uint64_t cache_key = hash_key(noise_key, static_cast<std::uint64_t>(options_.tumor));
    texture_ = cached_texture(cache_key, [this, noise_key] {
      const InclusionField* field = &field_;
      return phantom_texture(texture_size_, texels_per_mm_, u0_mm_, v0_mm_,
                             [field](double u, double v) { return field->membership(u, v); }, noise_key);
    });
  });
  return *texture_;
}

void PhantomScene::build_truth_maps() const {
  // Ground-truth maps over the left image: the same plane and field as the renderer uses.
  std::call_once(maps_once_, [this] {
    stiffness_left_.create(model_.height, model_.width, CV_32F);
    mask_left_.create(model_.height, model_.width, CV_8U);
    const double u1 = u0_mm_ + (texture_size_.width - 1) / texels_per_mm_;
    const double v1 = v0_mm_ + (texture_size_.height - 1) / texels_per_mm_;
    for (int y = 0; y < model_.height; ++y) {
      float* k = stiffness_left_.ptr<float>(y);
      uchar* m = mask_left_.ptr<uchar>(y);
      for (int x = 0; x < model_.width; ++x) {
        cv::Vec3d hit;
        k[x] = std::numeric_limits<float>::quiet_NaN();
        m[x] = 0;
        if (!intersect_ray_plane(model_, SourceId::Left, {static_cast<double>(x), static_cast<double>(y)}, centre_,
                                 normal_, hit)) {
          continue;
        }
        const double u = (hit - centre_).dot(e1_), v = (hit - centre_).dot(e2_);
        if (u < u0_mm_ || v < v0_mm_ || u > u1 || v > v1) continue;  // off the phantom
        const double member = field_.membership(u, v);
        k[x] = static_cast<float>(options_.soft_k + (options_.stiff_k - options_.soft_k) * member);
        m[x] = member >= 0.5 ? 255 : 0;
      }
    }
  });
}

cv::Mat PhantomScene::stiffness_map_left() const {
  build_truth_maps();
  return stiffness_left_;
}

cv::Mat PhantomScene::inclusion_mask_left() const {
  build_truth_maps();
  return mask_left_;
}

ToolPose PhantomScene::pose_at(double u, double v, double theta, double height_mm) const {
  ToolPose p;
  p.tip_mm = plane_point(u, v) + height_mm * normal_;
  p.axis = std::cos(theta) * e1_ + std::sin(theta) * e2_;  // shaft parallel to the phantom: presses are lateral
  p.lateral = p.axis.cross(normal_);
  return p;
}

ToolPose PhantomScene::pose_at(const Placement& a) const {
  ToolPose p = pose_at(a.u, a.v, a.theta, a.h);
  if (a.near_mm != 0.0) p.tip_mm += a.near_mm * exit_.towards_camera;
  return p;
}

PhantomScene::Motion PhantomScene::script(double t_s) const {
  Motion m;
  const auto place = [&](double u, double v, double theta, double h) {
    m.at = {u, v, theta, h};
    m.pose = pose_at(u, v, theta, h);
  };
  if (plan_.empty()) {
    place(0.0, 0.0, 0.0, hover_mm_);
    return m;
  }
  if (t_s < lead_in_s_) {
    place(plan_[0].u, plan_[0].v, plan_[0].theta, hover_mm_);
    return m;
  }
  // The press whose period holds t: the last one starting at or before it.
  const auto after = std::upper_bound(plan_.begin(), plan_.end(), t_s,
                                      [](double t, const PlannedPress& q) { return t < q.t_start_s; });
  const int i = static_cast<int>(after - plan_.begin()) - 1;
  const PlannedPress& last = plan_.back();
  if (t_s >= last.t_start_s + last.timing.period_s()) {
    place(last.u, last.v, last.theta, hover_mm_);
    return m;
  }
  const PlannedPress& p = plan_[static_cast<std::size_t>(i)];
  const PressTiming& T = p.timing;
  const PlannedPress& prev = plan_[static_cast<std::size_t>(std::max(0, i - 1))];
  double tau = t_s - p.t_start_s;
  if (tau < T.travel_s) {
    const double f = tau / T.travel_s;
    const double sig = smoothstep(f);
    const double u = prev.u + (p.u - prev.u) * sig;
    const double v = prev.v + (p.v - prev.v) * sig;
    const double th = prev.theta + (p.theta - prev.theta) * sig;
    place(u, v, th, hover_mm_ + arc_mm_ * std::sin(M_PI * f));
    return m;
  }
  if (p.skipped) {  // the tool is away (tool exit): it hovers over this point instead of pressing
    place(p.u, p.v, p.theta, hover_mm_);
    return m;
  }
  tau -= T.travel_s;
  if (tau < T.descend_s) {
    place(p.u, p.v, p.theta, hover_mm_ * (1.0 - smoothstep(tau / T.descend_s)));
    return m;
  }
  tau -= T.descend_s;
  if (tau < p.hc.contact_duration_s()) {
    double xdot;
    p.hc.state(tau, m.x_mm, xdot, m.force_n);
    m.press = i;
    place(p.u, p.v, p.theta, -m.x_mm);  // pressing along the plane normal, into the tissue
    return m;
  }
  tau -= p.hc.contact_duration_s();
  place(p.u, p.v, p.theta, hover_mm_ * smoothstep(tau / T.lift_s));
  return m;
}

PhantomScene::Motion PhantomScene::motion(double t_s) const {
  Motion m = script(t_s);
  const ExitPlan& e = exit_;
  if (!e.enabled || t_s < e.t0 || t_s >= e.t_end) return m;
  // The tool exit overrides the script (never in contact then: those presses are skipped).
  const auto moved = [](Placement a, double du, double dv, double f) {
    a.u += f * du;
    a.v += f * dv;
    return a;
  };
  const auto blend = [](const Placement& a, const Placement& b, double f) {
    return Placement{a.u + (b.u - a.u) * f, a.v + (b.v - a.v) * f, a.theta + (b.theta - a.theta) * f,
                     a.h + (b.h - a.h) * f, a.near_mm + (b.near_mm - a.near_mm) * f};
  };
  Placement a;
  if (t_s < e.t_out) {  // withdrawal through the nearest border
    a = moved(e.leave, e.out_du, e.out_dv, smoothstep((t_s - e.t0) / (e.t_out - e.t0)));
  } else if (t_s < e.t_in) {  // outside both images: the point stays beyond the same border
    a = blend(moved(e.leave, e.out_du, e.out_dv, 1.0), moved(e.back, e.in_du, e.in_dv, 1.0),
              smoothstep((t_s - e.t_out) / (e.t_in - e.t_out)));
  } else if (t_s < e.t_back) {  // re-entry, already at the new pose
    a = moved(e.back, e.in_du, e.in_dv, 1.0 - smoothstep((t_s - e.t_in) / (e.t_back - e.t_in)));
  } else if (t_s < e.t_blend) {
    a = e.back;
  } else {  // back into the script
    a = blend(e.back, m.at, smoothstep((t_s - e.t_blend) / (e.t_end - e.t_blend)));
  }
  m.at = a;
  m.pose = pose_at(a);
  m.x_mm = 0.0;
  m.force_n = 0.0;
  m.press = -1;
  return m;
}

void PhantomScene::render_clean(double t_s, SourceId eye, cv::Mat& bgr) const {
  bgr.create(model_.height, model_.width, CV_8UC3);
  PlanarPose plane;
  plane.origin_mm = plane_point(u0_mm_, v0_mm_);
  plane.step_u_mm = e1_ / texels_per_mm_;
  plane.step_v_mm = e2_ / texels_per_mm_;
  draw_opaque_layer(texture(), texel_to_image(model_, eye, plane), cv::Scalar(38, 40, 44), bgr);
  const Motion m = motion(t_s);
  if (m.press >= 0 && m.x_mm > 0) shade_indentation(plan_[static_cast<std::size_t>(m.press)], m.x_mm, eye, bgr);
  draw_tool(model_, eye, needle_driver_sprites(), m.pose, bgr);
  ToolPose occ;
  if (occluder_.pose(t_s, model_, m.pose.tip_mm, occ)) occluder_.draw(model_, eye, occ, bgr);
}

void PhantomScene::shade_indentation(const PlannedPress& p, double x_mm, SourceId eye, cv::Mat& bgr) const {
  // The silicone around the tool sinks into a dimple: its walls turn away from the light. The
  // geometry is not re-rendered (the truth refers to the undeformed surface); only the shading
  // darkens, by up to 22 % at 8 mm, over a Gaussian of 5 mm on the plane.
  const double sigma_mm = 5.0, depth = std::min(1.0, x_mm / 8.0) * 0.22;
  const cv::Vec3d c = plane_point(p.u, p.v);
  const cv::Point2d cp = project(model_, eye, c);
  const double r_px = 3.2 * sigma_mm * model_.fx / c[2];
  const cv::Rect roi = cv::Rect(cvFloor(cp.x - r_px), cvFloor(cp.y - r_px), cvCeil(2 * r_px) + 1, cvCeil(2 * r_px) + 1) &
                       cv::Rect(0, 0, bgr.cols, bgr.rows);
  // Gain as a function of (r / sigma)^2 from a table: exp per pixel is the expensive part.
  constexpr int kLut = 1024;
  constexpr double kR2Max = 3.2 * 3.2;
  static const std::vector<float> gauss = [] {
    std::vector<float> g(kLut + 1);
    for (int i = 0; i <= kLut; ++i) g[static_cast<std::size_t>(i)] = static_cast<float>(std::exp(-0.5 * kR2Max * i / kLut));
    return g;
  }();
  const cv::Vec3d eye_c = eye_centre_mm(model_, eye);
  const double plane_d = normal_.dot(centre_ - eye_c);
  const double inv_s2 = 1.0 / (sigma_mm * sigma_mm);
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    const double dy = (y - model_.cy) / model_.fy;
    for (int xx = roi.x; xx < roi.x + roi.width; ++xx) {
      const cv::Vec3d dir((xx - model_.cx) / model_.fx, dy, 1.0);
      const cv::Vec3d hit = eye_c + (plane_d / normal_.dot(dir)) * dir;  // ray meets the phantom plane
      const double q = cv::norm(hit - c, cv::NORM_L2SQR) * inv_s2;
      if (q >= kR2Max) continue;
      const float k = 1.0f - static_cast<float>(depth) * gauss[static_cast<std::size_t>(q * (kLut / kR2Max))];
      for (int ch = 0; ch < 3; ++ch) row[xx][ch] = cv::saturate_cast<uchar>(row[xx][ch] * k);
    }
  }
}

ToolTruth PhantomScene::tool_truth(double t_s) const {
  const Motion m = motion(t_s);
  ToolTruth t = tool_truth_from_pose(model_, m.pose, reference_pose_);
  ToolPose occ;
  if (occluder_.pose(t_s, model_, m.pose.tip_mm, occ) &&
      (occluder_.covers(model_, SourceId::Left, occ, m.pose.tip_mm) ||
       occluder_.covers(model_, SourceId::Right, occ, m.pose.tip_mm))) {
    t.visible = false;
  }
  t.in_contact = m.x_mm > 0.0;
  t.press_index = m.press;
  t.indentation_mm = m.x_mm;
  t.force_n = m.force_n;
  return t;
}

double PhantomScene::contact_force_n(double t_s) const { return motion(t_s).force_n; }

std::vector<PressTruth> PhantomScene::presses() const {
  std::vector<PressTruth> out;
  for (std::size_t i = 0; i < plan_.size(); ++i) {
    const PlannedPress& p = plan_[i];
    if (p.skipped) continue;  // the tool was away (tool exit)
    PressTruth t;
    t.index = static_cast<int>(i);
    const cv::Vec3d c = plane_point(p.u, p.v);
    t.contact_mm = cv::Point3d(c[0], c[1], c[2]);
    t.contact_left_px = model_.project_left(t.contact_mm);
    t.t_contact_s = p.t_start_s + p.timing.travel_s + p.timing.descend_s;
    t.t_peak_s = t.t_contact_s + p.hc.peak_time_s();
    t.t_release_s = t.t_contact_s + p.hc.contact_duration_s();
    t.peak_force_n = p.hc.peak_force_n();
    t.d_max_mm = p.hc.peak_indentation_mm();
    t.max_indentation_mm = p.hc.amplitude_mm;
    t.hc_k = p.hc.k;
    t.hc_n = p.hc.n;
    t.hc_lambda = p.hc.lambda;
    t.load_s = p.hc.load_s;
    t.unload_s = p.hc.unload_s;
    t.elastic_depth_at_target_mm = std::pow(options_.target_force_n / p.hc.k, 1.0 / p.hc.n);
    t.stiff = p.stiff;
    out.push_back(t);
  }
  return out;
}

}  // namespace palpation::hal::sim
