#include "surface/surface_tracker.h"

#include <core/numbers.h>
#include <tracking/ncc_matcher.h>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <optional>

namespace palpation::surface {

namespace {
using numbers::kNaN;
const cv::Point2d kNoPoint(kNaN, kNaN);

std::string point_text(cv::Point2d p) {
  return "(" + numbers::format_fixed(p.x, 1) + "," + numbers::format_fixed(p.y, 1) + ")";
}


// Square window of side `side` centred on `centre`, clipped to the image.
cv::Rect window_around(cv::Point2d centre, int side, cv::Size image) {
  const int x = static_cast<int>(std::lround(centre.x - (side - 1) / 2.0));
  const int y = static_cast<int>(std::lround(centre.y - (side - 1) / 2.0));
  return cv::Rect(x, y, side, side) & cv::Rect(0, 0, image.width, image.height);
}

// Fraction of saturated pixels in the template area (specular highlight). Counted in place:
// no mask image per template and frame.
double saturated_fraction(const cv::Mat& grey, const cv::Rect& r, double level) {
  const cv::Rect t = r & cv::Rect(0, 0, grey.cols, grey.rows);
  if (t.area() == 0) return 1.0;
  int count = 0;
  for (int y = t.y; y < t.br().y; ++y) {
    const uchar* row = grey.ptr<uchar>(y);
    for (int x = t.x; x < t.br().x; ++x) count += row[x] >= level;
  }
  return static_cast<double>(count) / t.area();
}
}  // namespace

const char* to_string(PredictorKind p) {
  switch (p) {
    case PredictorKind::bmflc: return "bmflc";
    case PredictorKind::constant_velocity: return "constant_velocity";
    case PredictorKind::none: return "none";
  }
  return "?";
}

// Work buffers of one template's step: the window's gradient, the updated template and the
// NCC's DFT buffers (about 0.5 MB for a 150 px window). Shared through a pool by the templates
// a thread runs one after the other, so they stay in that core's cache instead of 100
// templates each dragging their own through it every frame; every step overwrites what it
// reads, so which buffer a template gets does not change its numbers.
struct Scratch {
  tracking::GradientMagnitude gradient;
  tracking::NccMatcher ncc;
  cv::Mat window_gradient, templ;
  explicit Scratch(const tracking::GradientOptions& o) : gradient(o) {}
};

class ScratchPool {
 public:
  explicit ScratchPool(const tracking::GradientOptions& o) : options_(o) {}
  std::unique_ptr<Scratch> take() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!free_.empty()) {
        auto s = std::move(free_.back());
        free_.pop_back();
        return s;
      }
    }
    return std::make_unique<Scratch>(options_);
  }
  void give(std::unique_ptr<Scratch> s) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(s));
  }

 private:
  tracking::GradientOptions options_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Scratch>> free_;
};

// One template's state: its references and predictors (nothing shared, so templates run in
// parallel without locks; work buffers come from the ScratchPool).
struct Template {
  cv::Point2d reference_px;
  cv::Mat reference_grey;      // CV_32F 2n x 2n centred on the click
  cv::Mat reference_gradient;  // CV_32F 2n x 2n, Ori of eq. 2.12
  tracking::TemplateAligner aligner;
  tracking::LogPolarRegistration log_polar;
  BmflcKalman bmflc;
  ConstantVelocityKalman cvk;
  cv::Mat current_patch;
  cv::Point2d position;        // last measured centre (NaN while lost)
  cv::Point2d last_good;       // last measured centre
  double scale = 1.0, rotation_deg = 0.0;
  cv::Matx22d shape = cv::Matx22d::eye();  // the alignment's last linear part (affine)
  bool lost = false;
  bool previous_measured = false;  // the previous frame gave a position (an inter-frame displacement exists)
  int index = 0;

  Template(BmflcKalman b, const ConstantVelocityOptions& c) : bmflc(std::move(b)), cvk(c) {}
};

