#include "pipeline/live_pipeline.h"

#include "pipeline/force_track_join.h"
#include "pipeline/right_eye_composer.h"
#include "pipeline/session_analysis.h"
#include "pipeline/track_csv.h"

#include <core/numbers.h>
#include <stiffness/report.h>
#include <tracking/rectifier.h>
#include <tracking/triangulation.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <locale>
#include <algorithm>
#include <charconv>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

namespace palpation::pipeline {

namespace fs = std::filesystem;
namespace st = palpation::stiffness;
namespace tr = palpation::tracking;

const char* to_string(ToolState s) {
  switch (s) {
    case ToolState::idle: return "idle";
    case ToolState::ok: return "ok";
    case ToolState::lost: return "lost";
    case ToolState::reacquired: return "reacquired";
  }
  return "?";
}

void register_pipeline_metatypes() {
  qRegisterMetaType<std::shared_ptr<const LiveFrame>>("std::shared_ptr<const palpation::pipeline::LiveFrame>");
  qRegisterMetaType<std::shared_ptr<const PalpationSnapshot>>(
      "std::shared_ptr<const palpation::pipeline::PalpationSnapshot>");
}

// ---------------------------------------------------------------------------------------

void LatencyWindow::add_ms(double ms) {
  if (!std::isfinite(ms)) return;
  if (capacity_ == 0) capacity_ = 1;
  if (values_.size() < capacity_) {
    values_.push_back(ms);
  } else {
    values_[next_] = ms;
    next_ = (next_ + 1) % capacity_;
  }
  ++count_;
  max_ms_ = std::isfinite(max_ms_) ? std::max(max_ms_, ms) : ms;
}

LatencyStats LatencyWindow::stats() const {
  LatencyStats s;
  s.count = count_;
  if (values_.empty()) return s;
  std::vector<double> v = values_;
  auto at = [&](double q) {
    const auto k = static_cast<std::size_t>(std::min<double>(std::floor(q * static_cast<double>(v.size())), static_cast<double>(v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return v[k];
  };
  s.p50_ms = at(0.50);
  s.p99_ms = at(0.99);
  s.max_ms = max_ms_;
  return s;
}

namespace {

// A click's coordinate: core's strict number, a leading '+' allowed.
bool parse_double(const std::string& s, double& out) {
  return numbers::parse_double(!s.empty() && s.front() == '+' ? std::string_view(s).substr(1) : std::string_view(s), out);
}

}  // namespace

Result<ClickSpec> parse_click_spec(const std::string& text) {
  const auto bad = [&] { return Result<ClickSpec>::failure("--click '" + text + "' is not X,Y or X,Y@S"); };
  ClickSpec c;
  std::string xy = text;
  if (const auto at = text.find('@'); at != std::string::npos) {
    xy = text.substr(0, at);
    double s = 0;
    if (!parse_double(text.substr(at + 1), s)) return bad();
    if (s < 0) return Result<ClickSpec>::failure("--click '" + text + "': the time S must be >= 0 s");
    c.at_time_s = s;
  }
  const auto comma = xy.find(',');
  if (comma == std::string::npos || !parse_double(xy.substr(0, comma), c.px.x) ||
      !parse_double(xy.substr(comma + 1), c.px.y))
    return bad();
  return c;
}

std::string latency_text(const std::string& name, const LatencyStats& l) {
  return name + "_count=" + std::to_string(l.count) + "\n" + name + "_p50_ms=" + format_fixed(l.p50_ms, 3) + "\n" + name +
         "_p99_ms=" + format_fixed(l.p99_ms, 3) + "\n" + name + "_max_ms=" + format_fixed(l.max_ms, 3) + "\n";
}

std::string stats_text(const LivePipelineStats& s) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  auto lat = [&](const char* name, const LatencyStats& l) { o << latency_text(name, l); };
  o << "pipeline_pairs_received=" << s.pairs_received << "\npipeline_pairs_processed=" << s.pairs_processed
    << "\npipeline_pairs_skipped=" << s.pairs_skipped << "\npipeline_pairs_invalid=" << s.pairs_invalid
    << "\npipeline_worker_errors=" << s.worker_errors << "\npipeline_pairs_while_tracking=" << s.pairs_while_tracking
    << "\npipeline_pairs_tracked_ok=" << s.pairs_tracked_ok << "\npipeline_pairs_lost=" << s.pairs_lost
    << "\npipeline_pairs_reacquired=" << s.pairs_reacquired << "\npipeline_force_samples=" << s.force_samples
    << "\npipeline_force_rows_analysed=" << s.force_rows_analysed << "\npipeline_presses=" << s.presses
    << "\npipeline_retained_force_rows=" << s.retained_force_rows << "\npipeline_frames_not_taken=" << s.frames_not_taken
    << "\n";
  lat("pipeline_process", s.process);
  lat("pipeline_frame_age", s.frame_age);
  lat("pipeline_press_latency", s.press_latency);
  lat("pipeline_analysis", s.analysis);
  return o.str();
}

// ---------------------------------------------------------------------------------------

class LivePipeline::Impl {
 public:
  Impl(LivePipeline* q, std::optional<tr::StereoCalibration> calibration, std::shared_ptr<const Clock> clock,
       LivePipelineOptions options)
      : q_(q), options_(std::move(options)), clock_(std::move(clock)), calibration_(std::move(calibration)) {
    target_force_n_ = options_.palpation.analysis.segmentation.target_force_n;
    if (calibration_) {
      auto g = tr::geometry_from_projections(calibration_->P1, calibration_->P2);
      if (g) geometry_ = *g;
      else calibration_error_ = QString::fromStdString("calibration: " + g.error());
    }
    if (!options_.output_dir.empty()) open_outputs();
    snapshot_ = std::make_shared<PalpationSnapshot>();
    tracking_thread_ = std::thread([this] { tracking_loop(); });
    analysis_thread_ = std::thread([this] { analysis_loop(); });
  }

  ~Impl() { finish(); }

  // --- inputs (any thread) ---
  void submit_pair(const hal::StereoPair& pair) {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      if (finishing_) return;
      pairs_.push_back({pair, clock_->now_s()});
      while (pairs_.size() > std::max<std::size_t>(options_.max_pending_pairs, 1)) {
        pairs_.pop_front();
        ++pairs_skipped_;
      }
      ++pairs_received_;
    }
    input_cv_.notify_one();
  }

  void submit_force(const std::vector<hal::ForceSample>& samples) {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      if (finishing_) return;
      force_.insert(force_.end(), samples.begin(), samples.end());
      force_received_ += static_cast<std::int64_t>(samples.size());
    }
    input_cv_.notify_one();
  }

  void request_click(cv::Point2d px, double at_s, bool raw) {
    std::lock_guard<std::mutex> lock(input_mutex_);
    click_ = Click{px, at_s, raw};
  }

  void stop_tracking() {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      click_.reset();
      stop_tracking_ = true;
    }
    input_cv_.notify_one();
  }

