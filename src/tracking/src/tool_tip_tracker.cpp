#include "tracking/tool_tip_tracker.h"

#include "tracking/instrument_end.h"

#include <opencv2/imgproc.hpp>

#include <locale>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace palpation::tracking {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kEndInsidePx = 6.0;  // an instrument end nearer the reference's border may be cut by it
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
    case LossReason::unconfirmed: return "unconfirmed";
  }
  return "none";
}

const char* TrackTimings::name(int step) {
  static const char* names[count] = {"windows+checks", "log-polar (s, theta)", "apparent disparity (PC)",
                                     "warp reference",  "gradient windows",     "NCC + subpixel",
                                     "alignment (refinement)", "Kalman + 3-D"};
  return step >= 0 && step < count ? names[step] : "?";
}

const char* to_string(InitialMatchMethod m) {
  switch (m) {
    case InitialMatchMethod::gradient_ncc: return "gradient_ncc";
    case InitialMatchMethod::intensity_zncc: return "intensity_zncc";
    case InitialMatchMethod::affine_alignment: return "affine_alignment";
  }
  return "gradient_ncc";
}

ToolTipTracker::ToolTipTracker(const ToolTipTrackerOptions& options)
    : options_(options),
      requested_template_size_(options.template_size),
      gradient_(options.gradient),
      kalman_([&] {
        DisparityKalmanOptions k = options.kalman;
        if (options.refine_alignment || options.refine_stereo_reference)
          k.apparent_disparity_sigma_px = options.refined_apparent_disparity_sigma_px;
        return k;
      }()) {
  configure(options.template_size);
}

void ToolTipTracker::configure(int n) {
  options_.template_size = n;
  options_.log_polar.template_size = n;
  options_.alignment.template_size = n;
  options_.stereo_alignment.template_size = n;
  disparity_correlator_ = PhaseCorrelator(cv::Size(n, n), options_.disparity_correlation);
  for (Side* side : {&left_, &right_}) {
    side->log_polar = LogPolarRegistration(options_.log_polar);
    side->aligner = TemplateAligner(options_.alignment);
    side->template_gradient.create(n, n, CV_32F);
    side->template_mask.create(n, n, CV_32F);
    const int w = n + 2 * std::max(options_.search_margin_px, options_.reacquire_margin_px);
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
  unconfirmed_frames_ = 0;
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
  bank_.clear();
  last_left_ = left;
  last_right_ = right;
  since_good_s_ = 0.0;
  return s;
}

namespace {
// The n px template centred on `c` lies inside an image of `size` with a pixel to spare on
// every side (a match needs its 3x3 NCC neighbourhood for the subpixel fit).
bool template_fits(cv::Point2d c, int n, cv::Size size) {
  const cv::Rect t(cvRound(c.x - (n - 1) / 2.0) - 1, cvRound(c.y - (n - 1) / 2.0) - 1, n + 2, n + 2);
  return (t & cv::Rect(0, 0, size.width, size.height)) == t;
}

// A match along a rectified row: when the 2-D quadratic (eq. 2.14) is degenerate because
// the texture runs across the rows (a ridge in the NCC surface, e.g. wood grain or tissue
// folds; its integer maximum can then sit on any row, the surface's edge included), the row
// is known anyway (`row`, the epipolar one) and a parabola along it gives the column.
NccMatch along_row(NccMatch m, const cv::Mat& surface, int row) {
  if (m.found || surface.empty() || row < 0 || row >= surface.rows) return m;
  const float* z = surface.ptr<float>(row);
  int x = 0;
  for (int i = 1; i < surface.cols; ++i)
    if (z[i] > z[x]) x = i;
  if (x <= 0 || x >= surface.cols - 1) return m;
  const double a = z[x - 1], b = z[x], c = z[x + 1];
  const double den = a - 2.0 * b + c;
  if (!(den < 0.0)) return m;
  const double dx = 0.5 * (a - c) / den;
  if (std::abs(dx) > 1.0) return m;
  m.found = true;
  m.peak = cv::Point(x, row);
  m.score = b;
  m.position = cv::Point2d(x + dx, row);
  return m;
}

// Zeroes the mask where the p x p patch centred on `c` lies outside the image (getRectSubPix
// replicates the border there: those pixels are not the scene).
void mask_outside_image(cv::Mat& mask, cv::Point2d c, cv::Size size) {
  const double h = (mask.rows - 1) / 2.0;
  for (int v = 0; v < mask.rows; ++v) {
    float* m = mask.ptr<float>(v);
    const double y = c.y - h + v;
    for (int u = 0; u < mask.cols; ++u) {
      const double x = c.x - h + u;
      if (x < 0 || y < 0 || x > size.width - 1 || y > size.height - 1) m[u] = 0.0f;
    }
  }
}
}  // namespace

Result<cv::Point2d> ToolTipTracker::match_right(const cv::Mat& left, const cv::Mat& right, cv::Point2d click,
                                                cv::Point2d coarse, const std::string& where, bool must_match_back) {
  const int n = options_.template_size;
  const double half = (n - 1) / 2.0;
  const int rows = options_.row_tolerance_px + 1;
  InitialMatch& im = initial_match_;
  im = InitialMatch{};
  im.template_size = n;
  im.gradient_score = im.intensity_score = im.aligned_score = im.left_right_error_px = kNaN;
  const cv::Rect fine = window_around(coarse, 9, rows, right.size(), true);
  if (fine.empty()) {
    std::ostringstream e;
    e.imbue(std::locale::classic());
    e << "right match of click " << where << " (disparity about " << click.x - coarse.x << " px) is "
      << std::max(0.0, std::min({coarse.x, coarse.y, right.cols - 1 - coarse.x, right.rows - 1 - coarse.y}))
      << " px from the right image's border: a " << n << " px template needs " << n / 2 + 1 << " px";
    return Result<cv::Point2d>::failure(e.str());
  }
  const cv::Mat mask = mask_is_full_ ? cv::Mat() : left_.template_mask;
  const cv::Rect centre_rect(n / 2, n / 2, n, n);
  // A fallback's match must come back to the click: the right reference (intensity) searched
  // in the left row around it.
  auto consistent = [&](cv::Point2d c) {
    const cv::Rect back = window_around(click, 9, rows, left.size(), true);
    if (back.empty() || !template_fits(c, n, right.size())) return false;
    cv::Mat patch;
    cv::getRectSubPix(right, cv::Size(n, n), cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)), patch, CV_32F);
    left(back).convertTo(init_grey_, CV_32F);
    const NccMatch b = along_row(match_ncc(init_grey_, patch, mask, init_surface_, options_.ncc), init_surface_,
                                 template_rect(click).y - back.y);
    if (!b.found) {
      im.left_right_error_px = std::numeric_limits<double>::infinity();
      return false;
    }
    const cv::Point2d back_px(back.x + b.position.x + half, back.y + b.position.y + half);
    im.left_right_error_px = cv::norm(back_px - click);
    const bool came_back = im.left_right_error_px <= options_.max_left_right_error_px;
    if (!came_back && b.score >= options_.initial_min_intensity_score && !std::isfinite(back_miss_.offset_px))
      back_miss_ = BackMatchMiss{c, back_px.x - click.x};
    return came_back;
  };
  // 1. Masked gradient NCC (thesis eq. 2.13), the method the tracking uses.
  gradient_.compute(right, fine, right_.window_gradient);
  left_.template_gradient.copyTo(right_.template_gradient);  // the left template is searched for
  left_.template_mask.copyTo(right_.template_mask);
  cv::Point2d c;
  const NccMatch g2 = match_in(right_, fine, c);
  const int row = template_rect(cv::Point2d(coarse.x, click.y)).y - fine.y;  // the epipolar row in the window
  const NccMatch g = along_row(g2, right_.surface, row);
  if (g.found) c = cv::Point2d(fine.x + g.position.x + half, fine.y + g.position.y + half);
  im.gradient_score = g.score;
  // A match found only along the row (degenerate 2-D peak) must also come back to the click.
  if (g.found && g.score >= options_.min_score && ((g2.found && !must_match_back) || consistent(c))) {
    im.method = InitialMatchMethod::gradient_ncc;
    return c;
  }
  // 2. Intensity ZNCC of the (masked) grey template in the same window.
  right(fine).convertTo(init_grey_, CV_32F);
  const cv::Mat templ = left_.reference_grey(centre_rect);
  const NccMatch z = along_row(match_ncc(init_grey_, templ, mask, init_surface_, options_.ncc), init_surface_, row);
  im.intensity_score = z.score;
  const cv::Point2d zc(fine.x + z.position.x + half, fine.y + z.position.y + half);
  if (z.found && z.score >= options_.initial_min_intensity_score && consistent(zc)) {
    im.method = InitialMatchMethod::intensity_zncc;
    return zc;
  }
  // 3. Robust affine alignment of the left reference (an oblique surface is foreshortened
  // differently in each view), from the better of the two matches.
  TemplateAligner stereo(options_.stereo_alignment);
  stereo.set_reference(left_.reference_grey, left_.mask_patch);
  const cv::Point2d start = z.found ? zc : (g.found ? c : coarse);
  const AlignmentResult a = stereo.align(right, Similarity{start, 1.0, 0.0});
  if (a.usable()) {
    im.aligned_score = a.zncc;
    if (a.zncc >= options_.initial_min_aligned_score &&
        std::abs(a.transform.centre.y - click.y) <= options_.row_tolerance_px && consistent(a.transform.centre)) {
      im.method = InitialMatchMethod::affine_alignment;
      return a.transform.centre;
    }
  }
  std::ostringstream e;
  e.imbue(std::locale::classic());
  e.precision(3);
  e << "no right match for click " << where << " along the epipolar row (gradient NCC " << g.score
    << ", intensity ZNCC " << z.score << ", aligned ZNCC ";
  if (a.usable()) e << a.zncc; else e << "not converged";
  e << ", match back " << im.left_right_error_px << " px";
  e << "; needs " << options_.min_score << ", " << options_.initial_min_intensity_score << " or "
    << options_.initial_min_aligned_score << " and the match back within " << options_.max_left_right_error_px << " px)";
  return Result<cv::Point2d>::failure(e.str());
}

