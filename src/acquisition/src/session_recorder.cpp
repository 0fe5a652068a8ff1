#include <acquisition/session_recorder.h>

#include <acquisition/capture_session.h>  // register_capture_metatypes
#include <hal/session/session_writer.h>

#include "recent_values.h"

#include <sys/statvfs.h>

#include <algorithm>
#include <locale>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <mutex>
#include <thread>

namespace palpation::acquisition {

namespace fs = std::filesystem;
namespace hs = hal::session;

std::optional<std::uint64_t> free_disk_bytes(const std::string& path) {
  struct statvfs v {};
  if (::statvfs(path.c_str(), &v) != 0) return std::nullopt;
  return static_cast<std::uint64_t>(v.f_bavail) * static_cast<std::uint64_t>(v.f_frsize);
}

std::uint64_t folder_bytes(const std::string& dir) {
  std::uint64_t total = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code e2;
    if (it->is_regular_file(e2)) {
      const auto n = it->file_size(e2);
      if (!e2) total += n;
    }
  }
  return total;
}

namespace {

// Shortest round-trip text of a double, without the process locale.
std::string number_text(double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// A CSV field: quoted when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += "\"\"";
    else if (c == '\n' || c == '\r') out += ' ';
    else out += c;
  }
  return out + "\"";
}

std::string mb_text(std::uint64_t bytes) { return std::to_string(bytes >> 20) + " MB"; }

}  // namespace

class SessionRecorder::Impl {
 public:
  Impl(SessionRecorder* q, std::string dir, hs::SessionMetadata meta, std::string calib, SessionRecorderOptions o,
       std::shared_ptr<const Clock> clock)
      : q_(q), dir_(std::move(dir)), meta_(std::move(meta)), calibration_(std::move(calib)), options_(std::move(o)),
        clock_(std::move(clock)) {
    if (!options_.free_bytes) options_.free_bytes = free_disk_bytes;
    start_s_ = clock_->now_s();
    meta_.start_time_s = start_s_;
  }

  ~Impl() { stop(); }

  // events.csv goes beside the session once SessionWriter made it (it wants an empty
  // folder); events before that wait in memory.
  Status open_events() {
    events_.open(fs::path(dir_) / kEventsCsv, std::ios::binary | std::ios::trunc);
    events_.imbue(std::locale::classic());
    if (!events_) return Status::failure(dir_ + ": cannot create " + kEventsCsv);
    events_ << "time_s,event,detail\n";
    for (const auto& e : early_events_) write_event(e);
    early_events_.clear();
    events_.flush();
    return Status::success();
  }

  void run() { thread_ = std::thread([this] { loop(); }); }