struct SurfaceTracker::Impl {
  SurfaceTrackerOptions options;
  BmflcKalman bmflc_prototype;
  std::vector<std::unique_ptr<Template>> templates;
  long long frame = 0;
  cv::Size image_size;
  std::vector<TemplateSample> samples;
  std::unique_ptr<ScratchPool> scratch;  // a pointer: the mutex does not move

  Impl(const SurfaceTrackerOptions& o, BmflcKalman b)
      : options(o), bmflc_prototype(std::move(b)), scratch(std::make_unique<ScratchPool>(o.gradient)) {}

  TemplateSample step(Template& t, const cv::Mat& grey, Scratch& w) const;
  // Gradient NCC of t's updated template in `window`; centre in image px.
  tracking::NccMatch match(const Template& t, const cv::Mat& grey, const cv::Rect& window, Scratch& w,
                           cv::Point2d& centre) const;
};

Result<SurfaceTracker> SurfaceTracker::create(const SurfaceTrackerOptions& o) {
  using R = Result<SurfaceTracker>;
  if (o.template_size_px < 16 || o.template_size_px > 256)
    return R::failure("surface tracker: the template size must be 16..256 px");
  if (o.window_px < o.template_size_px + 4)
    return R::failure("surface tracker: the search window (" + std::to_string(o.window_px) +
                      " px) must exceed the template (" + std::to_string(o.template_size_px) + " px) by 4 px");
  if (o.max_window_px < o.window_px) return R::failure("surface tracker: max_window_px is below window_px");
  if (!(o.widen_factor > 1.0)) return R::failure("surface tracker: widen_factor must exceed 1");
  if (o.threads < 1) return R::failure("surface tracker: threads must be at least 1");
  BmflcOptions b = o.bmflc;
  auto bmflc = BmflcKalman::create(b);
  if (!bmflc.ok()) return R::failure(bmflc.error());
  ConstantVelocityOptions c = o.constant_velocity;
  if (!(c.frame_rate_hz > 0.0)) return R::failure("surface tracker: the constant-velocity frame rate must be positive");
  return SurfaceTracker(std::make_unique<Impl>(o, std::move(*bmflc)));
}

SurfaceTracker::SurfaceTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SurfaceTracker::SurfaceTracker(SurfaceTracker&&) noexcept = default;
SurfaceTracker& SurfaceTracker::operator=(SurfaceTracker&&) noexcept = default;
SurfaceTracker::~SurfaceTracker() = default;
const SurfaceTrackerOptions& SurfaceTracker::options() const { return impl_->options; }
int SurfaceTracker::template_count() const { return static_cast<int>(impl_->templates.size()); }
long long SurfaceTracker::frame() const { return impl_->frame; }

Status SurfaceTracker::check_template(const cv::Mat& grey, cv::Point2d c) const {
  const auto& o = impl_->options;
  if (grey.empty() || grey.type() != CV_8UC1) return Status::failure("needs a grey 8-bit image");
  if (!numbers::finite_point(c)) return Status::failure("not a number");
  const int n = o.template_size_px;
  const double half = (n - 1) / 2.0;
  const int margin = o.gradient.margin();
  const double keep = half + margin + 1;
  if (c.x < keep || c.y < keep || c.x > grey.cols - 1 - keep || c.y > grey.rows - 1 - keep)
    return Status::failure("its " + std::to_string(n) + "x" + std::to_string(n) +
                           " template reaches the image border (keep " + numbers::format_fixed(keep, 0) +
                           " px from the edges of the " + std::to_string(grey.cols) + "x" + std::to_string(grey.rows) +
                           " image)");
  const cv::Rect trect(static_cast<int>(std::lround(c.x - half)), static_cast<int>(std::lround(c.y - half)), n, n);
  if (saturated_fraction(grey, trect, o.saturation_level) > o.max_saturated_fraction)
    return Status::failure("mostly specular highlight (saturated pixels)");
  cv::Mat g;
  tracking::GradientMagnitude gm(o.gradient);
  gm.compute(grey, trect, g);
  const double energy = tracking::mean_gradient(g);
  if (energy < o.min_mean_gradient)
    return Status::failure("too little texture to track (mean gradient " + numbers::format_fixed(energy, 1) +
                           ", needs " + numbers::format_fixed(o.min_mean_gradient, 1) + ")");
  return Status::success();
}