Result<ToolTipTracker::CoarseMatches> ToolTipTracker::coarse_right_matches(const cv::Mat& left, const cv::Mat& right,
                                                                           cv::Point2d click, int n,
                                                                           const std::string& where) {
  if (n != options_.template_size) configure(n);
  const int p = 2 * n;
  const double phalf = (p - 1) / 2.0;
  const cv::Rect image_rect(0, 0, left.cols, left.rows);
  const cv::Rect t = template_rect(click);
  set_reference(left_, left, click);
  const cv::Rect centre_rect(n / 2, n / 2, n, n);
  left_.reference_gradient(centre_rect).copyTo(left_.template_gradient);
  if (mean_gradient(left_.template_gradient) < options_.min_mean_gradient)
    return Result<CoarseMatches>::failure("no texture at click " + where);
  int saturated = 0;
  for (int y = t.y; y < t.br().y; ++y)
    for (int x = t.x; x < t.br().x; ++x) saturated += left.at<uchar>(y, x) >= options_.saturation_level;
  if (saturated > options_.max_saturated_fraction * t.area())
    return Result<CoarseMatches>::failure("specular highlight at click " + where);
  // Coarse right position along the epipolar row, constrained to positive disparity in the
  // plausible range: SGBM around the click (nearest mode, and the tool's foreground), then
  // zero-mean NCC of the grey reference patch (2n, the part inside the image): a tool jaw is
  // often periodic along x (serrations) and only its outline (the tip end) fixes the
  // disparity; the grey outline dominates tissue texture, a gradient template would not.
  CoarseMatches found;
  found.sgbm = initial_disparity(left, right, click, p, options_.min_disparity_px, options_.max_disparity_px,
                                 options_.initial);
  if (found.sgbm.found) found.positions.emplace_back(click.x - found.sgbm.disparity_px, click.y);
  // Near the left border the right match lies further left than the patch: patches that
  // reach less far left of the click (p/2, n/2, n/4 px) can still be searched there.
  for (const int reach : {p / 2, n / 2, n / 4}) {
    // Rows to spare above and below, so that the row search has the true row inside.
    const int spare = options_.row_tolerance_px + 1;
    const cv::Rect patch = cv::Rect(cvRound(click.x) - reach, cvRound(click.y - phalf), reach + p / 2, p) &
                           cv::Rect(0, spare, image_rect.width, image_rect.height - 2 * spare);
    const int x0 = static_cast<int>(std::floor(patch.x - options_.max_disparity_px)) - 1;
    const int x1 = static_cast<int>(std::ceil(patch.br().x - options_.min_disparity_px)) + 1;
    const cv::Rect search = cv::Rect(x0, patch.y - options_.row_tolerance_px - 1, x1 - x0,
                                     patch.height + 2 * options_.row_tolerance_px + 2) & image_rect;
    if (search.width < patch.width + 2 || search.height < patch.height + 2) continue;
    right(search).convertTo(init_grey_, CV_32F);
    cv::Mat patch_grey;
    left(patch).convertTo(patch_grey, CV_32F);
    const NccMatch rough = match_ncc(init_grey_, patch_grey, init_surface_, options_.ncc);
    // Only the window's centre: the integer peak will do where the fit is degenerate.
    if (rough.fit == PeakFitStatus::at_border || rough.score < options_.min_score) continue;
    const cv::Point2d at = rough.found ? rough.position : cv::Point2d(rough.peak);
    const cv::Point2d r(click.x + (search.x + at.x - patch.x), click.y + (search.y + at.y - patch.y));
    bool known = false;
    for (const cv::Point2d& q : found.positions) known = known || std::abs(r.x - q.x) <= 2.0;
    if (!known && found.positions.size() < static_cast<std::size_t>(kMaxCoarseMatches)) found.positions.push_back(r);
  }
  if (found.positions.empty())
    return Result<CoarseMatches>::failure("no right match for click " + where + " along the epipolar row (no SGBM "
                                          "disparity, and the grey patch's NCC is below " +
                                          std::to_string(options_.min_score).substr(0, 4) + ")");
  return found;
}

