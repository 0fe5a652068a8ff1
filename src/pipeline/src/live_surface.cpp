#include "pipeline/live_surface.h"

#include <core/numbers.h>
#include <surface/scan_templates.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>

namespace palpation::pipeline {

namespace sf = palpation::surface;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void to_grey(const cv::Mat& image, cv::Mat& grey) {
  if (image.channels() == 1) grey = image;
  else if (image.channels() == 4) cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  else cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
}

QString point_text(cv::Point2d p) {
  return QString::fromStdString("(" + numbers::format_fixed(p.x, 1) + ", " + numbers::format_fixed(p.y, 1) + ")");
}

// Left -> right disparity of the template at `p` on a rectified pair: the best NCC match of
// its patch along the same rows of the right image, within [0, max_disparity] px. NaN when
// the patch leaves the image or the match is weak.
double template_disparity(const cv::Mat& left, const cv::Mat& right, cv::Point2d p, int side, int max_disparity,
                          double min_score) {
  const int half = side / 2;
  const cv::Rect patch(static_cast<int>(std::lround(p.x)) - half, static_cast<int>(std::lround(p.y)) - half, side, side);
  if ((patch & cv::Rect(0, 0, left.cols, left.rows)) != patch) return kNaN;
  const int x0 = std::max(0, patch.x - max_disparity);
  const cv::Rect strip(x0, patch.y, patch.x + side - x0, side);
  if ((strip & cv::Rect(0, 0, right.cols, right.rows)) != strip || strip.width < side) return kNaN;
  cv::Mat score;
  cv::matchTemplate(right(strip), left(patch), score, cv::TM_CCOEFF_NORMED);
  double best = 0;
  cv::Point at;
  cv::minMaxLoc(score, nullptr, &best, nullptr, &at);
  if (!(best >= min_score)) return kNaN;
  return static_cast<double>(patch.x - (x0 + at.x));
}

double median_of(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The region a map without a scan region covers: the templates' bounding box, half a lattice
// step around it.
cv::Rect2d templates_box(const std::vector<sf::TemplateSample>& samples, double margin_px) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& s : samples) {
    if (!s.has_position()) continue;
    x0 = std::min(x0, s.position_px.x), y0 = std::min(y0, s.position_px.y);
    x1 = std::max(x1, s.position_px.x), y1 = std::max(y1, s.position_px.y);
  }
  if (x1 < x0) return {};
  return {x0 - margin_px, y0 - margin_px, x1 - x0 + 2 * margin_px, y1 - y0 + 2 * margin_px};
}

}  // namespace

std::vector<sf::TemplatePair> consecutive_pairs(int template_count) {
  std::vector<sf::TemplatePair> pairs;
  for (int i = 0; i + 1 < template_count; ++i) pairs.push_back({i, i + 1});
  return pairs;
}

// ---------------------------------------------------------------------------------------

class LiveSurface::Impl {
 public:
  Impl(LiveSurface* q, LiveSurfaceOptions options) : q_(q), options_(std::move(options)) {
    auto empty = std::make_shared<SurfaceSnapshot>();
    empty->status = QStringLiteral("no templates: place them on the left view, then Start");
    latest_ = empty;
    worker_ = std::thread([this] { loop(); });
  }