  void submit_pair(const hal::StereoPair& pair) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!accepting_) return;
      ++pairs_received_;
      if (pairs_.size() >= std::max<std::size_t>(options_.max_pending_pairs, 1)) {
        ++pairs_dropped_;
        ++drops_unlogged_;
        return;
      }
      pairs_.push_back(pair);
    }
    cv_.notify_one();
  }

  void submit_force(const std::vector<hal::ForceSample>& samples) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!accepting_) return;
      force_.insert(force_.end(), samples.begin(), samples.end());
    }
    cv_.notify_one();
  }

  void add_template(double t, hs::TemplateAnnotation a) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (accepting_) templates_.push_back({t, std::move(a)});
  }

  void add_point(double t, hs::PalpatedPointAnnotation a) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (accepting_) points_.push_back({t, std::move(a)});
  }

  void log_event(const std::string& event, const std::string& detail) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!accepting_) return;
      events_queue_.push_back({clock_->now_s(), event, detail});
    }
    cv_.notify_one();
  }

  Status stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!thread_.joinable()) return first_error_.empty() ? Status::success() : Status::failure(first_error_);
      stopping_ = true;
      if (accepting_) events_queue_.push_back({clock_->now_s(), "stop", "requested"});
      accepting_ = false;
    }
    cv_.notify_one();
    thread_.join();
    std::lock_guard<std::mutex> lock(mutex_);
    return first_error_.empty() ? Status::success() : Status::failure(first_error_);
  }

  RecorderStats stats() const {
    std::lock_guard<std::mutex> lock(mutex_);
    RecorderStats s;
    s.recording = accepting_;
    s.elapsed_s = (accepting_ ? clock_->now_s() : end_s_) - start_s_;
    s.pairs_received = pairs_received_;
    s.pairs_written = pairs_written_;
    s.pairs_dropped = pairs_dropped_;
    s.force_samples_written = force_written_;
    s.pending_pairs = static_cast<std::int64_t>(pairs_.size());
    s.bytes_on_disk = bytes_on_disk_;
    s.free_bytes = free_bytes_;
    s.encode_ms_p50 = encode_ms_.percentile(0.5);
    s.stop_reason = stop_reason_;
    return s;
  }

  const std::string& dir() const { return dir_; }

 private:
  template <class A>
  struct Timed {
    double time_s;
    A annotation;
  };
  struct Event {
    double time_s;
    std::string event, detail;
  };

  void write_event(const Event& e) {
    if (!events_.is_open()) {
      early_events_.push_back(e);
      return;
    }
    if (!events_) return;
    events_ << number_text(e.time_s) << ',' << csv_field(e.event) << ',' << csv_field(e.detail) << '\n';
    events_.flush();
  }

  // Video position of the newest written pair at or before t (0 when none).
  std::int64_t frame_at(double t) const {
    auto it = std::upper_bound(pair_times_.begin(), pair_times_.end(), t);
    return it == pair_times_.begin() ? 0 : static_cast<std::int64_t>(it - pair_times_.begin()) - 1;
  }

  Status ensure_writer(const hal::StereoPair& first) {
    if (writer_) return Status::success();
    hs::SessionWriterOptions o;
    o.metadata = meta_;
    o.metadata.video.codec = options_.codec;
    o.metadata.video.width = first.left.image.cols;
    o.metadata.video.height = first.left.image.rows;
    o.metadata.video.color = options_.color;
    o.metadata.video.frames_per_segment = options_.frames_per_segment;
    o.calibration_yaml = calibration_;
    o.flush_interval_s = options_.flush_interval_s;
    o.checkpoint_interval_s = options_.checkpoint_interval_s;
    auto w = hs::SessionWriter::create(dir_, o, clock_);
    if (!w) return Status::failure(w.error());
    writer_ = std::move(w.value());
    return open_events();
  }

  // The recording stops by itself: the reason goes to events.csv, stats and stopped().
  void end_by_itself(const std::string& reason) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!accepting_ && !stop_reason_.empty()) return;
      accepting_ = false;
      stop_reason_ = reason;
      if (first_error_.empty()) first_error_ = reason;
      pairs_.clear();  // what could not be written is not queued forever
    }
    write_event({clock_->now_s(), "stop", reason});
    emit q_->stopped(QString::fromStdString(reason));
  }

  void check_disk(bool force_now) {
    const double now = clock_->now_s();
    if (!force_now && now - last_disk_check_s_ < options_.disk_check_interval_s) return;
    last_disk_check_s_ = now;
    const auto free = options_.free_bytes(dir_);
    const auto bytes = folder_bytes(dir_);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      free_bytes_ = free;
      bytes_on_disk_ = bytes;
    }
    if (free && *free < options_.min_free_bytes) {
      write_event({now, "disk", "free space " + mb_text(*free) + " < " + mb_text(options_.min_free_bytes)});
      end_by_itself("disk almost full: " + mb_text(*free) + " free on " + dir_ +
                    "; recording stopped, what was recorded is kept");
    }
  }

  void loop() {
    check_disk(true);
    for (;;) {
      std::deque<hal::StereoPair> pairs;
      std::vector<hal::ForceSample> force;
      std::vector<Timed<hs::TemplateAnnotation>> templates;
      std::vector<Timed<hs::PalpatedPointAnnotation>> points;
      std::vector<Event> events;
      std::int64_t drops = 0;
      bool stopping = false;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait_for(lock, std::chrono::duration<double>(options_.flush_interval_s),
                     [&] { return stopping_ || !pairs_.empty() || !force_.empty() || !events_queue_.empty(); });
        // One pair at a time, so the queue's bound is what the encoder may lag.
        if (!pairs_.empty()) {
          pairs.push_back(std::move(pairs_.front()));
          pairs_.pop_front();
        }
        force.swap(force_);
        templates.swap(templates_);
        points.swap(points_);
        events.swap(events_queue_);
        drops = drops_unlogged_;
        drops_unlogged_ = 0;
        stopping = stopping_ && pairs_.empty();
      }
      for (const auto& e : events) write_event(e);
      if (drops > 0) write_event({clock_->now_s(), "drop", std::to_string(drops) + " pair(s): the encoder was behind"});
      if (stop_reason_.empty()) {
        Status s = Status::success();
        if (!writer_ && !pairs.empty()) s = ensure_writer(pairs.front());
        // The reader refuses rows whose times go back (a device clock that stepped, a
        // capture restarted): they are left out here, counted and logged, so what is written
        // always reads back.
        std::int64_t backwards = 0;
        for (auto it = pairs.begin(); it != pairs.end();) {
          if (it->left.time_s < last_left_s_ || it->right.time_s < last_right_s_) {
            ++backwards;
            it = pairs.erase(it);
          } else {
            last_left_s_ = it->left.time_s;
            last_right_s_ = it->right.time_s;
            ++it;
          }
        }
        const std::size_t force_in = force.size();
        force.erase(std::remove_if(force.begin(), force.end(),
                                   [&](const hal::ForceSample& f) {
                                     if (f.time_s < last_force_s_) return true;
                                     last_force_s_ = f.time_s;
                                     return false;
                                   }),
                    force.end());
        if (backwards > 0 || force.size() < force_in)
          write_event({clock_->now_s(), "drop",
                       std::to_string(backwards) + " pair(s) and " + std::to_string(force_in - force.size()) +
                           " force sample(s) whose time went backwards"});
        if (s && writer_) {
          if (!early_force_.empty()) {  // the samples from before the first pair go first, once
            force.insert(force.begin(), early_force_.begin(), early_force_.end());
            early_force_.clear();
          }
          if (!force.empty()) {
            s = writer_->write_force(force);
            if (s) {
              std::lock_guard<std::mutex> lock(mutex_);
              force_written_ += static_cast<std::int64_t>(force.size());
            }
          }
          for (const auto& p : pairs) {
            if (!s) break;
            const double t0 = clock_->now_s();
            s = writer_->write_pair(p);
            const double t1 = clock_->now_s();
            if (s) {
              pair_times_.push_back(std::max(p.left.time_s, p.right.time_s));
              std::lock_guard<std::mutex> lock(mutex_);
              ++pairs_written_;
              encode_ms_.add((t1 - t0) * 1000.0);
            }
          }
          for (auto& t : templates) {
            t.annotation.frame = frame_at(t.time_s);
            writer_->add_template(t.annotation);
          }
          for (auto& p : points) {
            p.annotation.frame = frame_at(p.time_s);
            writer_->add_palpated_point(p.annotation);
          }
          if (s && pairs.empty()) s = writer_->flush();
        } else if (s) {
          early_force_.insert(early_force_.end(), force.begin(), force.end());  // before the first pair
          // Bounded: without video nothing is written; keep the newest minute (at 1 kHz).
          if (early_force_.size() > kMaxEarlyForce)
            early_force_.erase(early_force_.begin(),
                               early_force_.begin() + static_cast<std::ptrdiff_t>(early_force_.size() - kMaxEarlyForce));
          // A session without pairs yet keeps its annotations for when the writer exists.
          std::lock_guard<std::mutex> lock(mutex_);
          templates_.insert(templates_.begin(), templates.begin(), templates.end());
          points_.insert(points_.begin(), points.begin(), points.end());
        }
        if (!s) end_by_itself("recording stopped: " + s.error() + " (what was written is kept)");
        else check_disk(false);
      }
      if (stopping) break;
    }
    finish();
  }

  void finish() {
    Status s = Status::success();
    if (!events_.is_open()) (void)open_events();  // no session, but the log says why
    if (!writer_ && !early_force_.empty()) {
      // Force but never a pair: a session with no video cannot be written; say so.
      s = Status::failure("no stereo pair arrived: nothing recorded (" + std::to_string(early_force_.size()) +
                          " force samples discarded)");
    } else if (!writer_) {
      s = Status::failure("no stereo pair arrived: nothing recorded");
    } else {
      s = writer_->close();
    }
    const double now = clock_->now_s();
    if (!s) write_event({now, "error", s.error()});
    else if (stop_reason_.empty()) write_event({now, "closed", std::to_string(pairs_written_) + " pairs"});
    const auto bytes = folder_bytes(dir_);
    std::lock_guard<std::mutex> lock(mutex_);
    bytes_on_disk_ = bytes;
    end_s_ = now;
    if (!s && first_error_.empty()) first_error_ = s.error();
  }

  SessionRecorder* q_;
  std::string dir_;
  hs::SessionMetadata meta_;
  std::string calibration_;
  SessionRecorderOptions options_;
  std::shared_ptr<const Clock> clock_;
  double start_s_ = 0.0;

  // Owned by the recorder thread.
  std::unique_ptr<hs::SessionWriter> writer_;
  std::vector<hal::ForceSample> early_force_;
  std::vector<double> pair_times_;
  double last_left_s_ = -std::numeric_limits<double>::infinity();
  double last_right_s_ = -std::numeric_limits<double>::infinity();
  double last_force_s_ = -std::numeric_limits<double>::infinity();
  static constexpr std::size_t kMaxEarlyForce = 60000;
  std::ofstream events_;
  std::vector<Event> early_events_;
  double last_disk_check_s_ = -1e300;

  mutable std::mutex mutex_;  // guards the queues, counters and state below
  std::condition_variable cv_;
  bool accepting_ = true, stopping_ = false;
  std::deque<hal::StereoPair> pairs_;
  std::vector<hal::ForceSample> force_;
  std::vector<Timed<hs::TemplateAnnotation>> templates_;
  std::vector<Timed<hs::PalpatedPointAnnotation>> points_;
  std::vector<Event> events_queue_;
  std::int64_t pairs_received_ = 0, pairs_written_ = 0, pairs_dropped_ = 0, drops_unlogged_ = 0, force_written_ = 0;
  std::uint64_t bytes_on_disk_ = 0;
  std::optional<std::uint64_t> free_bytes_;
  RecentValues encode_ms_{4096};
  std::string stop_reason_, first_error_;
  double end_s_ = 0.0;
  std::thread thread_;
};