Result<std::vector<TemplateSample>> SurfaceTracker::initialize(const cv::Mat& grey,
                                                                const std::vector<cv::Point2d>& clicks) {
  using R = Result<std::vector<TemplateSample>>;
  Impl& m = *impl_;
  const auto& o = m.options;
  if (grey.empty() || grey.type() != CV_8UC1) return R::failure("surface tracker: needs a grey 8-bit image");
  if (clicks.empty()) return R::failure("no templates: click at least one point");
  const int n = o.template_size_px;
  const int margin = o.gradient.margin();
  m.templates.clear();
  m.samples.clear();
  for (std::size_t i = 0; i < clicks.size(); ++i) {
    const cv::Point2d c = clicks[i];
    const std::string name = "template " + std::to_string(i) + " at " + point_text(c);
    if (!numbers::finite_point(c)) return R::failure(name + ": not a number");
    if (Status ok = check_template(grey, c); !ok) return R::failure(name + ": " + ok.error());
    for (std::size_t j = 0; j < i; ++j)
      if (cv::norm(clicks[j] - c) < o.min_separation_px)
        return R::failure(name + ": the same spot as template " + std::to_string(j) +
                          " (two identical templates; clicks " + numbers::format_fixed(cv::norm(clicks[j] - c), 1) +
                          " px apart)");
    auto t = std::make_unique<Template>(m.bmflc_prototype, o.constant_velocity);
    t->index = static_cast<int>(i);
    // References: 2n patches centred on the click (room for a shrunk or rotated template).
    cv::Mat big;
    cv::getRectSubPix(grey, cv::Size(2 * n + 2 * margin, 2 * n + 2 * margin), c, big, CV_32F);
    t->reference_grey = big(cv::Rect(margin, margin, 2 * n, 2 * n)).clone();
    cv::Mat g;
    tracking::GradientMagnitude(o.gradient).compute(big, cv::Rect(margin, margin, 2 * n, 2 * n), g);
    t->reference_gradient = g.clone();
    if (o.refine_alignment) {
      tracking::TemplateAlignmentOptions a = o.alignment;
      a.template_size = n;
      t->aligner = tracking::TemplateAligner(a);
      cv::Mat weights;
      if (o.alignment_weight_sigma_px > 0.0) {
        const cv::Mat g1 = cv::getGaussianKernel(2 * n, o.alignment_weight_sigma_px, CV_32F);
        weights = g1 * g1.t();
        weights /= weights.at<float>(n, n) > 0 ? static_cast<double>(weights.at<float>(n - 1, n - 1)) : 1.0;
        cv::min(weights, 1.0, weights);
      }
      t->aligner.set_reference(t->reference_grey, weights);
    } else {
      tracking::LogPolarOptions lp;
      lp.template_size = n;
      t->log_polar = tracking::LogPolarRegistration(lp);
      t->log_polar.set_reference(t->reference_grey);
    }
    t->reference_px = c;
    t->position = t->last_good = c;
    t->previous_measured = true;
    t->cvk.reset(c);
    TemplateSample s;
    s.status = TrackStatus::ok;
    s.position_px = s.predicted_px = s.predicted_bmflc_px = s.predicted_cv_px = c;
    s.score = 1.0;
    s.window = window_around(c, o.window_px, grey.size());
    m.samples.push_back(s);
    m.templates.push_back(std::move(t));
  }
  m.frame = 1;
  m.image_size = grey.size();
  return m.samples;
}