  ~Impl() {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      quit_ = true;
    }
    input_cv_.notify_one();
    if (worker_.joinable()) worker_.join();
  }

  void submit_frame(const std::shared_ptr<const LiveFrame>& frame) {
    if (!frame || frame->left_bgr.empty()) return;
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      ++frames_received_;
      if (!accepting_) return;
      frames_.push_back(frame);
      while (frames_.size() > std::max<std::size_t>(options_.max_pending_frames, 1)) {
        frames_.pop_front();
        ++frames_skipped_;
      }
    }
    input_cv_.notify_one();
  }

  Status start(SurfaceRequest request) {
    const int n = static_cast<int>(request.clicks.size());
    for (const auto& p : request.pairs) {
      if (p.a == p.b) return Status::failure("pair " + std::to_string(p.a) + "-" + std::to_string(p.b) + ": a template with itself");
      if (p.a < 0 || p.b < 0 || p.a >= n || p.b >= n)
        return Status::failure("pair " + std::to_string(p.a) + "-" + std::to_string(p.b) + ": templates are 0.." +
                               std::to_string(n - 1));
    }
    if (request.clicks.empty() && !request.scan_region)
      return Status::failure("no template: click on the surface in the left view (or set a scan region) first");
    if (request.scan_region && !(request.scan_region->width > 0 && request.scan_region->height > 0))
      return Status::failure("scan region: width and height must be positive");
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      request_ = std::move(request);
      frames_.clear();
      accepting_ = true;
    }
    input_cv_.notify_one();
    return Status::success();
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      request_.reset();
      frames_.clear();
      accepting_ = false;
      stop_ = true;
    }
    input_cv_.notify_one();
  }

  std::shared_ptr<const SurfaceSnapshot> take_latest() {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    return std::move(mailbox_);
  }

  std::shared_ptr<const SurfaceSnapshot> latest() const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    return latest_;
  }

  LiveSurfaceStats stats() const {
    LiveSurfaceStats s;
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      s.frames_received = frames_received_;
      s.frames_skipped = frames_skipped_;
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    s.frames_tracked = frames_tracked_;
    s.track = track_ms_.stats();
    s.analysis = analysis_ms_.stats();
    return s;
  }

  const LiveSurfaceOptions& options() const { return options_; }

 private:
  // --- the worker ---
  void loop() {
    for (;;) {
      std::shared_ptr<const LiveFrame> frame;
      std::optional<SurfaceRequest> request;
      bool stop = false;
      {
        std::unique_lock<std::mutex> lock(input_mutex_);
        input_cv_.wait(lock, [&] { return quit_ || stop_ || !frames_.empty(); });
        if (quit_) return;
        stop = std::exchange(stop_, false);
        if (!frames_.empty()) {
          frame = std::move(frames_.front());
          frames_.pop_front();
          if (request_) request = std::exchange(request_, std::nullopt);
        }
      }
      try {
        if (stop) reset(QStringLiteral("stopped"));
        if (request) begin(*request, *frame);
        else if (frame && tracker_) step(*frame);
      } catch (const std::exception& e) {
        fail_start_or_stop(QStringLiteral("surface tracking failed: %1").arg(e.what()), request.has_value());
      } catch (...) {
        fail_start_or_stop(QStringLiteral("surface tracking failed"), request.has_value());
      }
    }
  }

  void fail_start_or_stop(const QString& message, bool starting) {
    reset(message);
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      accepting_ = false;
      frames_.clear();
    }
    if (starting) emit q_->startFinished(false, message);
  }

  void reset(const QString& status) {
    tracker_.reset();
    strain_.clear();
    auto s = std::make_shared<SurfaceSnapshot>();
    s->status = status;
    publish(std::move(s));
  }

  // A start that cannot be made: nothing is tracked any more (a refused restart ends the old
  // tracking too), the snapshot says why.
  void refuse(const QString& message) {
    reset(message);
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      if (!request_) accepting_ = false;  // (unless a newer request came meanwhile)
      frames_.clear();
    }
    emit q_->startFinished(false, message);
  }

  void begin(const SurfaceRequest& request, const LiveFrame& frame) {
    tracker_.reset();
    strain_.clear();
    to_grey(frame.left_bgr, grey_);
    auto tracker = sf::SurfaceTracker::create(options_.tracker);
    if (!tracker) return refuse(QString::fromStdString("surface tracker: " + tracker.error()));
    for (std::size_t i = 0; i < request.clicks.size(); ++i)
      if (Status ok = tracker->check_template(grey_, request.clicks[i]); !ok)
        return refuse(QStringLiteral("template %1 at %2: %3").arg(i).arg(point_text(request.clicks[i]),
                                                                        QString::fromStdString(ok.error())));
    std::vector<cv::Point2d> templates = request.clicks;
    pairs_ = request.pairs.empty() ? consecutive_pairs(static_cast<int>(templates.size())) : request.pairs;
    clicked_ = static_cast<int>(templates.size());
    if (request.scan_region) {
      const auto scan = sf::add_scan_templates(*tracker, grey_, *request.scan_region, templates, pairs_, options_.scan);
      if (scan.pairs_added == 0 && pairs_.empty())
        return refuse(QStringLiteral("scan region: no trackable template pair fits in it (lattice step %1 px)")
                          .arg(options_.scan.spacing_px));
    }
    auto init = tracker->initialize(grey_, templates);
    if (!init) return refuse(QString::fromStdString(init.error()));
    tracker_ = std::make_unique<sf::SurfaceTracker>(std::move(tracker.value()));
    region_ = request.scan_region;
    rectified_ = frame.rectified;
    disparity_px_ = kNaN;
    if (frame.rectified && !frame.right_bgr.empty()) {
      to_grey(frame.right_bgr, right_grey_);
      std::vector<double> d;
      for (const auto& p : templates)
        d.push_back(template_disparity(grey_, right_grey_, p, options_.tracker.template_size_px,
                                       options_.max_disparity_px, options_.min_disparity_score));
      disparity_px_ = median_of(d);
    }
    strain_.assign(pairs_.size(), PairHistory{});
    next_analysis_s_ = frame.time_s + options_.analysis_every_s;
    started_time_s_ = frame.time_s;
    frame_ = 0;
    ranked_.clear();
    map_.reset();
    add_frame(frame.time_s, *init);
    QString message = QStringLiteral("tracking %1 templates").arg(templates.size());
    if (static_cast<int>(templates.size()) > clicked_)
      message += QStringLiteral(" (%1 clicked, %2 from the scan region)").arg(clicked_).arg(templates.size() - clicked_);
    message += pairs_.empty() ? QStringLiteral(", no pair: no strain (place two or more templates)")
                              : QStringLiteral(", %1 pairs").arg(pairs_.size());
    emit q_->startFinished(true, message);
  }

  void step(const LiveFrame& frame) {
    to_grey(frame.left_bgr, grey_);
    if (grey_.size() != first_size_) {
      fail_start_or_stop(QStringLiteral("the frame size changed: surface tracking stopped"), false);
      return;
    }
    const double t0 = now_ms();
    auto samples = tracker_->track(grey_);
    const double t1 = now_ms();
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      track_ms_.add_ms(t1 - t0);
      ++frames_tracked_;
    }
    add_frame(frame.time_s, std::move(samples));
  }

  struct PairHistory {
    double reference_distance = kNaN;  // ds(n0), eq. 3.18
    cv::Point2d midpoint_px{kNaN, kNaN};  // at n0
    std::deque<StrainPoint> series;    // over history_s
  };

  void add_frame(double time_s, std::vector<sf::TemplateSample> samples) {
    if (frame_ == 0) first_size_ = grey_.size();
    auto snap = std::make_shared<SurfaceSnapshot>();
    snap->strain_now.resize(pairs_.size(), kNaN);
    for (std::size_t p = 0; p < pairs_.size(); ++p) {
      const auto& a = samples[static_cast<std::size_t>(pairs_[p].a)];
      const auto& b = samples[static_cast<std::size_t>(pairs_[p].b)];
      PairHistory& h = strain_[p];
      double e = kNaN;
      if (a.has_position() && b.has_position()) {
        const double d = cv::norm(a.position_px - b.position_px);
        if (!std::isfinite(h.reference_distance) && d > 0) {
          h.reference_distance = d;
          h.midpoint_px = 0.5 * (a.position_px + b.position_px);
        }
        if (std::isfinite(h.reference_distance)) e = d / h.reference_distance - 1.0;  // eq. 3.18
      }
      snap->strain_now[p] = e;
      h.series.push_back({time_s, e});
      while (!h.series.empty() && h.series.front().time_s < time_s - options_.history_s) h.series.pop_front();
    }
    if (time_s >= next_analysis_s_) {
      analyse(samples);
      next_analysis_s_ = time_s + options_.analysis_every_s;
    }
    snap->tracking = true;
    snap->frame = frame_++;
    snap->time_s = time_s;
    snap->started_time_s = started_time_s_;
    snap->rectified = rectified_;
    snap->clicked = clicked_;
    snap->template_size_px = options_.tracker.template_size_px;
    snap->pairs = pairs_;
    snap->ranked = ranked_;
    snap->map = map_;
    snap->disparity_px = disparity_px_;
    for (std::size_t p = 0; p < std::min(pairs_.size(), options_.plot_pairs); ++p) {
      std::vector<StrainPoint> s;
      for (const auto& x : strain_[p].series)
        if (x.time_s >= time_s - options_.plot_window_s) s.push_back(x);
      snap->strain_series.push_back(std::move(s));
    }
    for (const auto& s : samples) {
      if (s.status == sf::TrackStatus::ok) ++snap->ok;
      else if (s.status == sf::TrackStatus::reacquired) ++snap->reacquired;
      else ++snap->lost;
    }
    snap->status = QStringLiteral("%1 templates: %2 ok, %3 reacquired, %4 lost").arg(samples.size()).arg(snap->ok)
                       .arg(snap->reacquired).arg(snap->lost);
    if (pairs_.empty()) snap->status += QStringLiteral("; no pair: no strain");
    else if (ranked_.empty()) snap->status += QStringLiteral("; strain ranking after %1 s").arg(options_.analysis_every_s);
    snap->samples = std::move(samples);
    publish(std::move(snap));
  }

  // Swings over the window, ranks (eq. 3.19's comparison), and the damping map.
  void analyse(const std::vector<sf::TemplateSample>& samples) {
    const double t0 = now_ms();
    std::vector<sf::StrainSwing> swings;
    std::vector<cv::Point2d> mids;
    for (const auto& h : strain_) {
      std::vector<double> v;
      for (const auto& x : h.series) v.push_back(x.strain);
      swings.push_back(sf::strain_swing(v));
      mids.push_back(h.midpoint_px);
    }
    ranked_ = sf::rank_pairs(pairs_, swings, mids, options_.min_strain_samples);
    map_.reset();
    if (pairs_.size() >= 2) {
      const cv::Rect2d region = region_ ? *region_ : templates_box(samples, 0.5 * options_.scan.spacing_px);
      if (region.width > 0 && region.height > 0) map_ = sf::damping_map(region, ranked_, options_.damping);
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    analysis_ms_.add_ms(now_ms() - t0);
  }

  void publish(std::shared_ptr<SurfaceSnapshot> snap) {
    bool was_empty = false;
    {
      std::lock_guard<std::mutex> lock(snapshot_mutex_);
      snap->version = ++version_;
      latest_ = snap;
      was_empty = !mailbox_;
      mailbox_ = std::move(snap);
    }
    if (was_empty) emit q_->snapshotAvailable();
  }

  LiveSurface* q_;
  const LiveSurfaceOptions options_;
  std::thread worker_;

  // Guards the input queue, the request and the flags.
  mutable std::mutex input_mutex_;
  std::condition_variable input_cv_;
  std::deque<std::shared_ptr<const LiveFrame>> frames_;
  std::optional<SurfaceRequest> request_;
  bool accepting_ = false, stop_ = false, quit_ = false;
  std::int64_t frames_received_ = 0, frames_skipped_ = 0;

  // Guards the published snapshots.
  mutable std::mutex snapshot_mutex_;
  std::shared_ptr<const SurfaceSnapshot> latest_, mailbox_;
  std::int64_t version_ = 0;

  // Guards the timing figures.
  mutable std::mutex stats_mutex_;
  LatencyWindow track_ms_{2000}, analysis_ms_{2000};
  std::int64_t frames_tracked_ = 0;

  // The worker's own state (no lock: only the worker touches it).
  std::unique_ptr<sf::SurfaceTracker> tracker_;
  cv::Mat grey_, right_grey_;
  cv::Size first_size_;
  std::vector<sf::TemplatePair> pairs_;
  int clicked_ = 0;
  std::optional<cv::Rect2d> region_;
  bool rectified_ = false;
  double disparity_px_ = kNaN;
  std::vector<PairHistory> strain_;
  std::vector<sf::PairStrain> ranked_;
  std::optional<sf::DampingMap> map_;
  double next_analysis_s_ = 0.0;
  double started_time_s_ = 0.0;
  std::int64_t frame_ = 0;
};