  // A discontinuity in the input (a replay seeked): what is queued is dropped, the tracker
  // stops, the force/track join and the online analysis start afresh.
  void restart_stream() {
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      pairs_.clear();
      force_.clear();
      click_.reset();
      stop_tracking_ = true;
      restart_stream_ = true;
    }
    input_cv_.notify_one();
    reset_map();
  }

  void wait_until_idle() {
    {
      std::unique_lock<std::mutex> lock(input_mutex_);
      idle_cv_.wait(lock, [&] {
        return tracking_done_ || (pairs_.empty() && force_.empty() && !stop_tracking_ && !tracking_busy_);
      });
    }
    std::unique_lock<std::mutex> lock(rows_mutex_);
    rows_idle_cv_.wait(lock, [&] {
      return analysis_done_ ||
             (pending_rows_.size() == 0 && pending_disparities_.empty() && !reset_requested_ && !analysis_busy_);
    });
  }

  std::shared_ptr<const LiveFrame> take_latest_frame() {
    std::lock_guard<std::mutex> lock(mailbox_mutex_);
    return std::move(mailbox_);
  }

  void reset_map() {
    {
      std::lock_guard<std::mutex> lock(rows_mutex_);
      reset_requested_ = true;
    }
    rows_cv_.notify_one();
  }

  void set_reference_map(const st::StiffnessMap& map, double d) {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    if (map.image_size.area() > 0) reference_ = std::make_shared<const PublishedMap>(PublishedMap{map, d});
    else reference_.reset();
    ++reference_version_;
  }

  void set_target_force_n(double n) {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    target_force_n_ = n;  // the cue; the analysis keeps the target it started with
  }

  Status finish() {
    // One caller at a time, and never a worker (a slot on a direct connection): it joins them.
    const auto self = std::this_thread::get_id();
    if (self == tracking_thread_.get_id() || self == analysis_thread_.get_id())
      return Status::failure("live pipeline: finish() called from its own worker");
    std::lock_guard<std::mutex> finish_lock(finish_mutex_);
    if (finished_) return finish_status_;
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      finishing_ = true;
    }
    input_cv_.notify_all();
    if (tracking_thread_.joinable()) tracking_thread_.join();  // hands the last rows over with finish
    if (analysis_thread_.joinable()) analysis_thread_.join();
    finish_status_ = write_outputs();
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      if (finish_status_ && !worker_error_.empty()) finish_status_ = Status::failure(worker_error_);
    }
    finished_ = true;
    return finish_status_;
  }

  Status output_status() const { return output_error_.empty() ? Status::success() : Status::failure(output_error_); }

  LivePipelineStats stats() const {
    LivePipelineStats s;
    {
      std::lock_guard<std::mutex> lock(input_mutex_);
      s.pairs_received = pairs_received_;
      s.pairs_skipped = pairs_skipped_;
      s.force_samples = force_received_;
    }
    std::lock_guard<std::mutex> lock(stats_mutex_);
    s.pairs_processed = counters_.pairs_processed;
    s.pairs_invalid = counters_.pairs_invalid;
    s.worker_errors = counters_.worker_errors;
    s.pairs_tracked_ok = counters_.pairs_tracked_ok;
    s.pairs_lost = counters_.pairs_lost;
    s.pairs_reacquired = counters_.pairs_reacquired;
    s.pairs_while_tracking = counters_.pairs_while_tracking;
    s.force_rows_analysed = counters_.force_rows_analysed;
    s.presses = counters_.presses;
    s.retained_force_rows = counters_.retained_force_rows;
    {
      std::lock_guard<std::mutex> mailbox_lock(mailbox_mutex_);
      s.frames_not_taken = frames_not_taken_;
    }
    s.process = process_ms_.stats();
    s.frame_age = frame_age_ms_.stats();
    s.press_latency = press_latency_ms_.stats();
    s.analysis = analysis_ms_.stats();
    return s;
  }

  std::shared_ptr<const PalpationSnapshot> snapshot() const {
    std::lock_guard<std::mutex> lock(snapshot_mutex_);
    return snapshot_;
  }

  std::optional<tr::RectifiedGeometry> geometry() const {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    return geometry_;
  }

  QString calibration_error() const {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    return calibration_error_;
  }

  const LivePipelineOptions& options() const { return options_; }

 private:
  struct Click {
    cv::Point2d px;
    double at_s;
    bool raw;
  };
  struct QueuedPair {
    hal::StereoPair pair;
    double received_s;
  };
  struct PublishedMap {
    st::StiffnessMap map;
    double mean_disparity_px;
  };
  struct Disparity {
    double time_s, disparity_px;
  };

  // ---------------- tracking worker ----------------
  void tracking_loop() {
    for (;;) {
      std::optional<QueuedPair> pair;
      std::vector<hal::ForceSample> force;
      bool stop_tracking = false, finishing = false, restart = false;
      {
        std::unique_lock<std::mutex> lock(input_mutex_);
        input_cv_.wait(lock, [&] { return finishing_ || !pairs_.empty() || !force_.empty() || stop_tracking_; });
        // One pair per round: pairs that arrive meanwhile queue behind it, so the queue's
        // bound (max_pending_pairs) is the most a frame can wait.
        if (!pairs_.empty()) {
          pair = std::move(pairs_.front());
          pairs_.pop_front();
        }
        force.swap(force_);
        stop_tracking = stop_tracking_;
        stop_tracking_ = false;
        restart = restart_stream_;
        restart_stream_ = false;
        finishing = finishing_ && pairs_.empty();  // a click waits for its pair (due_click, per pair)
        tracking_busy_ = true;
      }
      // No exception leaves the worker: a failure is reported, tracking stops, the loop goes on.
      try {
        if (stop_tracking) {
          tracker_.reset();
          contact_mm_.reset();
        }
        if (restart) {
          joiner_ = ForceTrackJoiner(kMaxTrackGapS);
          latest_force_.reset();
          disparities_.clear();
        }
        for (const auto& s : force) {
          joiner_.add_force(s);
          if (s.force_valid && std::isfinite(s.f_n)) latest_force_ = s;
        }
        if (pair) process_pair(*pair);
      } catch (const std::exception& e) {
        worker_failed(std::string("tracking: ") + e.what());
        tracker_.reset();
      }
      st::PalpationLog rows;
      joiner_.take(rows, finishing);
      hand_to_analysis(std::move(rows), finishing);
      {
        std::lock_guard<std::mutex> lock(input_mutex_);
        tracking_busy_ = false;
        if (finishing) tracking_done_ = true;
      }
      idle_cv_.notify_all();
      if (finishing) return;
    }
  }

  // A worker's unexpected failure (an OpenCV exception on a malformed frame, out of memory):
  // one line for the window and finish(), never a crash of the workstation.
  void worker_failed(const std::string& what) {
    const std::string line = what.substr(0, what.find('\n'));
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      if (worker_error_.empty()) worker_error_ = line;
      ++counters_.worker_errors;
    }
    emit q_->pipelineError(QString::fromStdString(line));
  }

  std::optional<Click> due_click(double pair_time_s) {
    std::lock_guard<std::mutex> lock(input_mutex_);
    if (!click_ || pair_time_s < click_->at_s) return std::nullopt;
    auto c = click_;
    click_.reset();
    return c;
  }

  void ensure_rectifier(cv::Size size) {
    if (rectifier_checked_) return;
    rectifier_checked_ = true;
    if (!calibration_ || !geometry_) return;
    auto r = tr::StereoRectifier::create(*calibration_, size);
    std::lock_guard<std::mutex> lock(stats_mutex_);
    if (!r) {
      calibration_error_ = QString::fromStdString("calibration: " + r.error());
      geometry_.reset();  // no tracking on frames the calibration does not describe
      return;
    }
    rectifier_ = std::move(r.value());
  }

  static void to_bgr(const cv::Mat& in, cv::Mat& out) {
    if (in.channels() == 1) cv::cvtColor(in, out, cv::COLOR_GRAY2BGR);
    else if (in.channels() == 4) cv::cvtColor(in, out, cv::COLOR_BGRA2BGR);
    else in.copyTo(out);
  }

  // Starts a tracker at the click, or says why not; a running track goes on after a refusal.
  void try_click(const Click& c, const cv::Mat& grey_l, const cv::Mat& grey_r, const cv::Mat& bgr_l,
                 tr::TrackSample& sample, bool& have_sample) {
    auto answer = [&](bool ok, const std::string& msg) { emit q_->clickFinished(ok, QString::fromStdString(msg)); };
    if (!geometry_ || !rectifier_) {
      std::string why;
      {
        std::lock_guard<std::mutex> lock(stats_mutex_);
        why = calibration_error_.toStdString();
      }
      answer(false, "cannot track: " + (why.empty() ? std::string("no stereo calibration (--calib FILE)") : why));
      return;
    }
    cv::Point2d px = c.px;
    if (c.raw) {
      const auto r = rectifier_->rectify_points(0, {cv::Point2f(static_cast<float>(px.x), static_cast<float>(px.y))});
      px = cv::Point2d(r[0].x, r[0].y);
    }
    const std::string where = "(" + format_fixed(px.x, 1) + ", " + format_fixed(px.y, 1) + ")";
    if (!(px.x >= 0 && px.y >= 0 && px.x < grey_l.cols && px.y < grey_l.rows)) {
      answer(false, std::string("click ") + where + " is outside the " + std::to_string(grey_l.cols) + "x" +
                        std::to_string(grey_l.rows) + " image");
      return;
    }
    auto tracker = std::make_unique<tr::ToolTipTracker>(options_.tracker);
    auto init = tracker->initialize(grey_l, grey_r, px, *geometry_, bgr_l);
    if (!init) {
      answer(false, "not tracking: " + init.error());  // a running track goes on
      return;
    }
    tracker_ = std::move(tracker);
    contact_mm_.reset();
    sample = *init;
    have_sample = true;
    answer(true, std::string("tracking the tool tip from ") + where + " (mask: " + tracker_->mask_source() + ")");
  }

  void process_pair(const QueuedPair& qp) {
    const hal::StereoPair& pair = qp.pair;
    const auto usable = [](const cv::Mat& m) {  // 8-bit grey, BGR or BGRA, as the grabbers deliver
      return !m.empty() && m.depth() == CV_8U && (m.channels() == 1 || m.channels() == 3 || m.channels() == 4);
    };
    if (!usable(pair.left.image) || !usable(pair.right.image) || pair.left.image.size() != pair.right.image.size()) {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++counters_.pairs_invalid;  // counted, so received = processed + skipped + invalid
      return;
    }
    auto frame = std::make_shared<LiveFrame>();
    frame->pair_index = pair.index;
    frame->left_frame = pair.left.index;
    frame->time_s = pair.left.time_s;
    frame->received_s = qp.received_s;
    ensure_rectifier(pair.left.image.size());
    if (rectifier_ && rectifier_->rectify(pair.left.image, pair.right.image, rect_l_, rect_r_)) {
      to_bgr(rect_l_, frame->left_bgr);
      to_bgr(rect_r_, frame->right_bgr);
      frame->rectified = true;
    } else {
      to_bgr(pair.left.image, frame->left_bgr);
      to_bgr(pair.right.image, frame->right_bgr);
    }
    cv::cvtColor(frame->left_bgr, grey_l_, cv::COLOR_BGR2GRAY);
    cv::cvtColor(frame->right_bgr, grey_r_, cv::COLOR_BGR2GRAY);

    tr::TrackSample sample;  // lost, no numbers
    bool have_sample = false;
    if (auto click = due_click(pair.left.time_s)) try_click(*click, grey_l_, grey_r_, frame->left_bgr, sample, have_sample);
    if (!have_sample && tracker_) {
      sample = tracker_->track(grey_l_, grey_r_, pair.left.time_s - last_time_s_);
      have_sample = true;
    }
    last_time_s_ = pair.left.time_s;

    // The tool as drawn.
    ToolView& v = frame->tool;
    if (tracker_) {
      v.state = sample.status == tr::TrackStatus::ok          ? ToolState::ok
                : sample.status == tr::TrackStatus::reacquired ? ToolState::reacquired
                                                              : ToolState::lost;
      v.reason = sample.reason;
      if (sample.has_values()) {
        v.left_px = sample.left_px;
        v.right_px = sample.right_px;
        v.position_mm = sample.position;
        v.box_side_px = options_.tracker.template_size * (sample.scale > 0 ? sample.scale : 1.0);
        v.rotation_deg = sample.rotation_deg;
      }
    }
    if (latest_force_ && frame->time_s - latest_force_->time_s <= options_.force_stale_s) frame->force = latest_force_;
    update_live_depth(v, frame->force);

    // The row of track.csv, and the position the analysis joins with the force: only ok rows
    // carry numbers (as palpation track writes them), so live and offline read the same track.
    const bool ok = sample.status == tr::TrackStatus::ok;
    const double nan = std::nan("");
    joiner_.add_track({pair.left.time_s, ok ? sample.position : cv::Point3d(nan, nan, nan),
                       ok ? sample.left_px : cv::Point2d(nan, nan)});
    if (ok) disparities_.push_back({pair.left.time_s, sample.disparity_px});
    if (track_csv_) *track_csv_ << track_csv_row(pair.left.index, pair.left.time_s, sample) << "\n";
    if (last_left_.empty() || frame_count_ % 30 == 0) last_left_ = frame->left_bgr;  // the map's canvas
    if (image_size_.area() == 0) image_size_ = frame->left_bgr.size();

    if (options_.compose_right_eye) {
      frame->right_bgr.copyTo(frame->right_eye_bgr);
      compose(frame->right_eye_bgr, *frame);
    }
    frame->processed_s = clock_->now_s();
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++counters_.pairs_processed;
      if (tracker_) {
        ++counters_.pairs_while_tracking;
        counters_.pairs_tracked_ok += v.state == ToolState::ok;
        counters_.pairs_lost += v.state == ToolState::lost;
        counters_.pairs_reacquired += v.state == ToolState::reacquired;
      }
      process_ms_.add_ms((frame->processed_s - frame->received_s) * 1000.0);
      frame_age_ms_.add_ms((frame->processed_s - frame->time_s) * 1000.0);
    }
    ++frame_count_;
    bool notify = false;
    {
      std::lock_guard<std::mutex> lock(mailbox_mutex_);
      notify = !mailbox_;
      if (mailbox_) ++frames_not_taken_;
      mailbox_ = frame;
    }
    if (notify) emit q_->frameAvailable();
    emit q_->frameReady(std::move(frame));
  }

  // Indentation readout while pressing: distance from where the tip was when the force
  // passed contact_force_n (the exact depth comes with the press's fit, after it ends).
  void update_live_depth(ToolView& v, const std::optional<hal::ForceSample>& force) {
    const bool has_pos = std::isfinite(v.position_mm.x) && v.state != ToolState::idle;
    const bool pressing = force && force->f_n >= options_.contact_force_n;
    if (!has_pos) return;  // no number; the reference stays for a short loss
    if (!pressing) {
      contact_mm_ = v.position_mm;  // the last free position: where the contact begins
      return;
    }
    if (contact_mm_) v.depth_mm = cv::norm(v.position_mm - *contact_mm_);  // none: tracked from mid-press
  }

  void compose(cv::Mat& bgr, const LiveFrame& f) {
    std::shared_ptr<const PalpationSnapshot> snap;
    std::shared_ptr<const PublishedMap> reference;  // shared: no copy of the map per frame
    std::int64_t reference_version = 0;
    double target = 8.0;
    {
      std::lock_guard<std::mutex> lock(snapshot_mutex_);
      snap = snapshot_;
      reference = reference_;
      reference_version = reference_version_;
      target = target_force_n_;
    }
    RightEyeCueOptions cue;
    cue.target_n = target;
    cue.tolerance_n = options_.target_tolerance_n;
    cue.safety_max_n = options_.safety_max_n;
    const bool live_points = snap->analysis && !snap->analysis->points.empty();
    if (live_points) composer_.set_moved_map(snap->map, snap->mean_disparity_px, snap->right_map, snap->version * 2);
    else if (reference) composer_.set_map(reference->map, reference->mean_disparity_px, reference_version * 2 + 1);
    else composer_.clear_map();
    composer_.draw(bgr, f.tool, f.force, cue, f.rectified);
  }

  void hand_to_analysis(st::PalpationLog rows, bool finishing) {
    {
      std::lock_guard<std::mutex> lock(rows_mutex_);
      auto& p = pending_rows_;
      p.time_s.insert(p.time_s.end(), rows.time_s.begin(), rows.time_s.end());
      p.force_n.insert(p.force_n.end(), rows.force_n.begin(), rows.force_n.end());
      p.tool_mm.insert(p.tool_mm.end(), rows.tool_mm.begin(), rows.tool_mm.end());
      p.image_px.insert(p.image_px.end(), rows.image_px.begin(), rows.image_px.end());
      pending_disparities_.insert(pending_disparities_.end(), disparities_.begin(), disparities_.end());
      if (pending_image_size_.area() == 0) pending_image_size_ = image_size_;
      if (!last_left_.empty()) pending_canvas_ = last_left_;
      analysis_finishing_ = finishing;
    }
    disparities_.clear();
    rows_cv_.notify_one();
  }

  // ---------------- analysis worker ----------------
  void analysis_loop() {
    for (;;) {
      st::PalpationLog rows;
      std::vector<Disparity> disp;
      bool finishing = false, reset = false;
      cv::Size size;
      {
        std::unique_lock<std::mutex> lock(rows_mutex_);
        rows_cv_.wait(lock, [&] { return analysis_finishing_ || reset_requested_ || pending_rows_.size() > 0 || !pending_disparities_.empty(); });
        std::swap(rows, pending_rows_);
        disp.swap(pending_disparities_);
        finishing = analysis_finishing_;
        reset = reset_requested_;
        reset_requested_ = false;
        size = pending_image_size_;
        if (!pending_canvas_.empty()) canvas_ = pending_canvas_;
        analysis_busy_ = true;
      }
      if (reset) {
        if (online_) online_->reset();
        disparity_history_.clear();
        publish();
      }
      disparity_history_.insert(disparity_history_.end(), disp.begin(), disp.end());
      // Bounded: contacts older than the online analysis's own history cannot become points.
      const double keep_s = options_.palpation.statistics_window_s + 30.0;
      while (!disparity_history_.empty() &&
             disparity_history_.back().time_s - disparity_history_.front().time_s > keep_s)
        disparity_history_.pop_front();
      if (log_csv_ && rows.size() > 0) st::write_palpation_log_rows(*log_csv_, rows);  // what the analysis read
      int finalised = 0;
      try {
        if (!online_ && size.area() > 0) online_ = std::make_unique<st::OnlinePalpation>(size, options_.palpation);
        if (online_) {
          const double t0 = clock_->now_s();
          if (rows.size() > 0) finalised += online_->append(rows);
          if (finishing) finalised += online_->finish();
          const double t1 = clock_->now_s();
          std::lock_guard<std::mutex> lock(stats_mutex_);
          counters_.force_rows_analysed += static_cast<std::int64_t>(rows.size());
          counters_.retained_force_rows = online_->retained_samples();
          if (finalised > 0) analysis_ms_.add_ms((t1 - t0) * 1000.0);
        }
      } catch (const std::exception& e) {
        worker_failed(std::string("analysis: ") + e.what());
        finalised = 0;
      }
      if (finalised > 0) {
        try {
          publish();
        } catch (const std::exception& e) {
          worker_failed(std::string("analysis: ") + e.what());
        }
        const double now = clock_->now_s();
        const auto& pts = online_->analysis().points;
        std::lock_guard<std::mutex> lock(stats_mutex_);
        for (std::size_t i = pts.size() - std::min<std::size_t>(pts.size(), static_cast<std::size_t>(finalised));
             i < pts.size(); ++i)
          if (!finishing) press_latency_ms_.add_ms((now - pts[i].press.t_release_s) * 1000.0);
      }
      {
        std::lock_guard<std::mutex> lock(rows_mutex_);
        analysis_busy_ = false;
        if (finishing) analysis_done_ = true;
      }
      rows_idle_cv_.notify_all();
      if (finishing) return;
    }
  }

  double disparity_at(double t) const {
    // Nearest ok track row to the time (rows are in time order).
    auto it = std::lower_bound(disparity_history_.begin(), disparity_history_.end(), t,
                               [](const Disparity& d, double x) { return d.time_s < x; });
    if (it == disparity_history_.end() && it == disparity_history_.begin()) return std::nan("");
    if (it == disparity_history_.end()) --it;
    else if (it != disparity_history_.begin() && std::abs((it - 1)->time_s - t) < std::abs(it->time_s - t)) --it;
    return std::abs(it->time_s - t) <= 0.2 ? it->disparity_px : std::nan("");
  }

  // What the display needs of the analysis: every number of every point, the grouping and the
  // regions, but not the per-sample curves (about 0.2 MB per press at 1 kHz, twice over):
  // copying them per new press made the snapshot grow with the session (docs/live.md).
  static std::shared_ptr<st::PalpationAnalysis> display_copy(const st::PalpationAnalysis& full) {
    auto a = std::make_shared<st::PalpationAnalysis>();
    a->status = full.status;
    a->message = full.message;
    a->warnings = full.warnings;
    a->segmentation.baseline_n = full.segmentation.baseline_n;
    a->segmentation.noise_sigma_n = full.segmentation.noise_sigma_n;
    a->segmentation.contact_threshold_n = full.segmentation.contact_threshold_n;
    a->grouping = full.grouping;
    a->regions = full.regions;
    a->regions.stiffness_index = full.regions.stiffness_index.clone();  // the worker's buffers stay its own
    a->regions.palpated_mask = full.regions.palpated_mask.clone();
    a->regions.stiff_mask = full.regions.stiff_mask.clone();
    a->rectangle = full.rectangle;
    a->feature = full.feature;
    a->target_force_n = full.target_force_n;
    a->points.reserve(full.points.size());
    for (const auto& p : full.points) {
      st::PointAnalysis q;
      q.press = st::press_without_curves(p.press);
      q.d_max_mm = p.d_max_mm;
      q.depth_at_target_mm = p.depth_at_target_mm;
      q.depth_extrapolated = p.depth_extrapolated;
      q.contact_offset_mm = p.contact_offset_mm;
      q.hc = p.hc;
      q.kv = p.kv;
      q.feature = p.feature;
      q.cls = p.cls;
      q.cluster = p.cluster;
      a->points.push_back(std::move(q));
    }
    return a;
  }

  void publish() {
    auto snap = std::make_shared<PalpationSnapshot>();
    if (online_) {
      const st::PalpationAnalysis& full = online_->analysis();
      auto a = display_copy(full);
      snap->map = st::make_stiffness_map(*a);
      double sum = 0;
      int n = 0;
      for (const auto& p : a->points) {
        const double d = disparity_at(p.press.t_contact_s);
        if (std::isfinite(d)) {
          sum += d;
          ++n;
        }
      }
      snap->mean_disparity_px = n > 0 ? sum / n : std::nan("");
      if (!full.points.empty()) snap->force_depth_plot = st::render_force_depth_plot(full, cv::Size(600, 400));
      if (!full.points.empty()) snap->right_map = move_map_to_right(snap->map, snap->mean_disparity_px, snap->map.image_size);
      {
        std::lock_guard<std::mutex> lock(stats_mutex_);
        counters_.presses = static_cast<std::int64_t>(a->points.size());
      }
      snap->analysis = std::move(a);
    }
    {
      std::lock_guard<std::mutex> lock(snapshot_mutex_);
      snap->version = ++snapshot_version_;
      snapshot_ = snap;
    }
    emit q_->palpationChanged(snap);
  }

  // ---------------- outputs ----------------
  void open_outputs() {
    std::error_code ec;
    fs::create_directories(options_.output_dir, ec);
    if (ec || !fs::is_directory(options_.output_dir)) {
      output_error_ = options_.output_option + " " + options_.output_dir + ": cannot create the folder";
      return;
    }
    track_csv_ = std::make_unique<std::ofstream>(fs::path(options_.output_dir) / "track.csv", std::ios::binary);
    if (!*track_csv_) {
      output_error_ = options_.output_option + " " + options_.output_dir + ": cannot write track.csv";
      track_csv_.reset();
      return;
    }
    track_csv_->imbue(std::locale::classic());
    *track_csv_ << kTrackCsvHeader << "\n";
    log_csv_ = std::make_unique<std::ofstream>(fs::path(options_.output_dir) / "palpation_log.csv", std::ios::binary);
    log_csv_->imbue(std::locale::classic());
    if (!*log_csv_) {
      output_error_ = options_.output_option + " " + options_.output_dir + ": cannot write palpation_log.csv";
      log_csv_.reset();
      return;
    }
    *log_csv_ << st::kPalpationLogCsvHeader << "\n";
  }

  Status write_outputs() {
    if (options_.output_dir.empty()) return Status::success();
    if (!output_error_.empty()) return Status::failure(output_error_);
    track_csv_->flush();
    log_csv_->flush();
    if (!*track_csv_ || !*log_csv_)
      return Status::failure(options_.output_option + " " + options_.output_dir + ": track.csv or palpation_log.csv write failed");
    track_csv_.reset();
    log_csv_.reset();
    st::PalpationAnalysis empty;
    const st::PalpationAnalysis& a = online_ ? online_->analysis() : empty;
    std::vector<std::string> notes{"live pipeline: tool positions from the live tracker (track.csv)"};
    const fs::path dir(options_.output_dir);
    auto write = [](const fs::path& p, const std::string& text) {
      std::ofstream f(p, std::ios::binary);
      f.imbue(std::locale::classic());
      f << text;
      return static_cast<bool>(f);
    };
    for (const auto& [file, text] : {std::pair<const char*, std::string>{"points.csv", st::points_csv(a)},
                                     {"summary.json", st::summary_json(a, notes)}})
      if (!write(dir / file, text))
        return Status::failure(options_.output_option + " " + options_.output_dir + ": cannot write " + file);
    bool ok = true;
    if (!canvas_.empty()) {
      cv::Mat map = canvas_.clone();
      st::OverlayOptions ov;
      ov.draw_rectangle = true;
      st::draw_stiffness_overlay(map, st::make_stiffness_map(a), ov);
      try {
        ok = cv::imwrite((dir / "map.png").string(), map);
      } catch (const cv::Exception&) {
        ok = false;
      }
    }
    if (!ok) return Status::failure(options_.output_option + " " + options_.output_dir + ": cannot write map.png");
    return Status::success();
  }

  LivePipeline* q_;
  const LivePipelineOptions options_;
  std::shared_ptr<const Clock> clock_;
  std::optional<tr::StereoCalibration> calibration_;

  // input_mutex_ guards what the producers hand over.
  mutable std::mutex input_mutex_;
  std::condition_variable input_cv_;
  std::condition_variable idle_cv_;  // tracking_busy_ went false (wait_until_idle)
  bool tracking_busy_ = false;
  bool restart_stream_ = false;
  bool tracking_done_ = false;
  std::deque<QueuedPair> pairs_;
  std::vector<hal::ForceSample> force_;
  std::optional<Click> click_;
  bool stop_tracking_ = false;
  bool finishing_ = false;
  // finish_mutex_ guards the end: finished_ and finish_status_.
  std::mutex finish_mutex_;
  bool finished_ = false;
  Status finish_status_ = Status::success();
  std::int64_t pairs_received_ = 0, pairs_skipped_ = 0, force_received_ = 0;

  // Tracking worker's own state (only that thread touches it).
  bool rectifier_checked_ = false;
  std::optional<tr::StereoRectifier> rectifier_;
  std::unique_ptr<tr::ToolTipTracker> tracker_;
  ForceTrackJoiner joiner_{kMaxTrackGapS};
  std::optional<hal::ForceSample> latest_force_;
  cv::Mat rect_l_, rect_r_, grey_l_, grey_r_;
  double last_time_s_ = 0.0;
  std::optional<cv::Point3d> contact_mm_;  // where the tip was when the force last passed contact_force_n
  std::vector<Disparity> disparities_;
  std::unique_ptr<std::ofstream> track_csv_;  // tracking worker writes it
  std::unique_ptr<std::ofstream> log_csv_;    // analysis worker writes it
  std::string output_error_;
  cv::Mat last_left_;
  cv::Size image_size_;
  std::int64_t frame_count_ = 0;
  RightEyeComposer composer_;

  // rows_mutex_ guards the hand-over from the tracking worker to the analysis worker.
  std::mutex rows_mutex_;
  std::condition_variable rows_cv_;
  std::condition_variable rows_idle_cv_;  // analysis_busy_ went false (wait_until_idle)
  bool analysis_busy_ = false;
  bool analysis_done_ = false;
  st::PalpationLog pending_rows_;
  std::vector<Disparity> pending_disparities_;
  cv::Size pending_image_size_;
  cv::Mat pending_canvas_;
  bool analysis_finishing_ = false;
  bool reset_requested_ = false;

  // Analysis worker's own state.
  std::unique_ptr<st::OnlinePalpation> online_;
  std::deque<Disparity> disparity_history_;
  cv::Mat canvas_;

  // snapshot_mutex_ guards the published analysis and what the right eye shows besides it.
  mutable std::mutex snapshot_mutex_;
  std::shared_ptr<const PalpationSnapshot> snapshot_;
  std::int64_t snapshot_version_ = 0;
  std::shared_ptr<const PublishedMap> reference_;
  std::int64_t reference_version_ = 0;
  double target_force_n_ = 8.0;

  // mailbox_mutex_ guards the newest frame waiting for the display.
  mutable std::mutex mailbox_mutex_;
  std::shared_ptr<const LiveFrame> mailbox_;
  std::int64_t frames_not_taken_ = 0;

  // stats_mutex_ guards the counters, the latency windows and the calibration state.
  mutable std::mutex stats_mutex_;
  struct {
    std::int64_t pairs_processed = 0, pairs_tracked_ok = 0, pairs_lost = 0, pairs_reacquired = 0,
                 pairs_while_tracking = 0, force_rows_analysed = 0, presses = 0, pairs_invalid = 0, worker_errors = 0;
    std::size_t retained_force_rows = 0;
  } counters_;
  LatencyWindow process_ms_, frame_age_ms_, press_latency_ms_{2000}, analysis_ms_{2000};
  std::optional<tr::RectifiedGeometry> geometry_;
  QString calibration_error_;
  std::string worker_error_;  // the first failure of a worker

  std::thread tracking_thread_, analysis_thread_;
};