tracking::NccMatch SurfaceTracker::Impl::match(const Template& t, const cv::Mat& grey, const cv::Rect& window,
                                               Scratch& w, cv::Point2d& centre) const {
  const int n = options.template_size_px;
  w.gradient.compute(grey, window, w.window_gradient);
  // Template update (eq. 2.9-2.10): the reference gradient scaled and rotated, drift-free.
  tracking::warp_reference(t.reference_gradient, t.scale, t.rotation_deg, n, w.templ);
  // Matching (eq. 2.13-2.16).
  const tracking::NccMatch mt = w.ncc.match(w.window_gradient, w.templ, options.ncc);
  const double half = (n - 1) / 2.0;
  centre = mt.found ? cv::Point2d(window.x + mt.position.x + half, window.y + mt.position.y + half) : kNoPoint;
  return mt;
}

TemplateSample SurfaceTracker::Impl::step(Template& t, const cv::Mat& grey, Scratch& work) const {
  const auto& o = options;
  const int n = o.template_size_px;
  const double half = (n - 1) / 2.0;
  TemplateSample s;
  // Both predictors' forecasts for this frame (thesis eq. 3.12 for the BMFLC: M(n+1) A(n)).
  const cv::Vec2d shift = t.bmflc.predicted_next_displacement();
  s.predicted_bmflc_px = t.previous_measured ? t.position + cv::Point2d(shift[0], shift[1]) : kNoPoint;
  s.predicted_cv_px = t.previous_measured ? t.cvk.predicted_next_position() : kNoPoint;
  cv::Point2d centre = t.lost ? t.last_good : o.predictor == PredictorKind::bmflc ? s.predicted_bmflc_px
                                          : o.predictor == PredictorKind::constant_velocity ? s.predicted_cv_px
                                                                                           : t.position;
  if (!numbers::finite_point(centre)) centre = t.last_good;
  s.predicted_px = centre;
  // Search: the predicted window, widened while the score stays low.
  int side = t.lost ? std::min(o.max_window_px, static_cast<int>(std::lround(o.window_px * o.widen_factor))) : o.window_px;
  const double need = t.lost ? o.reacquire_min_score : o.min_score;
  cv::Point2d found = kNoPoint;
  double score = kNaN;
  LossReason reason = LossReason::low_score;
  while (true) {
    const cv::Rect w = window_around(centre, side, grey.size());
    s.window = w;
    if (w.width < n + 2 || w.height < n + 2) {
      reason = LossReason::left_image;
    } else {
      cv::Point2d c;
      const tracking::NccMatch mt = match(t, grey, w, work, c);
      if (mt.found && mt.score >= need) {
        found = c;
        score = mt.score;
        break;
      }
      if (mt.found) score = mt.score;
      reason = LossReason::low_score;
    }
    if (side >= o.max_window_px) break;
    side = std::min(o.max_window_px, static_cast<int>(std::lround(side * o.widen_factor)));
    s.widened = true;
  }
  double scale = t.scale, rotation = t.rotation_deg;
  cv::Matx22d shape = tracking::linear_of(t.scale, t.rotation_deg);
  if (numbers::finite_point(found)) {
    const cv::Rect trect(static_cast<int>(std::lround(found.x - half)), static_cast<int>(std::lround(found.y - half)), n, n);
    if ((trect & cv::Rect(0, 0, grey.cols, grey.rows)) != trect) {
      found = kNoPoint, reason = LossReason::left_image;
    } else if (saturated_fraction(grey, trect, o.saturation_level) > o.max_saturated_fraction) {
      found = kNoPoint, reason = LossReason::specular;
    } else {
      const cv::Rect inner = (trect - s.window.tl()) & cv::Rect(0, 0, s.window.width, s.window.height);
      if (tracking::mean_gradient(work.window_gradient(inner)) < o.min_mean_gradient)
        found = kNoPoint, reason = LossReason::low_texture;
    }
  }
  if (numbers::finite_point(found) && o.refine_alignment) {
    // Joint refinement of position, scale and rotation (inverse-compositional, similarity).
    const tracking::AlignmentResult a = t.aligner.align(grey, found, t.shape);
    if (a.usable() && a.zncc >= o.min_aligned_score) {
      found = a.transform.centre;
      shape = a.linear;
      scale = a.transform.scale;
      rotation = a.transform.rotation_deg;
      score = a.zncc;
    } else if (a.status == tracking::AlignmentStatus::left_image) {
      found = kNoPoint, reason = LossReason::left_image;
    } else if (a.usable() || a.status == tracking::AlignmentStatus::diverged) {
      // The intensities do not confirm the gradient match: not the landmark.
      found = kNoPoint, reason = LossReason::low_score;
      score = a.zncc;
    }
  } else if (numbers::finite_point(found) && o.log_polar_every_frames > 0 &&
             (t.index + static_cast<int>(frame)) % o.log_polar_every_frames == 0) {
    // Fourier-Mellin update (eq. 2.9-2.10), one pass from the last estimate.
    cv::getRectSubPix(grey, cv::Size(n, n), found, t.current_patch, CV_32F);
    tracking::ScaleRotation prior;
    prior.scale = t.scale;
    prior.rotation_deg = t.rotation_deg;
    const tracking::ScaleRotation sr = t.log_polar.estimate(t.current_patch, prior, 1);
    if (std::isfinite(sr.scale) && std::isfinite(sr.rotation_deg)) scale = sr.scale, rotation = sr.rotation_deg;
  }
  if (numbers::finite_point(found) && (scale < o.min_scale || scale > o.max_scale)) found = kNoPoint, reason = LossReason::bad_transform;
  s.score = score;
  if (!numbers::finite_point(found)) {
    s.status = TrackStatus::lost;
    s.reason = reason;
    s.position_px = kNoPoint;
    s.scale = t.scale;
    s.rotation_deg = t.rotation_deg;
    t.lost = true;
    t.previous_measured = false;
    t.position = kNoPoint;
    t.bmflc.skip();
    t.cvk.skip();
    return s;
  }
  s.status = t.lost ? TrackStatus::reacquired : TrackStatus::ok;
  s.position_px = found;
  s.scale = t.scale = scale;
  s.rotation_deg = t.rotation_deg = rotation;
  t.shape = shape;
  // Predictors: the BMFLC learns the inter-frame displacement d(n) (eq. 3.4, 3.14-3.17),
  // the constant-velocity filter the position.
  if (t.previous_measured) {
    t.bmflc.correct(cv::Vec2d(found.x - t.position.x, found.y - t.position.y));
    t.cvk.correct(found);
  } else {
    t.bmflc.skip();
    t.cvk.reset(found);
  }
  t.position = t.last_good = found;
  t.previous_measured = true;
  t.lost = false;
  return s;
}

std::vector<TemplateSample> SurfaceTracker::track(const cv::Mat& grey) {
  Impl& m = *impl_;
  CV_Assert(grey.type() == CV_8UC1);
  m.samples.assign(m.templates.size(), TemplateSample{});
  if (grey.size() != m.image_size) {
    for (auto& s : m.samples) s.reason = LossReason::left_image, s.position_px = kNoPoint;
    ++m.frame;
    return m.samples;
  }
  const int count = static_cast<int>(m.templates.size());
  const auto steps = [&](const cv::Range& r) {
    std::unique_ptr<Scratch> work = m.scratch->take();
    for (int i = r.start; i < r.end; ++i)
      m.samples[static_cast<std::size_t>(i)] = m.step(*m.templates[static_cast<std::size_t>(i)], grey, *work);
    m.scratch->give(std::move(work));
  };
  if (m.options.threads <= 1 || count <= 1) {
    steps(cv::Range(0, count));
  } else {
    // One stripe per template: OpenCV's pool balances them; each touches only its own state
    // (and a work buffer no other stripe holds at the time).
    cv::parallel_for_(cv::Range(0, count), steps, count);
  }
  ++m.frame;
  return m.samples;
}

}  // namespace palpation::surface