LiveSurface::LiveSurface(LiveSurfaceOptions options, QObject* parent)
    : QObject(parent), impl_(std::make_unique<Impl>(this, std::move(options))) {
  qRegisterMetaType<std::shared_ptr<const SurfaceSnapshot>>();
}

LiveSurface::~LiveSurface() = default;

void LiveSurface::submit_frame(const std::shared_ptr<const LiveFrame>& frame) { impl_->submit_frame(frame); }
Status LiveSurface::start(SurfaceRequest request) { return impl_->start(std::move(request)); }
void LiveSurface::stop() { impl_->stop(); }
std::shared_ptr<const SurfaceSnapshot> LiveSurface::take_latest() { return impl_->take_latest(); }
std::shared_ptr<const SurfaceSnapshot> LiveSurface::latest() const { return impl_->latest(); }
LiveSurfaceStats LiveSurface::stats() const { return impl_->stats(); }
const LiveSurfaceOptions& LiveSurface::options() const { return impl_->options(); }

// ---------------------------------------------------------------------------------------

namespace {

// Blue (stretches like the rest) -> red (damped: stretches least), as the stiffness map's
// colours (stiff = red).
cv::Vec3b damping_colour(double v, double top) {
  const double u = top > 0 ? std::clamp(v / top, 0.0, 1.0) : 0.0;
  return cv::Vec3b(static_cast<uchar>(255 * (1 - u)), static_cast<uchar>(60), static_cast<uchar>(255 * u));
}

void draw_damping_map(cv::Mat& bgr, const sf::DampingMap& map, double shift_x_px) {
  double top = 0;
  for (int r = 0; r < map.damping.rows; ++r)
    for (int c = 0; c < map.damping.cols; ++c)
      if (std::isfinite(map.damping.at<float>(r, c))) top = std::max(top, static_cast<double>(map.damping.at<float>(r, c)));
  const double cell = map.cell_px;
  for (int r = 0; r < map.damping.rows; ++r)
    for (int c = 0; c < map.damping.cols; ++c) {
      const float v = map.damping.at<float>(r, c);
      if (!std::isfinite(v) || v <= 0) continue;  // only where the surface stretches less than typical
      const int x0 = static_cast<int>(std::lround(map.region_px.x + c * cell + shift_x_px));
      const int y0 = static_cast<int>(std::lround(map.region_px.y + r * cell));
      const cv::Rect cellr = cv::Rect(x0, y0, static_cast<int>(std::ceil(cell)), static_cast<int>(std::ceil(cell))) &
                             cv::Rect(0, 0, bgr.cols, bgr.rows);
      if (cellr.empty()) continue;
      const cv::Vec3b col = damping_colour(v, top);
      cv::Mat roi = bgr(cellr);
      cv::addWeighted(roi, 0.55, cv::Mat(roi.size(), roi.type(), cv::Scalar(col[0], col[1], col[2])), 0.45, 0.0, roi);
    }
  const auto& s = map.stiff;
  if (s.found) {
    const cv::Rect box(static_cast<int>(std::lround(s.box_px.x + shift_x_px)), static_cast<int>(std::lround(s.box_px.y)),
                       static_cast<int>(std::lround(s.box_px.width)), static_cast<int>(std::lround(s.box_px.height)));
    cv::rectangle(bgr, box, cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
    cv::putText(bgr, "palpate here (" + numbers::format_fixed(s.confidence, 2) + ")",
                cv::Point(box.x, std::max(12, box.y - 6)), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 255), 1,
                cv::LINE_AA);
  }
}

}  // namespace