SessionRecorder::SessionRecorder() = default;
SessionRecorder::~SessionRecorder() { stop(); }

Result<std::unique_ptr<SessionRecorder>> SessionRecorder::start(const std::string& dir, hs::SessionMetadata metadata,
                                                                std::string calibration_yaml,
                                                                SessionRecorderOptions options,
                                                                std::shared_ptr<const Clock> clock) {
  using R = Result<std::unique_ptr<SessionRecorder>>;
  if (options.codec != "HFYU" && options.codec != "FFV1")
    return R::failure("codec '" + options.codec + "': use HFYU or FFV1 (lossless)");
  if (options.frames_per_segment < 1) return R::failure("frames per segment must be at least 1");
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) return R::failure(dir + ": exists and is not a folder");
    if (!fs::is_empty(dir, ec)) return R::failure(dir + ": folder is not empty (a session is never overwritten)");
  } else if (!fs::create_directories(dir, ec) || ec) {
    return R::failure(dir + ": cannot create the folder (" + ec.message() + ")");
  }
  register_capture_metatypes();
  if (!clock) clock = std::make_shared<MonotonicClock>();
  const std::string metadata_left = metadata.left_camera, metadata_right = metadata.right_camera,
                    metadata_force = metadata.force_sensor;
  std::unique_ptr<SessionRecorder> r(new SessionRecorder());
  r->impl_ = std::make_unique<Impl>(r.get(), dir, std::move(metadata), std::move(calibration_yaml), std::move(options),
                                    std::move(clock));
  r->impl_->log_event("start", "left " + metadata_left + ", right " + metadata_right + ", force " +
                                    (metadata_force.empty() ? std::string("none") : metadata_force));
  r->impl_->run();
  return R(std::move(r));
}

void SessionRecorder::submit_pair(const hal::StereoPair& pair) { impl_->submit_pair(pair); }
void SessionRecorder::submit_force(const std::vector<hal::ForceSample>& s) { impl_->submit_force(s); }
void SessionRecorder::add_template(double t, hs::TemplateAnnotation a) { impl_->add_template(t, std::move(a)); }
void SessionRecorder::add_palpated_point(double t, hs::PalpatedPointAnnotation p) { impl_->add_point(t, std::move(p)); }
void SessionRecorder::log_event(const std::string& e, const std::string& d) { impl_->log_event(e, d); }
Status SessionRecorder::stop() { return impl_ ? impl_->stop() : Status::success(); }
RecorderStats SessionRecorder::stats() const { return impl_->stats(); }
const std::string& SessionRecorder::dir() const { return impl_->dir(); }

}  // namespace palpation::acquisition