void ToolTipTracker::choose_foreground_mask(const cv::Mat& left_bgr, cv::Size image_size, cv::Point2d click,
                                            const InitialDisparity& sgbm) {
  mask_source_ = "none";
  if (!options_.foreground_mask) return;
  const int p = 2 * options_.template_size;
  cv::Mat mask;
  if (options_.colour_mask && left_bgr.type() == CV_8UC3 && left_bgr.size() == image_size) {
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
}

void ToolTipTracker::clip_mask_to_image(cv::Point2d centre, cv::Size image_size) {
  mask_outside_image(left_.mask_patch, centre, image_size);
  // An all-ones mask (none trusted, or no background) needs no masked NCC: same score, half the cost.
  double mask_min = 0.0;
  cv::minMaxLoc(left_.mask_patch, &mask_min);
  mask_is_full_ = mask_min >= 1.0;
}

Result<cv::Point2d> ToolTipTracker::fine_right_match(const cv::Mat& left, const cv::Mat& right, cv::Point2d click,
                                                     const std::vector<cv::Point2d>& coarse, const std::string& where) {
  // The first coarse position whose fine match holds; the error of the first otherwise.
  back_miss_ = BackMatchMiss{};
  Result<cv::Point2d> matched = match_right(left, right, click, coarse[0], where);
  for (std::size_t i = 1; i < coarse.size() && !matched.ok(); ++i) {
    Result<cv::Point2d> other = match_right(left, right, click, coarse[i], where);
    if (other.ok()) matched = other;
  }
  if (!matched.ok() && options_.initial_period_shift && std::isfinite(back_miss_.offset_px)) {
    // The look-alike's right patch matched back a period away from the click, so the true match
    // is that period away from the look-alike, on the other side (options_.initial_period_shift);
    // whichever method matches there must come back to the click.
    const InitialMatch refused = initial_match_;
    const cv::Point2d shifted(back_miss_.right_px.x - back_miss_.offset_px, back_miss_.right_px.y);
    Result<cv::Point2d> other = match_right(left, right, click, shifted, where, true);
    if (other.ok()) {
      matched = other;
      initial_match_.period_shift_px = -back_miss_.offset_px;
    } else {
      initial_match_ = refused;  // the scores of the refusal reported
    }
  }
  if (!matched.ok()) return matched;
  cv::Point2d right_centre = *matched;
  const double d_observed = click.x - right_centre.x;
  if (d_observed < options_.min_disparity_px || d_observed > options_.max_disparity_px ||
      std::abs(right_centre.y - click.y) > options_.row_tolerance_px)
    return Result<cv::Point2d>::failure("right match of click " + where + " is outside the disparity range");
  if (options_.refine_stereo_reference && initial_match_.method != InitialMatchMethod::affine_alignment) {
    // The right reference's centre decides every later disparity: align the left reference
    // (masked) to the right image, affine and robust (options_.stereo_alignment).
    TemplateAligner stereo(options_.stereo_alignment);
    stereo.set_reference(left_.reference_grey, left_.mask_patch);
    const AlignmentResult a = stereo.align(right, Similarity{right_centre, 1.0, 0.0});
    if (a.usable() && std::abs(a.transform.centre.y - click.y) <= options_.row_tolerance_px)
      right_centre = a.transform.centre;
  }
  return right_centre;
}

void ToolTipTracker::set_stereo_references(const cv::Mat& right, cv::Point2d right_centre) {
  set_reference(right_, right, right_centre);
  clip_mask_to_image(right_centre, right.size());
  left_.mask_patch.copyTo(right_.mask_patch);
  // The jaw-end check maps this end by each pose (a similarity maps the mask's extreme along
  // its axis to the warped mask's), instead of warping and searching the whole mask each time.
  // Both sides share the mask (copied above), so the end is found once.
  const std::optional<cv::Point2d> end = instrument_end_in_mask(left_.mask_patch, kEndInsidePx);
  for (Side* side : {&left_, &right_}) {
    side->has_reference_end = end.has_value();
    side->reference_end = end.value_or(cv::Point2d());
    side->log_polar.set_reference(side->reference_grey, side->mask_patch);
    if (options_.refine_alignment) side->aligner.set_reference(side->reference_grey, side->mask_patch);
  }
  update_template(left_, ScaleRotation{});
  update_template(right_, ScaleRotation{});
}

Result<TrackSample> ToolTipTracker::initialize(const cv::Mat& left, const cv::Mat& right, cv::Point2d click,
                                               const RectifiedGeometry& geometry, const cv::Mat& left_bgr) {
  initialised_ = false;
  if (left.empty() || right.empty() || left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size())
    return Result<TrackSample>::failure("tracker needs two grey 8-bit images of the same size");
  if (!(geometry.focal_px > 0.0) || !(geometry.baseline > 0.0))
    return Result<TrackSample>::failure("rectified geometry has no focal length or baseline");
  geometry_ = geometry;
  const cv::Rect image_rect(0, 0, left.cols, left.rows);
  std::ostringstream where_s;
  where_s.imbue(std::locale::classic());
  where_s << "(" << click.x << ", " << click.y << ")";
  const std::string where = where_s.str();
  if (!std::isfinite(click.x) || !std::isfinite(click.y) || !image_rect.contains(cv::Point(cvRound(click.x), cvRound(click.y))))
    return Result<TrackSample>::failure("click " + where + " is outside the image");
  // Near a border: the largest template (steps of 8 px) that fits in the left view and, once
  // the coarse disparity is known, in the right view.
  const int n_min = std::min(requested_template_size_, std::max(8, options_.min_template_size / 2 * 2));
  int n = requested_template_size_;
  while (n > n_min && !template_fits(click, n, left.size())) n = std::max(n_min, n - 8);
  if (!template_fits(click, n, left.size())) {
    const double edge = std::min({click.x, click.y, left.cols - 1 - click.x, left.rows - 1 - click.y});
    std::ostringstream e;
    e.imbue(std::locale::classic());
    e << "click " << where << " is " << std::max(0.0, edge) << " px from the image border: the smallest template ("
      << n_min << " px) needs " << n_min / 2 << " px";
    return Result<TrackSample>::failure(e.str());
  }
  CoarseMatches coarse;
  for (;;) {
    Result<CoarseMatches> found = coarse_right_matches(left, right, click, n, where);
    if (!found.ok()) return Result<TrackSample>::failure(found.error());
    coarse = std::move(found).value();
    bool shrunk = false;
    for (const cv::Point2d& q : coarse.positions)
      if (!template_fits(q, n, right.size()) && n > n_min) shrunk = true;
    if (!shrunk) break;
    n = std::max(n_min, n - 8);
  }
  // The right reference at the first coarse position (for the stereo-consistency mask).
  set_reference(right_, right, coarse.positions[0]);
  choose_foreground_mask(left_bgr, left.size(), click, coarse.sgbm);
  clip_mask_to_image(click, left.size());
  update_template(left_, ScaleRotation{});
  const Result<cv::Point2d> matched = fine_right_match(left, right, click, coarse.positions, where);
  if (!matched.ok()) return Result<TrackSample>::failure(matched.error());
  const cv::Point2d right_centre = *matched;
  set_stereo_references(right, right_centre);
  // Apparent disparity of the reference pair (both patches centred on their points).
  const cv::Rect centre_rect(n / 2, n / 2, n, n);
  const PhaseShift ps = disparity_correlator_.correlate(left_.reference_grey(centre_rect), left_.template_mask,
                                                        right_.reference_grey(centre_rect), right_.template_mask);
  const double d_refined = click.x - right_centre.x;
  kalman_.reset(click.x, click.y, d_refined);
  initialised_ = true;
  unconfirmed_frames_ = 0;
  since_adopted_s_ = HUGE_VAL;
  lost_ = false;
  const double score = initial_match_.method == InitialMatchMethod::gradient_ncc     ? initial_match_.gradient_score
                       : initial_match_.method == InitialMatchMethod::intensity_zncc ? initial_match_.intensity_score
                                                                                     : initial_match_.aligned_score;
  return finish(TrackStatus::ok, click, right_centre, d_refined - ps.shift.x, d_refined, score);
}

void ToolTipTracker::accept_candidate_shapes() {
  for (Side* side : {&left_, &right_}) {
    side->shape = side->candidate_shape;
    side->perspective = side->candidate_perspective;
    side->has_shape = true;
  }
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
  last_alignment_[0] = al;
  last_alignment_[1] = AlignmentResult{};
  if (!al.usable()) return kNaN;
  const AlignmentResult ar = align(right_, right, cr, sr);
  last_alignment_[1] = ar;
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
  probe_.tried.clear();
  probe_.verified.clear();
  probe_.peaks.clear();
  probe_.poses.clear();
  if (profiling_clock_) step_start_s_ = profiling_clock_->now_s();
  if (!initialised_ || left.type() != CV_8UC1 || right.type() != CV_8UC1 || left.size() != right.size() ||
      left.empty())
    return lose(LossReason::none);
  since_good_s_ += dt_s;
  since_adopted_s_ += dt_s;
  if (lost_) return reacquire(left, right);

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
    if (!pose_in_range(*s))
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
  const bool confirming = unconfirmed_frames_ > 0;
  const bool confirm_by_end = confirming && left_.has_reference_end && right_.has_reference_end &&
                              options_.reacquire_jaw_end_check;
  const double max_jump = confirm_by_end ? std::max(options_.max_jump_px, options_.confirm_max_jump_px) : options_.max_jump_px;
  auto jumped = [&](cv::Point2d a, cv::Point2d b) {
    return std::hypot(a.x - pl.x, a.y - pl.y) > max_jump || std::hypot(b.x - pr.x, b.y - pr.y) > max_jump;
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
  // The jaw's end: on a fast frame (jaw_end_check_min_step_px) and on the frames confirming a
  // reacquisition (below), computed once for both.
  const bool fast = left_.has_reference_end && options_.jaw_end_check_min_step_px > 0.0 &&
                    cv::norm(cl - last_left_) >= options_.jaw_end_check_min_step_px;
  int end = 0;
  if (fast || confirming) {
    // The end where this frame's alignment warp puts it (with the refinement), else the pose's.
    const ReferenceWarp end_wl = refined ? ReferenceWarp{left_.candidate_shape, left_.candidate_perspective} : warp_of(tl_sr);
    const ReferenceWarp end_wr =
        refined ? ReferenceWarp{right_.candidate_shape, right_.candidate_perspective} : warp_of(tr_sr);
    end = jaw_end_agreement(left, right, cl, cr, end_wl, end_wr, nullptr);
  }
  if (fast && end < 0) return lose(LossReason::implausible_jump);
  left_.previous = left_.transform;
  left_.transform = tl_sr;
  right_.previous = right_.transform;
  right_.transform = tr_sr;
  if (refined) accept_candidate_shapes();

  // Kalman fusion of apparent and observed disparity; its prediction centres the next windows.
  const DisparityState post = kalman_.correct({cl.x, cl.y, d_observed, d_apparent, has_apparent});
  TrackSample s = finish(TrackStatus::ok, cl, cr, d_apparent, post.disparity, score);
  step_done(TrackTimings::kalman_3d);
  if (unconfirmed_frames_ > 0 && s.status == TrackStatus::ok) {
    // A reacquisition is confirmed by frames that pass its own checks: a tool moving fast
    // when found (re-entering the view) can pull the tracking step a serration along the jaw,
    // where it aligns at ~0.91 and stays.
    if (options_.refine_alignment && !(score >= options_.reacquire_hypothesis_min_aligned_score)) return lose(LossReason::low_score);
    // Beyond max_jump_px only where the end check could vouch for the place.
    const bool beyond_jump = std::max(cv::norm(cl - pl), cv::norm(cr - pr)) > options_.max_jump_px;
    if (end < 0 || (confirm_by_end && end == 0 && beyond_jump)) return lose(LossReason::low_score);
    // The first confirmed frame of a reacquisition is the one reported as reacquired.
    if (--unconfirmed_frames_ > 0) return on_probation();
    s.status = TrackStatus::reacquired;
  }
  return s;
}

void ToolTipTracker::half_template(Side& side, const ScaleRotation& t, cv::Mat& out) {
  update_template(side, t);
  cv::resize(side.template_gradient, out, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
}

void ToolTipTracker::build_hypothesis_bank() {
  // Every rotation offset up to the cap, nearest first, each at the scales around the last
  // estimate; the frames take the ones within the current span in turn.
  const double step = std::max(1.0, options_.reacquire_rotation_step_deg);
  const ScaleRotation last = left_.transform;
  lost_shapes_.valid = left_.has_shape && right_.has_shape;
  for (int k = 0; k < 2; ++k) {
    const Side& side = k == 0 ? left_ : right_;
    lost_shapes_.linear[k] = side.shape;
    lost_shapes_.perspective[k] = side.perspective;
    lost_shapes_.transform[k] = side.transform;
  }
  const int k_rot = static_cast<int>(2.0 * options_.max_rotation_deg / step);
  for (int i = 0; i <= 2 * k_rot; ++i) {
    const double dr = (i % 2 ? 1 : -1) * step * ((i + 1) / 2);
    if (std::abs(last.rotation_deg + dr) > options_.max_rotation_deg) continue;
    for (int j = 0; j <= 2 * options_.reacquire_scale_steps; ++j) {
      const int k = (j % 2 ? 1 : -1) * ((j + 1) / 2);
      ScaleRotation h = last;
      h.scale = std::clamp(last.scale * std::pow(options_.reacquire_scale_step, k), options_.min_scale, options_.max_scale);
      h.rotation_deg = last.rotation_deg + dr;
      h.response = std::abs(dr);  // the offset, for the span test
      bank_.push_back(h);
    }
  }
  bank_next_ = 0;
}

namespace {
// Two half-resolution places within 2 px are the same place.
bool same_half_place(cv::Point a, cv::Point b) { return std::abs(a.x - b.x) <= 2 && std::abs(a.y - b.y) <= 2; }
}  // namespace

void ToolTipTracker::push_candidate(std::vector<HalfResolutionCandidate>& all, const NccMatch& peak,
                                    const ScaleRotation& h) {
  HalfResolutionCandidate c;
  c.score = peak.score;
  c.at = peak.peak;
  c.hypothesis = h;
  c.tried_index = all.size();
  all.push_back(c);
}

void ToolTipTracker::add_log_polar_hypotheses(const cv::Mat& left, const cv::Rect& wl,
                                              std::vector<HalfResolutionCandidate>& all) {
  if (!options_.reacquire_log_polar || options_.reacquire_log_polar_places <= 0 || all.empty()) return;
  std::vector<std::size_t> order(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return all[a].score > all[b].score; });
  const double half = (options_.template_size - 1) / 2.0;
  std::vector<cv::Point> places;
  const std::size_t bank_count = all.size();
  for (const std::size_t i : order) {
    if (static_cast<int>(places.size()) >= options_.reacquire_log_polar_places) break;
    const HalfResolutionCandidate c = all[i];
    if (std::any_of(places.begin(), places.end(), [&](cv::Point p) { return same_half_place(p, c.at); })) continue;
    places.push_back(c.at);
    // Thesis eq. 2.1-2.4 at the place, from its hypothesis (two passes).
    const cv::Rect tc = template_rect(cv::Point2d(wl.x + 2.0 * c.at.x + half, wl.y + 2.0 * c.at.y + half));
    if ((tc & cv::Rect(0, 0, left.cols, left.rows)) != tc) continue;
    ScaleRotation fm = left_.log_polar.estimate(left(tc), c.hypothesis, 2);
    if (!pose_in_range(fm)) continue;
    // Near a pose already tried this frame it adds nothing.
    const bool tried = std::any_of(all.begin(), all.begin() + static_cast<std::ptrdiff_t>(bank_count), [&](const auto& t) {
      return std::abs(std::log(fm.scale / t.hypothesis.scale)) < 0.02 &&
             std::abs(fm.rotation_deg - t.hypothesis.rotation_deg) < 2.0;
    });
    if (tried) continue;
    half_template(left_, fm, half_template_);
    push_candidate(all, half_matcher_.match_in_window(half_template_), fm);
  }
}

std::vector<ToolTipTracker::HalfResolutionCandidate> ToolTipTracker::best_half_resolution_hypotheses(
    const cv::Mat& left, const cv::Rect& wl, std::size_t active, int max) {
  std::vector<HalfResolutionCandidate> all;
  // Every frame tries the last estimate (the tool may come back looking as it did), then the
  // bank in turn.
  const int per_frame = std::min<int>(std::max(1, options_.reacquire_hypotheses_per_frame), static_cast<int>(active) + 1);
  for (int k = 0; k < per_frame; ++k) {
    const ScaleRotation& h = k == 0 ? bank_[0] : bank_[bank_next_++ % active];
    half_template(left_, h, half_template_);
    // NccMatcher's rule: the window at least 2 px larger than the template.
    if (half_window_.cols < half_template_.cols + 2 || half_window_.rows < half_template_.rows + 2) break;
    // The window's transform once per frame, shared by all its hypotheses (NccMatcher); only
    // the integer peak is used here.
    if (k == 0) half_matcher_.set_window(half_window_);
    push_candidate(all, half_matcher_.match_in_window(half_template_), h);
  }
  add_log_polar_hypotheses(left, wl, all);
  tried_ = all;
  // Best first (the earlier hypothesis on a tie, as the single-best search did); a place within
  // 2 half-resolution px of a better one is the same place.
  std::stable_sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  std::vector<HalfResolutionCandidate> kept;
  for (const auto& c : all) {
    if (static_cast<int>(kept.size()) >= max) break;
    const bool same_place =
        std::any_of(kept.begin(), kept.end(), [&](const auto& k) { return same_half_place(k.at, c.at); });
    if (!same_place) kept.push_back(c);
  }
  return kept;
}

std::optional<ScaleRotation> ToolTipTracker::refine_hypothesis_by_log_polar(const cv::Mat& left, cv::Point2d centre,
                                                                            ScaleRotation& best) {
  // Scale and rotation at the candidate by Fourier-Mellin (thesis eq. 2.1-2.4) from the
  // hypothesis: the bank's steps (8 deg, 10 %) are coarser than the alignment's reach.
  const cv::Rect tc = template_rect(centre);
  if (!options_.reacquire_log_polar || (tc & cv::Rect(0, 0, left.cols, left.rows)) != tc) return std::nullopt;
  const ScaleRotation fm = left_.log_polar.estimate(left(tc), best, 2);
  last_log_polar_ = fm;
  if (!pose_in_range(fm)) return std::nullopt;
  if (std::abs(std::log(fm.scale / best.scale)) < options_.reacquire_log_polar_max_log_scale_change &&
      std::abs(fm.rotation_deg - best.rotation_deg) < options_.reacquire_log_polar_max_rotation_change_deg) {
    best.scale = fm.scale, best.rotation_deg = fm.rotation_deg;
    return std::nullopt;
  }
  return fm;
}

void ToolTipTracker::climb_rotation(ScaleRotation& best) {
  // Hill-climb theta on the full-resolution NCC in left_.window_gradient (4 deg, then 2): the
  // alignment only converges from within a few degrees. (Climbing the scale too drifted to
  // 1.5-1.7 on the rig: the gradient-magnitude NCC rises with the template's scale.)
  auto ncc_of = [&](const ScaleRotation& h) {
    update_template(left_, h);
    cv::matchTemplate(left_.window_gradient, left_.template_gradient, left_.surface, cv::TM_CCOEFF_NORMED);
    double v;
    cv::minMaxLoc(left_.surface, nullptr, &v);
    return v;
  };
  double best_ncc = ncc_of(best);
  for (double dr = 4.0; dr > 1.5; dr /= 2.0) {
    for (bool moved = true; moved;) {
      moved = false;
      for (int k = 0; k < 2; ++k) {
        ScaleRotation h = best;
        h.rotation_deg += k == 0 ? dr : -dr;
        if (std::abs(h.rotation_deg) > options_.max_rotation_deg) continue;
        const double v = ncc_of(h);
        if (v > best_ncc + 1e-4) best_ncc = v, best = h, moved = true;
      }
    }
  }
}

bool ToolTipTracker::pose_in_range(const ScaleRotation& t) const {
  return t.scale >= options_.min_scale && t.scale <= options_.max_scale &&
         std::abs(t.rotation_deg) <= options_.max_rotation_deg;
}

ToolTipTracker::ReferenceWarp ToolTipTracker::warp_of(const ScaleRotation& t) {
  ReferenceWarp w;
  w.linear = linear_of(t.scale, t.rotation_deg);  // reference_warp_matrix's linear part
  return w;
}

ToolTipTracker::JawEnd ToolTipTracker::jaw_end_check(Side& side, const cv::Mat& grey, cv::Point2d c,
                                                     const ReferenceWarp& w) {
  JawEnd r;
  // The whole reference (2n), not the template: the end may lie outside the n px template.
  if (!side.has_reference_end) return r;
  const int n = side.mask_patch.cols;
  // The reference's end mapped by the full warp: the end lies ~30 px from the centre, where a
  // tilted jaw's foreshortening moves it by a few px from where the similarity puts it (at the
  // true place 3.1-3.3 px on the rig, over the tolerance; bench_reacquire --trace).
  const double c0 = (n - 1) / 2.0;
  const cv::Vec2d u(side.reference_end.x - c0, side.reference_end.y - c0);
  const double q = 1.0 + w.perspective.dot(u);
  if (!(q > 0.5)) return r;
  const cv::Vec2d lu = w.linear * u;
  const cv::Point2d e(c0 + lu[0] / q, c0 + lu[1] / q);
  if (!(e.x >= kEndInsidePx && e.y >= kEndInsidePx && e.x <= n - 1 - kEndInsidePx && e.y <= n - 1 - kEndInsidePx))
    return r;  // turned or scaled out of the reference
  // The warp's Jacobian at the end, for the end's appearance: (L - (L u) p^T / q) / q.
  cv::Matx22d jac;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) jac(i, j) = (w.linear(i, j) - lu[i] * w.perspective[j] / q) / q;
  const cv::Point2d e0 = side.reference_end;
  const cv::Matx23d m(jac(0, 0), jac(0, 1), e.x - jac(0, 0) * e0.x - jac(0, 1) * e0.y,  //
                      jac(1, 0), jac(1, 1), e.y - jac(1, 0) * e0.x - jac(1, 1) * e0.y);
  const int radius = options_.jaw_end_radius_px, search = options_.jaw_end_search_px;
  const cv::Rect er = cv::Rect(cvRound(e.x) - radius, cvRound(e.y) - radius, 2 * radius + 1, 2 * radius + 1) &
                      cv::Rect(0, 0, n, n);
  if (er.width < radius + 4 || er.height < radius + 4) return r;
  // Only the window around the end of the warped reference gradient.
  cv::Matx23d mw = m;
  mw(0, 2) -= er.x;
  mw(1, 2) -= er.y;
  cv::warpAffine(side.reference_gradient, end_gradient_, mw, er.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const double half = (n - 1) / 2.0;  // the reference's centre sits on c
  const cv::Point2d origin_exact(c.x - half + er.x, c.y - half + er.y);
  const cv::Point origin(cvRound(origin_exact.x), cvRound(origin_exact.y));
  const cv::Rect win(origin.x - search, origin.y - search, er.width + 2 * search, er.height + 2 * search);
  if ((win & cv::Rect(0, 0, grey.cols, grey.rows)) != win) return r;
  gradient_.compute(grey, win, end_window_);
  cv::matchTemplate(end_window_, end_gradient_, end_surface_, cv::TM_CCOEFF_NORMED);
  cv::Point at;
  cv::minMaxLoc(end_surface_, nullptr, &r.score, nullptr, &at);
  const SubpixelPeak sp = subpixel_peak(end_surface_, at, options_.ncc.subpixel);
  const cv::Point2d sub = sp.status == PeakFitStatus::ok ? cv::Point2d(sp.dx, sp.dy) : cv::Point2d(0, 0);
  r.offset = cv::Point2d(origin.x + at.x + sub.x - search - origin_exact.x, origin.y + at.y + sub.y - search - origin_exact.y);
  r.applicable = true;
  return r;
}

int ToolTipTracker::jaw_end_agreement(const cv::Mat& left, const cv::Mat& right, cv::Point2d cl, cv::Point2d cr,
                                      const ReferenceWarp& wl, const ReferenceWarp& wr, ReacquisitionProbe::Peak* probe) {
  if (!options_.reacquire_jaw_end_check) return 0;
  const JawEnd el = jaw_end_check(left_, left, cl, wl), er = jaw_end_check(right_, right, cr, wr);
  if (probe) {
    probe->end_score[0] = el.score, probe->end_offset[0] = el.offset;
    probe->end_score[1] = er.score, probe->end_offset[1] = er.offset;
  }
  if (!el.applicable || !er.applicable) return 0;
  const double tol = options_.reacquire_jaw_end_tolerance_px;
  return (cv::norm(el.offset) <= tol && cv::norm(er.offset) <= tol) ? 1 : -1;
}

ToolTipTracker::SurfacePeak ToolTipTracker::take_peak(cv::Mat& suppressed, const cv::Mat& surface,
                                                    const cv::Rect& window) const {
  SurfacePeak p;
  cv::minMaxLoc(suppressed, nullptr, &p.score, nullptr, &p.at);
  cv::circle(suppressed, p.at, 3, cv::Scalar(-2.0), -1);  // the next peak lies at least 4 px away
  const SubpixelPeak sp = subpixel_peak(surface, p.at, options_.ncc.subpixel);
  const double half = (options_.template_size - 1) / 2.0;
  p.centre = cv::Point2d(window.x + p.at.x + half + (sp.status == PeakFitStatus::ok ? sp.dx : 0.0),
                         window.y + p.at.y + half + (sp.status == PeakFitStatus::ok ? sp.dy : 0.0));
  return p;
}

std::vector<ToolTipTracker::ReacquisitionCandidate> ToolTipTracker::verified_peaks(const cv::Mat& left,
                                                                                  const cv::Mat& right,
                                                                                  const cv::Rect& fl,
                                                                                  const ScaleRotation& best,
                                                                                  LossReason& reason) {
  const double half = (options_.template_size - 1) / 2.0;
  const double d_last = last_left_.x - last_right_.x;
  const double allowed = options_.reacquire_max_disparity_change * std::abs(d_last) + 3.0;
  ScaleRotation hr = right_.transform;
  hr.scale = std::clamp(right_.transform.scale * best.scale / left_.transform.scale, options_.min_scale, options_.max_scale);
  hr.rotation_deg = right_.transform.rotation_deg + (best.rotation_deg - left_.transform.rotation_deg);
  std::vector<ReacquisitionCandidate> candidates;
  reason = LossReason::low_score;
  update_template(right_, hr);  // the right template for every peak (refine() leaves it)
  cv::Mat surface = left_.surface.clone();  // peaks are suppressed in this copy
  for (int peak = 0; peak < std::max(1, options_.reacquire_verify_peaks); ++peak) {
    const SurfacePeak lp = take_peak(surface, left_.surface, fl);
    const double score = lp.score;
    if (score < options_.reacquire_candidate_score) {
      if (peak == 0)
        probe_.peaks.push_back({cv::Point2d(fl.x + lp.at.x + half, fl.y + lp.at.y + half), cv::Point2d(kNaN, kNaN), score,
                                kNaN, kNaN, "left NCC", {}, {kNaN, kNaN}, {}});
      break;
    }
    cv::Point2d cl = lp.centre;
    probe_.peaks.push_back({cl, cv::Point2d(kNaN, kNaN), score, kNaN, kNaN, "left template off the image", {}, {kNaN, kNaN}, {}});
    const cv::Rect tl = template_rect(cl);
    if ((tl & cv::Rect(0, 0, left.cols, left.rows)) != tl) {
      reason = LossReason::left_image;
      continue;
    }
    probe_.peaks.back().stopped = "right window";
    // Right view along the row, within the plausible disparity change.
    const cv::Rect wr = window_around(cv::Point2d(cl.x - d_last, cl.y), static_cast<int>(std::ceil(allowed)),
                                      options_.row_tolerance_px + 1, right.size(), true);
    if (wr.empty()) {
      reason = LossReason::left_image;
      continue;
    }
    gradient_.compute(right, wr, right_.window_gradient);
    cv::Point2d cr;
    const NccMatch mr = match_in(right_, wr, cr);
    probe_.peaks.back().right_ncc = mr.found ? mr.score : kNaN;
    probe_.peaks.back().right_px = cr;
    probe_.peaks.back().stopped = "right NCC";
    if (!mr.found || mr.score < options_.reacquire_candidate_score) continue;
    probe_.peaks.back().stopped = "alignment";
    const cv::Rect tr = template_rect(cr);
    if ((tr & cv::Rect(0, 0, right.cols, right.rows)) != tr) {
      reason = LossReason::left_image;
      continue;
    }
    // The jaw's serrations repeat along the row: the right NCC's best peak may sit a serration
    // off, and an alignment from there converges to a look-alike (aligned ZNCC ~0.93 on the rig
    // where the true place gives 0.998; bench_reacquire --trace). The row's next NCC peaks
    // within reacquire_right_peak_margin of the best are alignment starts too, tried when the
    // best one's alignment is refused.
    std::vector<cv::Point2d> right_starts{cr};
    if (options_.refine_alignment) {
      cv::Mat rs = right_.surface.clone();
      cv::circle(rs, cv::Point(cvRound(cr.x - half - wr.x), cvRound(cr.y - half - wr.y)), 3, cv::Scalar(-2.0), -1);
      for (int extra = 1; extra < options_.reacquire_right_peaks; ++extra) {
        const SurfacePeak rp = take_peak(rs, right_.surface, wr);
        if (rp.score < options_.reacquire_candidate_score || rp.score < mr.score - options_.reacquire_right_peak_margin) break;
        const cv::Rect trc = template_rect(rp.centre);
        if ((trc & cv::Rect(0, 0, right.cols, right.rows)) == trc) right_starts.push_back(rp.centre);
      }
      // And the disparity before the loss: where every row peak sits a serration off, the
      // tool's depth has changed little (bench_reacquire --trace: this start aligned the true
      // place at 0.999 where the row peaks' gave 0.930). A look-alike it may converge to is
      // left to the jaw-end check.
      const cv::Point2d at_last_disparity(cl.x - d_last, cl.y);
      const cv::Rect tld = template_rect(at_last_disparity);
      bool near_a_start = false;
      for (const cv::Point2d& p : right_starts) near_a_start = near_a_start || cv::norm(p - at_last_disparity) < 1.5;
      if (options_.reacquire_jaw_end_check && !near_a_start && (tld & cv::Rect(0, 0, right.cols, right.rows)) == tld)
        right_starts.push_back(at_last_disparity);
    }
    ScaleRotation sl = best, sr = hr;
    double z = std::min(score, mr.score);
    cv::Matx22d shape_l = cv::Matx22d::eye(), shape_r = cv::Matx22d::eye();
    cv::Vec2d persp_l(0.0, 0.0), persp_r(0.0, 0.0);
    if (options_.refine_alignment) {
      // One alignment of both views from the sides' current starts, updated to its result (for
      // a further alignment from there); the best so far is kept, with its own shapes.
      bool any = false;
      auto attempt = [&](cv::Point2d& al, cv::Point2d& ar, ScaleRotation& tl_s, ScaleRotation& tr_s) {
        const double za = refine(left, right, al, ar, tl_s, tr_s);
        probe_.peaks.back().alignments.push_back({last_alignment_[0].status, last_alignment_[0].zncc,
                                                  last_alignment_[1].status, last_alignment_[1].zncc,
                                                  last_alignment_[1].transform.centre});
        if (!std::isfinite(za) || (any && !(za > z))) return std::isfinite(za);
        any = true;
        z = za, cl = al, cr = ar, sl = tl_s, sr = tr_s;
        shape_l = left_.candidate_shape, shape_r = right_.candidate_shape;
        persp_l = left_.candidate_perspective, persp_r = right_.candidate_perspective;
        return true;
      };
      const cv::Point2d cl0 = cl;
      for (const cv::Point2d& cr0 : right_starts) {
        left_.has_shape = right_.has_shape = false;
        // From a hypothesis several degrees and percent off, one alignment stops short of the
        // pose (its iterations and per-call limits): a second one continues from its shape.
        ScaleRotation sl1 = best, sr1 = hr;
        cv::Point2d cl1 = cl0, cr1 = cr0;
        if (attempt(cl1, cr1, sl1, sr1)) {
          accept_candidate_shapes();
          attempt(cl1, cr1, sl1, sr1);
        }
        // The jaw's foreshortening (the affine and perspective parts of the shape accepted
        // before the loss) changes little when the tool turns in the image or comes nearer: that
        // shape, turned and scaled to the hypothesis, is a start nearer the true shape when the
        // tool comes back tilted as it left.
        if (options_.alignment.affine && lost_shapes_.valid && !(z >= options_.reacquire_hypothesis_min_aligned_score)) {
          for (int k = 0; k < 2; ++k) {
            Side& side = k == 0 ? left_ : right_;
            const ScaleRotation& h = k == 0 ? best : hr;
            const ScaleRotation& was = lost_shapes_.transform[k];
            side.shape = linear_of(h.scale / was.scale, h.rotation_deg - was.rotation_deg) * lost_shapes_.linear[k];
            side.perspective = lost_shapes_.perspective[k];
            side.has_shape = true;
          }
          ScaleRotation sl2 = best, sr2 = hr;
          cv::Point2d cl2 = cl0, cr2 = cr0;
          attempt(cl2, cr2, sl2, sr2);
        }
        if (z >= options_.reacquire_hypothesis_min_aligned_score) break;
      }
      probe_.peaks.back().aligned = any ? z : kNaN;
      if (!any || !(z >= options_.reacquire_hypothesis_min_aligned_score)) continue;
    } else if (z < options_.reacquire_min_score) {
      continue;
    }
    probe_.peaks.back().stopped = "stereo consistency";
    const double d_observed = cl.x - cr.x;
    if (std::abs(cl.y - cr.y) > options_.max_row_difference_px || d_observed < options_.min_disparity_px ||
        d_observed > options_.max_disparity_px || std::abs(d_observed - d_last) > allowed) {
      reason = LossReason::stereo_inconsistent;
      continue;
    }
    probe_.peaks.back().stopped = "verified";
    // The end where the alignment's warp puts it (with the refinement), else the pose's.
    const ReferenceWarp end_wl = options_.refine_alignment ? ReferenceWarp{shape_l, persp_l} : warp_of(sl);
    const ReferenceWarp end_wr = options_.refine_alignment ? ReferenceWarp{shape_r, persp_r} : warp_of(sr);
    const int end = jaw_end_agreement(left, right, cl, cr, end_wl, end_wr, &probe_.peaks.back());
    candidates.push_back(ReacquisitionCandidate{z, std::min(score, mr.score), score, peak, cl, cr, sl, sr,
                                                shape_l, shape_r, persp_l, persp_r, end});
  }
  return candidates;
}

const ToolTipTracker::ReacquisitionCandidate* ToolTipTracker::unambiguous_candidate(
    const std::vector<ReacquisitionCandidate>& candidates, LossReason& reason) const {
  // On a serrated jaw a candidate some periods off can align as well as the true one (the
  // aligned pixels are the jaw's interior). Where the jaw's end is in the references, it
  // decides: the best aligned place whose end sits where its pose puts it in both views.
  // Otherwise the hypothesis's NCC, which still ranks the true place first on the rig: the
  // NCC-best peak is accepted (not one whose end disagrees), and not when another verified
  // place elsewhere comes within reacquire_ambiguity_margin of its NCC (ambiguous: the next
  // frames try again).
  if (options_.reacquire_jaw_end_check) {
    const ReacquisitionCandidate* best = nullptr;
    for (const ReacquisitionCandidate& c : candidates)
      if (c.end > 0 && (!best || c.z > best->z)) best = &c;
    if (best) return best;
  }
  const auto first = std::find_if(candidates.begin(), candidates.end(),
                                  [](const ReacquisitionCandidate& c) { return c.peak == 0; });
  if (first == candidates.end() || first->end < 0) return nullptr;
  for (const ReacquisitionCandidate& c : candidates)
    if (c.peak != 0 && std::hypot(c.cl.x - first->cl.x, c.cl.y - first->cl.y) > 2.0 &&
        first->left_ncc - c.left_ncc < options_.reacquire_ambiguity_margin) {
      reason = LossReason::low_score;
      return nullptr;
    }
  return &*first;
}

TrackSample ToolTipTracker::adopt_candidate(const cv::Mat& left, const cv::Mat& right, const ReacquisitionCandidate& kept) {
  const cv::Point2d cl = kept.cl, cr = kept.cr;
  const cv::Rect tl = template_rect(cl), tr = template_rect(cr);
  const cv::Rect wcheck = window_around(cl, 2, 2, left.size(), true);
  if (wcheck.empty()) return lose(LossReason::left_image);
  gradient_.compute(left, wcheck, left_.window_gradient);
  const LossReason reason = appearance_check(left, tl, left_.window_gradient, wcheck);
  if (reason != LossReason::none) return lose(reason);
  if (options_.refine_alignment) {
    left_.shape = kept.shape_l;
    right_.shape = kept.shape_r;
    left_.perspective = kept.persp_l;
    right_.perspective = kept.persp_r;
    left_.has_shape = right_.has_shape = true;
  }
  left_.transform = left_.previous = kept.sl;
  right_.transform = right_.previous = kept.sr;
  update_template(left_, kept.sl);
  update_template(right_, kept.sr);
  const double d_observed = cl.x - cr.x;
  const PhaseShift ps = disparity_correlator_.correlate(left(tl), left_.template_mask, right(tr), right_.template_mask);
  const double d_apparent = (tl.x - tr.x) - ps.shift.x;
  const bool has_apparent = std::abs(d_apparent - d_observed) <= options_.max_disparity_disagreement_px;
  if (since_adopted_s_ > 0.0 && since_adopted_s_ <= options_.reacquire_velocity_window_s) {
    const double t = since_adopted_s_;
    kalman_.reset(cl.x, cl.y, d_observed, (cl.x - last_adopted_.x) / t, (cl.y - last_adopted_.y) / t,
                  (d_observed - last_adopted_.z) / t);
  } else {
    kalman_.reset(cl.x, cl.y, d_observed);
  }
  last_adopted_ = cv::Point3d(cl.x, cl.y, d_observed);
  since_adopted_s_ = 0.0;
  const DisparityState post = kalman_.correct({cl.x, cl.y, d_observed, d_apparent, has_apparent});
  TrackSample r = finish(TrackStatus::reacquired, cl, cr, d_apparent, post.disparity,
                         options_.refine_alignment ? kept.z : kept.ncc);
  if (r.status != TrackStatus::reacquired || options_.reacquire_confirm_frames <= 0) return r;
  unconfirmed_frames_ = options_.reacquire_confirm_frames;
  return on_probation();
}

TrackSample ToolTipTracker::reacquire_by_hypotheses(const cv::Mat& left, const cv::Mat& right) {
  if (bank_.empty()) build_hypothesis_bank();
  const double span = std::min(options_.max_rotation_deg * 2.0, options_.reacquire_rotation_span_deg +
                                                                     options_.reacquire_rotation_rate_deg_per_s * since_good_s_);
  size_t active = 0;
  while (active < bank_.size() && bank_[active].response <= span + 1e-9) ++active;
  if (active == 0) return lose(LossReason::low_score);
  // The window grows while the tool stays lost (it keeps moving behind an occluder).
  const int m = static_cast<int>(std::min<double>(
      options_.reacquire_margin_px + options_.reacquire_growth_px_per_s * since_good_s_, std::max(left.cols, left.rows)));
  const cv::Rect wl = window_around(last_left_, m, m, left.size(), false);
  if (wl.empty()) return lose(LossReason::left_image);
  gradient_.compute(left, wl, search_gradient_);
  cv::resize(search_gradient_, half_window_, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
  const auto candidates =
      best_half_resolution_hypotheses(left, wl, active, std::max(1, options_.reacquire_verify_candidates));
  const double half = (options_.template_size - 1) / 2.0;
  for (const auto& t : tried_)
    probe_.tried.push_back({t.hypothesis, cv::Point2d(wl.x + 2.0 * t.at.x + half, wl.y + 2.0 * t.at.y + half), t.score});
  LossReason reason = LossReason::low_score;
  for (const auto& c : candidates) {
    if (c.score < options_.reacquire_candidate_score) break;  // best first: the rest are lower
    TrackSample s = verify_hypothesis(left, right, wl, c, reason);
    probe_.verified.emplace_back(c.tried_index, reason);
    if (reason == LossReason::none) return s;
  }
  return lose(reason);
}

// One half-resolution candidate verified at full resolution (reason none: adopted, and the
// sample is the adoption's).
TrackSample ToolTipTracker::verify_hypothesis(const cv::Mat& left, const cv::Mat& right, const cv::Rect& wl,
                                              const HalfResolutionCandidate& c, LossReason& reason) {
  const int n = options_.template_size;
  ScaleRotation best = c.hypothesis;
  // The candidate's template centre at full resolution.
  const double half = (n - 1) / 2.0;
  const cv::Point2d coarse(wl.x + 2.0 * c.at.x + half, wl.y + 2.0 * c.at.y + half);
  const ScaleRotation before_log_polar = best;
  const std::optional<ScaleRotation> far_estimate = refine_hypothesis_by_log_polar(left, coarse, best);
  probe_.poses.push_back({before_log_polar, last_log_polar_, best, best});
  TrackSample s = verify_from_pose(left, right, coarse, best, reason);
  if (reason == LossReason::none || reason == LossReason::left_image || !far_estimate ||
      !options_.reacquire_log_polar_second_start)
    return s;
  probe_.poses.push_back({before_log_polar, *far_estimate, *far_estimate, *far_estimate});
  return verify_from_pose(left, right, coarse, *far_estimate, reason);
}

TrackSample ToolTipTracker::verify_from_pose(const cv::Mat& left, const cv::Mat& right, cv::Point2d coarse,
                                             ScaleRotation best, LossReason& reason) {
  // Full resolution: the best NCC peaks of that pose around the candidate, each aligned in both
  // views from the pose (not from the shape accepted before the loss).
  const int vm = std::max(2, options_.reacquire_verify_margin_px);
  const cv::Rect fl = window_around(coarse, vm, vm, left.size(), false);
  if (fl.empty()) {
    reason = LossReason::left_image;
    return {};
  }
  gradient_.compute(left, fl, left_.window_gradient);
  climb_rotation(best);
  probe_.poses.back().climbed = best;
  update_template(left_, best);
  cv::matchTemplate(left_.window_gradient, left_.template_gradient, left_.surface, cv::TM_CCOEFF_NORMED);
  reason = LossReason::low_score;
  const std::vector<ReacquisitionCandidate> peaks = verified_peaks(left, right, fl, best, reason);
  const ReacquisitionCandidate* kept = unambiguous_candidate(peaks, reason);
  if (!kept) return {};
  reason = LossReason::none;
  return adopt_candidate(left, right, *kept);
}

TrackSample ToolTipTracker::on_probation() {
  const int remaining = unconfirmed_frames_;
  TrackSample s = lose(LossReason::unconfirmed);
  lost_ = false;  // tracked as usual meanwhile
  unconfirmed_frames_ = remaining;
  return s;
}

TrackSample ToolTipTracker::reacquire(const cv::Mat& left, const cv::Mat& right) {
  if (options_.reacquire_hypotheses) return reacquire_by_hypotheses(left, right);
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
    accept_candidate_shapes();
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