void draw_surface_overlay(cv::Mat& bgr, const SurfaceSnapshot& s, double shift_x_px, bool windows) {
  if (bgr.empty() || bgr.type() != CV_8UC3 || !std::isfinite(shift_x_px)) return;
  if (s.map) draw_damping_map(bgr, *s.map, shift_x_px);
  const int side = s.template_size_px;
  for (std::size_t i = 0; i < s.samples.size(); ++i) {
    const auto& t = s.samples[i];
    const cv::Scalar colour = t.status == sf::TrackStatus::ok           ? cv::Scalar(60, 220, 60)
                              : t.status == sf::TrackStatus::reacquired ? cv::Scalar(0, 170, 255)
                                                                    : cv::Scalar(40, 40, 230);
    if (windows && t.window.area() > 0)
      cv::rectangle(bgr, t.window + cv::Point(static_cast<int>(std::lround(shift_x_px)), 0), colour, 1, cv::LINE_4);
    if (!t.has_position()) continue;
    const cv::Point c(static_cast<int>(std::lround(t.position_px.x + shift_x_px)), static_cast<int>(std::lround(t.position_px.y)));
    const int h = static_cast<int>(std::lround(side * t.scale / 2));
    cv::rectangle(bgr, cv::Rect(c.x - h, c.y - h, 2 * h, 2 * h), colour, 1, cv::LINE_AA);
    cv::drawMarker(bgr, c, colour, cv::MARKER_CROSS, 8, 1, cv::LINE_AA);
    if (static_cast<int>(i) < s.clicked)
      cv::putText(bgr, std::to_string(i), c + cv::Point(h + 2, -h), cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv::LINE_AA);
  }
}

}  // namespace palpation::pipeline
