#include "tracking/tool_tip_tracker.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>
#include <sstream>

namespace palpation::tracking {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

const char* to_string(TrackStatus s) {
  switch (s) {
    case TrackStatus::ok: return "ok";
    case TrackStatus::lost: return "lost";
    case TrackStatus::reacquired: return "reacquired";
  }
  return "lost";
}

const char* to_string(LossReason r) {
  switch (r) {
    case LossReason::none: return "none";
    case LossReason::low_score: return "low_score";
    case LossReason::implausible_jump: return "implausible_jump";
    case LossReason::stereo_inconsistent: return "stereo_inconsistent";
    case LossReason::left_image: return "left_image";
    case LossReason::low_texture: return "low_texture";
    case LossReason::specular: return "specular";
    case LossReason::bad_transform: return "bad_transform";
    case LossReason::bad_depth: return "bad_depth";
  }
  return "none";
}

const char* TrackTimings::name(int step) {
  static const char* names[count] = {"windows+checks", "log-polar (s, theta)", "apparent disparity (PC)",
                                     "warp reference",  "gradient windows",     "NCC + subpixel",
                                     "alignment (refinement)", "Kalman + 3-D"};
  return step >= 0 && step < count ? names[step] : "?";
}

ToolTipTracker::ToolTipTracker(const ToolTipTrackerOptions& options)
    : options_(options),
      gradient_(options.gradient),
      disparity_correlator_(cv::Size(options.template_size, options.template_size), options.disparity_correlation),
      kalman_([&] {
        DisparityKalmanOptions k = options.kalman;
        if (options.refine_alignment || options.refine_stereo_reference)
          k.apparent_disparity_sigma_px = options.refined_apparent_disparity_sigma_px;
        return k;
      }()) {
  options_.log_polar.template_size = options.template_size;
  options_.alignment.template_size = options.template_size;
  options_.stereo_alignment.template_size = options.template_size;
  for (Side* side : {&left_, &right_}) {
    side->log_polar = LogPolarRegistration(options_.log_polar);
    side->aligner = SimilarityAligner(options_.alignment);
    side->template_gradient.create(options.template_size, options.template_size, CV_32F);
    side->template_mask.create(options.template_size, options.template_size, CV_32F);
    const int w = options.template_size + 2 * std::max(options.search_margin_px, options.reacquire_margin_px);
    side->window_gradient.create(w, w, CV_32F);
    side->surface.create(w, w, CV_32F);
  }
}

void ToolTipTracker::step_done(TrackTimings::Step step) {
  if (!profiling_clock_) return;
  const double now = profiling_clock_->now_s();
  timings_.ms[step] += 1e3 * (now - step_start_s_);
  step_start_s_ = now;
}

cv::Rect ToolTipTracker::template_rect(cv::Point2d centre) const {
  const int n = options_.template_size;
  return cv::Rect(cvRound(centre.x - (n - 1) / 2.0), cvRound(centre.y - (n - 1) / 2.0), n, n);
}

cv::Rect ToolTipTracker::window_around(cv::Point2d centre, int margin_x, int margin_y, cv::Size image,
                                       bool require_template) const {
  const cv::Rect image_rect(0, 0, image.width, image.height);
  const cv::Rect t = template_rect(centre);
  if (!std::isfinite(centre.x) || !std::isfinite(centre.y)) return {};
  if (require_template && (t & image_rect) != t) return {};
  const cv::Rect w = cv::Rect(t.x - margin_x, t.y - margin_y, t.width + 2 * margin_x, t.height + 2 * margin_y) & image_rect;
  if (w.width < t.width + 2 || w.height < t.height + 2) return {};
  return w;
}

void ToolTipTracker::set_reference(Side& side, const cv::Mat& grey, cv::Point2d centre) {
  const int p = 2 * options_.template_size;
  // Bilinear cut centred exactly on the (subpixel) point, so the template centre is the point.
  cv::getRectSubPix(grey, cv::Size(p, p), cv::Point2f(static_cast<float>(centre.x), static_cast<float>(centre.y)),
                    side.reference_grey, CV_32F);
  const cv::Rect roi(static_cast<int>(std::floor(centre.x)) - p / 2 - 2, static_cast<int>(std::floor(centre.y)) - p / 2 - 2,
                     p + 4, p + 4);
  gradient_.compute(grey, roi, init_gradient_);
  cv::getRectSubPix(init_gradient_, cv::Size(p, p),
                    cv::Point2f(static_cast<float>(centre.x - roi.x), static_cast<float>(centre.y - roi.y)),
                    side.reference_gradient, CV_32F);
  side.mask_patch = cv::Mat::ones(side.reference_grey.size(), CV_32F);
  side.log_polar.set_reference(side.reference_grey);
  side.transform = ScaleRotation{};
  side.previous = ScaleRotation{};
  side.has_shape = false;
}

namespace {
ScaleRotation extrapolated(const ScaleRotation& last, const ScaleRotation& before, bool enabled) {
  if (!enabled) return last;
  ScaleRotation p = last;
  p.scale = last.scale * last.scale / before.scale;
  p.rotation_deg = 2.0 * last.rotation_deg - before.rotation_deg;
  return p;
}
}  // namespace

void ToolTipTracker::update_template(Side& side, const ScaleRotation& t) {
  const int n = options_.template_size;
  warp_reference(side.reference_gradient, t.scale, t.rotation_deg, n, side.template_gradient);
  warp_reference(side.mask_patch, t.scale, t.rotation_deg, n, side.template_mask);
  // Background pixels take the foreground mean: they then add nothing to the zero-mean NCC.
  const double wsum = cv::sum(side.template_mask)[0];
  if (!(wsum > 0)) return;
  const float mean = static_cast<float>(side.template_gradient.dot(side.template_mask) / wsum);
  for (int y = 0; y < n; ++y) {
    float* g = side.template_gradient.ptr<float>(y);
    const float* m = side.template_mask.ptr<float>(y);
    for (int x = 0; x < n; ++x) g[x] = mean + m[x] * (g[x] - mean);
  }
}

NccMatch ToolTipTracker::match_in(Side& side, const cv::Rect& window, cv::Point2d& centre) {
  const NccMatch m = match_ncc(side.window_gradient, side.template_gradient,
                               options_.masked_ncc && !mask_is_full_ ? side.template_mask : cv::Mat(), side.surface,
                               options_.ncc);
  const double half = (options_.template_size - 1) / 2.0;
  centre = m.found ? cv::Point2d(window.x + m.position.x + half, window.y + m.position.y + half)
                   : cv::Point2d(kNaN, kNaN);
  return m;
}

LossReason ToolTipTracker::appearance_check(const cv::Mat& grey, const cv::Rect& templ, const cv::Mat& window_gradient,
                                            const cv::Rect& window) const {
  const cv::Rect inner = (templ - window.tl()) & cv::Rect(0, 0, window.width, window.height);
  if (inner.area() == 0) return LossReason::left_image;
  if (mean_gradient(window_gradient(inner)) < options_.min_mean_gradient) return LossReason::low_texture;
  const cv::Rect t = templ & cv::Rect(0, 0, grey.cols, grey.rows);
  int saturated = 0;
  const auto level = options_.saturation_level;
  for (int y = t.y; y < t.br().y; ++y) {
    const uchar* row = grey.ptr<uchar>(y);
    for (int x = t.x; x < t.br().x; ++x) saturated += row[x] >= level;
  }
  if (saturated > options_.max_saturated_fraction * t.area()) return LossReason::specular;
  return LossReason::none;
}

TrackSample ToolTipTracker::lose(LossReason reason) {
  lost_ = true;
  TrackSample s;
  s.status = TrackStatus::lost;
  s.reason = reason;
  s.left_px = s.right_px = cv::Point2d(kNaN, kNaN);
  s.disparity_px = s.disparity_apparent_px = s.disparity_observed_px = kNaN;
  s.position = cv::Point3d(kNaN, kNaN, kNaN);
  s.scale = s.rotation_deg = s.score = kNaN;
  return s;
}

TrackSample ToolTipTracker::finish(TrackStatus status, cv::Point2d left, cv::Point2d right, double d_apparent,
                                   double d_fused, double score) {
  const TriangulatedPoint p = triangulate(geometry_, left.x, left.y, d_fused);  // eq. 2.17 through Q
  if (!p.valid) return lose(LossReason::bad_depth);
  TrackSample s;
  s.status = status;
  s.left_px = left;
  s.right_px = right;
  s.disparity_px = d_fused;
  s.disparity_apparent_px = d_apparent;
  s.disparity_observed_px = left.x - right.x;
  s.position = p.position;
  s.scale = 0.5 * (left_.transform.scale + right_.transform.scale);
  s.rotation_deg = -0.5 * (left_.transform.rotation_deg + right_.transform.rotation_deg);
  s.score = score;
  lost_ = false;
  last_left_ = left;
  last_right_ = right;
  since_good_s_ = 0.0;
  return s;
}

Result<TrackSample> ToolTipTracker::initialize(const cv::Mat& left, const cv::Mat& right, cv::Point2d click,
                                               const RectifiedGeometry& geometry, const cv::Mat& left_bgr) {
  initialised_ = false;
  if (left.empty() || right.empty() || left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size())
    return Result<TrackSample>::failure("tracker needs two grey 8-bit images of the same size");
  if (!(geometry.focal_px > 0.0) || !(geometry.baseline > 0.0))
    return Result<TrackSample>::failure("rectified geometry has no focal length or baseline");
  geometry_ = geometry;
  const int n = options_.template_size;
  const cv::Rect image_rect(0, 0, left.cols, left.rows);
  const cv::Rect t = template_rect(click);
  std::ostringstream where;
  where << "(" << click.x << ", " << click.y << ")";
  if ((t & image_rect) != t)
    return Result<TrackSample>::failure("click " + where.str() + " is too close to the image border for a " +
                                        std::to_string(n) + " px template");
  set_reference(left_, left, click);
  const cv::Rect centre_rect(n / 2, n / 2, n, n);
  left_.reference_gradient(centre_rect).copyTo(left_.template_gradient);
  if (mean_gradient(left_.template_gradient) < options_.min_mean_gradient)
    return Result<TrackSample>::failure("no texture at click " + where.str());
  int saturated = 0;
  for (int y = t.y; y < t.br().y; ++y)
    for (int x = t.x; x < t.br().x; ++x) saturated += left.at<uchar>(y, x) >= options_.saturation_level;
  if (saturated > options_.max_saturated_fraction * t.area())
    return Result<TrackSample>::failure("specular highlight at click " + where.str());
  // Right match along the epipolar row, constrained to positive disparity in the plausible
  // range. Coarse: zero-mean NCC of the whole grey reference patch (2n): a tool jaw is often
  // periodic along x (serrations) and only its outline (the tip end) fixes the disparity; the
  // grey outline dominates tissue texture, a gradient template would not. Fine: the masked
  // gradient template a few pixels around it.
  const int p = 2 * n;
  const double phalf = (p - 1) / 2.0;
  const int x0 = static_cast<int>(std::floor(click.x - options_.max_disparity_px - phalf)) - 1;
  const int x1 = static_cast<int>(std::ceil(click.x - options_.min_disparity_px + phalf)) + 2;
  const int y0 = static_cast<int>(std::floor(click.y - phalf)) - options_.row_tolerance_px - 1;
  const int y1 = static_cast<int>(std::ceil(click.y + phalf)) + options_.row_tolerance_px + 2;
  const cv::Rect search = cv::Rect(x0, y0, x1 - x0, y1 - y0) & image_rect;
  if (search.width < p + 2 || search.height < p + 2)
    return Result<TrackSample>::failure("no room for the right match of click " + where.str());
  // Coarse disparity and the tool's foreground by SGBM around the click; without a valid
  // SGBM disparity, zero-mean NCC of the grey reference patch along the row.
  const InitialDisparity sgbm = initial_disparity(left, right, click, p, options_.min_disparity_px,
                                                  options_.max_disparity_px, options_.initial);
  cv::Point2d right_centre;
  if (sgbm.found) {
    right_centre = cv::Point2d(click.x - sgbm.disparity_px, click.y);
  } else {
    right(search).convertTo(init_grey_, CV_32F);
    const NccMatch coarse = match_ncc(init_grey_, left_.reference_grey, init_surface_, options_.ncc);
    if (!coarse.found || coarse.score < options_.min_score) {
      std::ostringstream e;
      e << "no right match for click " << where.str() << " along the epipolar row (best NCC " << coarse.score << ")";
      return Result<TrackSample>::failure(e.str());
    }
    right_centre = cv::Point2d(search.x + coarse.position.x + phalf, search.y + coarse.position.y + phalf);
  }
  set_reference(right_, right, right_centre);
  mask_source_ = "none";
  if (options_.foreground_mask) {
    cv::Mat mask;
    if (options_.colour_mask && left_bgr.type() == CV_8UC3 && left_bgr.size() == left.size()) {
      cv::Mat patch;
      cv::getRectSubPix(left_bgr, cv::Size(p, p), cv::Point2f(static_cast<float>(click.x), static_cast<float>(click.y)),
                        patch);
      const ToolColourMask colour = tool_colour_mask(patch, options_.colour);
      if (colour.trusted) {
        mask = colour.mask;
        mask_source_ = "colour";
      }
    }
    if (mask.empty()) {
      mask = sgbm.found ? sgbm.mask : stereo_consistency_mask(left_.reference_grey, right_.reference_grey, options_.mask);
      double lo = 0.0;
      cv::minMaxLoc(mask, &lo);
      if (lo < 1.0) mask_source_ = "stereo";
    }
    mask.copyTo(left_.mask_patch);
    mask.copyTo(right_.mask_patch);
  }
  // An all-ones mask (none trusted, or no background) needs no masked NCC: same score, half the cost.
  double mask_min = 0.0;
  cv::minMaxLoc(left_.mask_patch, &mask_min);
  mask_is_full_ = mask_min >= 1.0;
  update_template(left_, ScaleRotation{});
  const cv::Rect fine = window_around(right_centre, 9, options_.row_tolerance_px + 1, right.size(), true);
  if (fine.empty()) return Result<TrackSample>::failure("right match of click " + where.str() + " leaves the image");
  gradient_.compute(right, fine, right_.window_gradient);
  left_.template_gradient.copyTo(right_.template_gradient);  // the left template is searched for
  left_.template_mask.copyTo(right_.template_mask);
  const NccMatch rm = match_in(right_, fine, right_centre);
  if (!rm.found || rm.score < options_.min_score) {
    std::ostringstream e;
    e << "no right match for click " << where.str() << " along the epipolar row (gradient NCC " << rm.score << ")";
    return Result<TrackSample>::failure(e.str());
  }
  const double d_observed = click.x - right_centre.x;
  if (d_observed < options_.min_disparity_px || d_observed > options_.max_disparity_px ||
      std::abs(right_centre.y - click.y) > options_.row_tolerance_px)
    return Result<TrackSample>::failure("right match of click " + where.str() + " is outside the disparity range");
  if (options_.refine_stereo_reference) {
    // The right reference's centre decides every later disparity: align the left reference
    // (masked) to the right image, affine and robust (options_.stereo_alignment).
    SimilarityAligner stereo(options_.stereo_alignment);
    stereo.set_reference(left_.reference_grey, left_.mask_patch);
    const AlignmentResult a = stereo.align(right, Similarity{right_centre, 1.0, 0.0});
    if (a.usable() && std::abs(a.transform.centre.y - click.y) <= options_.row_tolerance_px)
      right_centre = a.transform.centre;
  }
  set_reference(right_, right, right_centre);
  left_.mask_patch.copyTo(right_.mask_patch);
  for (Side* side : {&left_, &right_}) {
    side->log_polar.set_reference(side->reference_grey, side->mask_patch);
    if (options_.refine_alignment) side->aligner.set_reference(side->reference_grey, side->mask_patch);
  }
  update_template(left_, ScaleRotation{});
  update_template(right_, ScaleRotation{});
  // Apparent disparity of the reference pair (both patches centred on their points).
  const PhaseShift ps = disparity_correlator_.correlate(left_.reference_grey(centre_rect), left_.template_mask,
                                                        right_.reference_grey(centre_rect), right_.template_mask);
  const double d_refined = click.x - right_centre.x;
  kalman_.reset(click.x, click.y, d_refined);
  initialised_ = true;
  lost_ = false;
  return finish(TrackStatus::ok, click, right_centre, d_refined - ps.shift.x, d_refined, rm.score);
}

double ToolTipTracker::refine(const cv::Mat& left, const cv::Mat& right, cv::Point2d& cl, cv::Point2d& cr,
                              ScaleRotation& sl, ScaleRotation& sr) {
  // An affine alignment starts from the last accepted shape of its side (the anisotropy of a
  // tilted jaw changes little between frames; restarting it from a similarity each frame
  // lets the fit slide along the jaw's periodic serrations), a similarity from (s, theta).
  auto align = [&](Side& side, const cv::Mat& image, cv::Point2d c, const ScaleRotation& t) {
    return options_.alignment.affine && side.has_shape ? side.aligner.align(image, c, side.shape, side.perspective)
                                                        : side.aligner.align(image, Similarity{c, t.scale, t.rotation_deg});
  };
  const AlignmentResult al = align(left_, left, cl, sl);
  if (!al.usable()) return kNaN;
  const AlignmentResult ar = align(right_, right, cr, sr);
  if (!ar.usable()) return kNaN;
  left_.candidate_shape = al.linear;
  right_.candidate_shape = ar.linear;
  left_.candidate_perspective = al.perspective;
  right_.candidate_perspective = ar.perspective;
  cl = al.transform.centre;
  cr = ar.transform.centre;
  sl.scale = al.transform.scale;
  sl.rotation_deg = al.transform.rotation_deg;
  sr.scale = ar.transform.scale;
  sr.rotation_deg = ar.transform.rotation_deg;
  return std::min(al.zncc, ar.zncc);
}

TrackSample ToolTipTracker::track(const cv::Mat& left, const cv::Mat& right, double dt_s) {
  timings_.ms.fill(0.0);
  if (profiling_clock_) step_start_s_ = profiling_clock_->now_s();
  if (!initialised_ || left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size() ||
      left.empty())
    return lose(LossReason::none);
  since_good_s_ += dt_s;
  if (lost_) return reacquire(left, right, dt_s);

  // Windows around the Kalman prediction.
  const DisparityState prior = kalman_.predict(dt_s);
  const cv::Point2d pl(prior.x_left, prior.y), pr(prior.x_left - prior.disparity, prior.y);
  const int m = options_.search_margin_px;
  const cv::Rect wl = window_around(pl, m, m, left.size(), true);
  const cv::Rect wr = window_around(pr, m, m, right.size(), true);
  if (wl.empty() || wr.empty()) return lose(LossReason::left_image);
  const cv::Rect tl = template_rect(pl), tr = template_rect(pr);
  step_done(TrackTimings::windows);

  gradient_.compute(left, wl, left_.window_gradient);
  gradient_.compute(right, wr, right_.window_gradient);
  step_done(TrackTimings::gradient);
  LossReason reason = appearance_check(left, tl, left_.window_gradient, wl);
  if (reason == LossReason::none) reason = appearance_check(right, tr, right_.window_gradient, wr);
  if (reason != LossReason::none) return lose(reason);
  step_done(TrackTimings::windows);

  // Scale and rotation of the current templates relative to the references (Fourier-Mellin).
  const bool ex = options_.extrapolate_transform;
  const ScaleRotation sl = left_.log_polar.estimate(left(tl), extrapolated(left_.transform, left_.previous, ex),
                                                    options_.log_polar_passes_per_frame);
  const ScaleRotation sr = right_.log_polar.estimate(right(tr), extrapolated(right_.transform, right_.previous, ex),
                                                     options_.log_polar_passes_per_frame);
  step_done(TrackTimings::log_polar);
  for (const ScaleRotation* s : {&sl, &sr})
    if (!(s->scale >= options_.min_scale && s->scale <= options_.max_scale &&
          std::abs(s->rotation_deg) <= options_.max_rotation_deg))
      return lose(LossReason::bad_transform);

  // Updated templates: the references warped by (s, theta) (eq. 2.9-2.10), no chaining.
  update_template(left_, sl);
  update_template(right_, sr);
  step_done(TrackTimings::warp);

  // Apparent disparity: phase correlation of the left and right templates (eq. 2.5-2.8),
  // weighted by the tool masks.
  const PhaseShift ps = disparity_correlator_.correlate(left(tl), left_.template_mask, right(tr), right_.template_mask);
  const double d_apparent = (tl.x - tr.x) - ps.shift.x;
  step_done(TrackTimings::apparent_disparity);

  // Gradient NCC + quadratic subpixel peaks (eq. 2.11-2.16).
  cv::Point2d cl, cr;
  const NccMatch ml = match_in(left_, wl, cl);
  const NccMatch mr = match_in(right_, wr, cr);
  step_done(TrackTimings::ncc);
  const double ncc_score = std::min(ml.score, mr.score);
  auto jumped = [&](cv::Point2d a, cv::Point2d b) {
    return std::hypot(a.x - pl.x, a.y - pl.y) > options_.max_jump_px ||
           std::hypot(b.x - pr.x, b.y - pr.y) > options_.max_jump_px;
  };
  const bool ncc_ok = ml.found && mr.found && ncc_score >= options_.min_score && !jumped(cl, cr);
  ScaleRotation tl_sr = sl, tr_sr = sr;
  double score = ncc_score;
  bool refined = false;
  if (options_.refine_alignment) {
    // From the Kalman prediction (smooth; an NCC peak can jump a serration period on a
    // periodic jaw), then, if that fails, from the NCC matches. Starting from the prediction
    // also recovers frames where a lagging (s, theta) made the NCC template fail.
    cv::Point2d al = pl, ar = pr;
    double z = refine(left, right, al, ar, tl_sr, tr_sr);
    if (!(z >= options_.min_aligned_score && !jumped(al, ar)) && ncc_ok) {
      al = cl, ar = cr, tl_sr = sl, tr_sr = sr;
      z = refine(left, right, al, ar, tl_sr, tr_sr);
    }
    if (z >= options_.min_aligned_score && !jumped(al, ar)) {
      cl = al;
      cr = ar;
      score = z;
      refined = true;
    } else {
      tl_sr = sl;
      tr_sr = sr;
    }
  }
  step_done(TrackTimings::alignment);
  if (!refined) {
    if (!ml.found || !mr.found || ncc_score < options_.min_score) return lose(LossReason::low_score);
    if (jumped(cl, cr)) return lose(LossReason::implausible_jump);
  }
  const double d_observed = cl.x - cr.x;
  const bool has_apparent = std::abs(ps.shift.y) <= options_.max_row_difference_px + 0.5 &&
                            std::abs(d_apparent - d_observed) <= options_.max_disparity_disagreement_px;
  // A disagreeing apparent disparity (e.g. phase correlation locking one period off on a
  // periodic jaw) is left out of the fusion; the matches themselves must share the row.
  if (std::abs(cl.y - cr.y) > options_.max_row_difference_px) return lose(LossReason::stereo_inconsistent);
  if (std::abs(d_observed - prior.disparity) > options_.max_disparity_jump_px) return lose(LossReason::implausible_jump);
  left_.previous = left_.transform;
  left_.transform = tl_sr;
  right_.previous = right_.transform;
  right_.transform = tr_sr;
  if (refined)
    for (Side* side : {&left_, &right_}) {
      side->shape = side->candidate_shape;
      side->perspective = side->candidate_perspective;
      side->has_shape = true;
    }

  // Kalman fusion of apparent and observed disparity; its prediction centres the next windows.
  const DisparityState post = kalman_.correct({cl.x, cl.y, d_observed, d_apparent, has_apparent});
  TrackSample s = finish(TrackStatus::ok, cl, cr, d_apparent, post.disparity, score);
  step_done(TrackTimings::kalman_3d);
  return s;
}

TrackSample ToolTipTracker::reacquire(const cv::Mat& left, const cv::Mat& right, double /*dt_s*/) {
  // The window grows while the tool stays lost (it keeps moving behind an occluder).
  const int m = static_cast<int>(std::min<double>(
      options_.reacquire_margin_px + options_.reacquire_growth_px_per_s * since_good_s_, std::max(left.cols, left.rows)));
  // With the refinement, NCC only proposes the candidate and the alignment's ZNCC decides.
  const double candidate = options_.refine_alignment ? options_.reacquire_candidate_score : options_.reacquire_min_score;
  const cv::Rect wl = window_around(last_left_, m, m, left.size(), false);
  if (wl.empty()) return lose(LossReason::left_image);
  gradient_.compute(left, wl, left_.window_gradient);
  update_template(left_, left_.transform);
  cv::Point2d cl;
  const NccMatch ml = match_in(left_, wl, cl);
  if (!ml.found || ml.score < candidate) return lose(LossReason::low_score);
  const cv::Rect tl = template_rect(cl);
  if ((tl & cv::Rect(0, 0, left.cols, left.rows)) != tl) return lose(LossReason::left_image);
  LossReason reason = appearance_check(left, tl, left_.window_gradient, wl);
  if (reason != LossReason::none) return lose(reason);

  // Right match along the row, around the last disparity.
  const double d_last = last_left_.x - last_right_.x;
  const cv::Rect wr = window_around(cv::Point2d(cl.x - d_last, cl.y), m, options_.row_tolerance_px + 1, right.size(), false);
  if (wr.empty()) return lose(LossReason::left_image);
  gradient_.compute(right, wr, right_.window_gradient);
  update_template(right_, right_.transform);
  cv::Point2d cr;
  const NccMatch mr = match_in(right_, wr, cr);
  if (!mr.found || mr.score < candidate) return lose(LossReason::low_score);
  const cv::Rect tr = template_rect(cr);
  if ((tr & cv::Rect(0, 0, right.cols, right.rows)) != tr) return lose(LossReason::left_image);
  reason = appearance_check(right, tr, right_.window_gradient, wr);
  if (reason != LossReason::none) return lose(reason);
  double score = std::min(ml.score, mr.score);
  if (options_.refine_alignment) {
    ScaleRotation sl = left_.transform, sr = right_.transform;
    const double z = refine(left, right, cl, cr, sl, sr);
    if (!(z >= options_.reacquire_min_aligned_score)) return lose(LossReason::low_score);
    score = z;
    left_.transform = sl;
    right_.transform = sr;
    for (Side* side : {&left_, &right_}) {
      side->shape = side->candidate_shape;
      side->perspective = side->candidate_perspective;
      side->has_shape = true;
    }
  }
  const double d_observed = cl.x - cr.x;
  if (std::abs(cl.y - cr.y) > options_.max_row_difference_px || d_observed < options_.min_disparity_px ||
      d_observed > options_.max_disparity_px)
    return lose(LossReason::stereo_inconsistent);
  const PhaseShift ps = disparity_correlator_.correlate(left(tl), left_.template_mask, right(tr), right_.template_mask);
  const double d_apparent = (tl.x - tr.x) - ps.shift.x;
  const bool has_apparent = std::abs(d_apparent - d_observed) <= options_.max_disparity_disagreement_px;
  left_.previous = left_.transform;
  right_.previous = right_.transform;
  kalman_.reset(cl.x, cl.y, d_observed);
  const DisparityState post = kalman_.correct({cl.x, cl.y, d_observed, d_apparent, has_apparent});
  return finish(TrackStatus::reacquired, cl, cr, d_apparent, post.disparity, score);
}

}  // namespace palpation::tracking