// ---------------------------------------------------------------------------------------

LivePipeline::LivePipeline(std::optional<tracking::StereoCalibration> calibration, std::shared_ptr<const Clock> clock,
                           LivePipelineOptions options, QObject* parent)
    : QObject(parent) {
  register_pipeline_metatypes();
  impl_ = std::make_unique<Impl>(this, std::move(calibration), std::move(clock), std::move(options));
}

LivePipeline::~LivePipeline() { impl_->finish(); }

void LivePipeline::submit_pair(const hal::StereoPair& pair) { impl_->submit_pair(pair); }
void LivePipeline::submit_force(const std::vector<hal::ForceSample>& samples) { impl_->submit_force(samples); }
void LivePipeline::request_click(cv::Point2d px, double at_time_s, bool raw_px) { impl_->request_click(px, at_time_s, raw_px); }
void LivePipeline::stop_tracking() { impl_->stop_tracking(); }
void LivePipeline::wait_until_idle() { impl_->wait_until_idle(); }
void LivePipeline::restart_stream() { impl_->restart_stream(); }
void LivePipeline::reset_map() { impl_->reset_map(); }
void LivePipeline::set_reference_map(const stiffness::StiffnessMap& map, double d) { impl_->set_reference_map(map, d); }
void LivePipeline::set_target_force_n(double n) { impl_->set_target_force_n(n); }
Status LivePipeline::finish() { return impl_->finish(); }
Status LivePipeline::output_status() const { return impl_->output_status(); }
LivePipelineStats LivePipeline::stats() const { return impl_->stats(); }
std::shared_ptr<const PalpationSnapshot> LivePipeline::snapshot() const { return impl_->snapshot(); }
std::shared_ptr<const LiveFrame> LivePipeline::take_latest_frame() { return impl_->take_latest_frame(); }
std::optional<tracking::RectifiedGeometry> LivePipeline::geometry() const { return impl_->geometry(); }
QString LivePipeline::calibration_error() const { return impl_->calibration_error(); }
const LivePipelineOptions& LivePipeline::options() const { return impl_->options(); }

}  // namespace palpation::pipeline
