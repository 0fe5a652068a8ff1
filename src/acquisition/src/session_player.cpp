#include <acquisition/session_player.h>

#include <acquisition/capture_session.h>  // register_capture_metatypes

#include "recent_values.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include <cerrno>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace palpation::acquisition {

namespace hs = hal::session;

namespace {

}  // namespace

class SessionPlayer::Impl {
 public:
  Impl(SessionPlayer* q, std::shared_ptr<const hs::SessionReader> session, SessionPlayerOptions options,
       std::shared_ptr<const Clock> clock)
      : q_(q), session_(std::move(session)), options_(options), clock_(std::move(clock)) {
    const auto n = static_cast<std::int64_t>(session_->frames().size());
    first_ = std::clamp<std::int64_t>(options_.first_position, 0, std::max<std::int64_t>(n - 1, 0));
    last_ = options_.last_position < 0 ? n - 1 : std::min(options_.last_position, n - 1);
    if (n == 0) last_ = -1;
    playing_ = !options_.start_paused;
    as_fast_ = options_.as_fast;
    speed_ = options_.speed > 0 ? options_.speed : 1.0;
    reset_to_locked(first_);
    seek_pending_ = false;  // the start is not a seek
  }

  ~Impl() { stop(); }

  void start() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (started_ || stopping_) return;
    started_ = true;
    decoders_[0] = std::thread([this] { decode_loop(hal::SourceId::Left, 0); });
    decoders_[1] = std::thread([this] { decode_loop(hal::SourceId::Right, 1); });
    pacer_ = std::thread([this] { pace_loop(); });
  }

  void stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    cv_.notify_all();
    for (auto& t : decoders_)
      if (t.joinable()) t.join();
    if (pacer_.joinable()) pacer_.join();
  }

  void play() {
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      changed = !playing_;
      playing_ = true;
      anchored_ = false;
      ++control_;
    }
    cv_.notify_all();
    if (changed) emit q_->playingChanged(true);
  }

  void pause() {
    bool changed = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      changed = playing_;
      playing_ = false;
      anchored_ = false;
      ++control_;
    }
    cv_.notify_all();
    if (changed) emit q_->playingChanged(false);
  }

  void step(std::int64_t n) {
    pause();
    if (n == 0 || last_ < first_) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const std::int64_t from = delivered_ >= 0 ? delivered_ : next_ - 1;
      const std::int64_t target = std::clamp(from + n, first_, last_);
      if (target != next_) reset_to_locked(target);
      step_pending_ = 1;
      finished_ = false;
      ++control_;
    }
    cv_.notify_all();
  }

  Status seek(std::int64_t position) {
    if (position < first_ || position > last_)
      return Status::failure("seek: frame " + std::to_string(position) + " is outside " + std::to_string(first_) + ".." +
                             std::to_string(last_));
    {
      std::lock_guard<std::mutex> lock(mutex_);
      reset_to_locked(position);
      finished_ = false;
      ++control_;
    }
    cv_.notify_all();
    return Status::success();
  }

  Status set_speed(double speed) {
    if (!(speed > 0) || !std::isfinite(speed)) return Status::failure("speed must be a positive number");
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (anchored_) {  // the session time of now stays; only its rate changes
        const double now = clock_->now_s();
        anchor_session_s_ += (now - anchor_clock_s_) * speed_;
        anchor_clock_s_ = now;
      }
      speed_ = speed;
      ++control_;
    }
    cv_.notify_all();
    return Status::success();
  }

  void set_as_fast(bool f) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      as_fast_ = f;
      anchored_ = false;
      ++control_;
    }
    cv_.notify_all();
  }

  bool wait_until_finished(double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] { return (finished_ && !emitting_) || last_ < first_; });
  }

  std::int64_t first() const { return first_; }
  std::int64_t last() const { return last_; }
  bool playing() const { std::lock_guard<std::mutex> l(mutex_); return playing_; }
  std::int64_t position() const { std::lock_guard<std::mutex> l(mutex_); return delivered_; }
  double speed() const { std::lock_guard<std::mutex> l(mutex_); return speed_; }
  bool as_fast() const { std::lock_guard<std::mutex> l(mutex_); return as_fast_; }
  bool finished() const { std::lock_guard<std::mutex> l(mutex_); return finished_ || last_ < first_; }

  double time_of(std::int64_t p) const {
    const auto& f = session_->frames();
    if (p < 0 || p >= static_cast<std::int64_t>(f.size())) return std::numeric_limits<double>::quiet_NaN();
    return f[static_cast<std::size_t>(p)].t_left_s;
  }

  SessionPlayerStats stats() const {
    std::lock_guard<std::mutex> lock(mutex_);
    SessionPlayerStats s = stats_;
    s.timing_error_p50_ms = timing_ms_.percentile(0.5);
    s.timing_error_p99_ms = timing_ms_.percentile(0.99);
    s.timing_error_max_ms = timing_max_ms_;
    s.decode_ms_p50 = decode_ms_.percentile(0.5);
    return s;
  }

 private:
  struct Decoded {
    std::int64_t position = 0;
    Result<cv::Mat> image = Result<cv::Mat>::failure("not decoded");
    // Left eye only: the force samples since the previous pair, and the one paired with this
    // pair, read from disk here so the pacer never waits on force.csv.
    std::vector<hal::ForceSample> force;
    std::optional<hal::ForceSample> paired_force;
    std::string force_error;
  };

  // Fills d's force fields for position pos; `cursor_pos` is the position the cursor last
  // served (anything else than pos - 1 is a seek).
  void read_force(hs::ForceCursor& cursor, std::int64_t& cursor_pos, Decoded& d) const {
    const std::int64_t pos = d.position;
    Status st;
    if (pos != cursor_pos + 1) st = cursor.seek_to_pair(pos);  // a seek (as hal::ReplayForceSensor's)
    cursor_pos = pos;
    const bool tail = pos == static_cast<std::int64_t>(session_->frames().size()) - 1;  // after the last pair: the rest
    const double t = session_time(pos);
    if (st) st = cursor.read_until(tail ? std::numeric_limits<double>::infinity() : t, d.force);
    const auto& rec = session_->frames()[static_cast<std::size_t>(pos)];
    if (st && rec.force_serial) {
      auto paired = cursor.with_serial(*rec.force_serial);
      if (!paired) st = Status::failure(paired.error());
      else d.paired_force = *paired ? *paired : hs::nearest_force_sample(d.force, t);
    }
    if (!st) {
      d.force_error = st.error();
      cursor_pos = -2;  // seek again next time
    }
  }

  // The next pair delivered is `p`; decoders restart there. Caller holds mutex_.
  void reset_to_locked(std::int64_t p) {
    ++generation_;
    for (auto& q : decoded_) q.clear();
    decode_next_[0] = decode_next_[1] = p;
    next_ = p;
    delivered_ = -1;
    seek_pending_ = true;
    anchored_ = false;
  }

  double session_time(std::int64_t p) const { return session_->frames()[static_cast<std::size_t>(p)].time_s(); }

  void decode_loop(hal::SourceId eye, int e) {
    // Decoding runs ahead (read_ahead_pairs): it can yield a core to the pacer at a due time.
    if (options_.decoder_nice > 0) {
      const auto tid = static_cast<id_t>(::syscall(SYS_gettid));
      errno = 0;
      const int nice_now = ::getpriority(PRIO_PROCESS, tid);
      if (errno == 0) ::setpriority(PRIO_PROCESS, tid, std::min(19, nice_now + options_.decoder_nice));
    }
    hs::SessionVideoReader reader(session_, eye);
    hs::ForceCursor force(session_);  // used by the left decoder only
    std::int64_t force_pos = -2;
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] {
        return stopping_ || (decoded_[e].size() < std::max<std::size_t>(options_.read_ahead_pairs, 1) &&
                             decode_next_[e] <= last_);
      });
      if (stopping_) return;
      const std::uint64_t gen = generation_;
      const std::int64_t pos = decode_next_[e];
      lock.unlock();
      const double t0 = clock_->now_s();
      Decoded d{pos, reader.read(pos), {}, std::nullopt, {}};
      const double t1 = clock_->now_s();
      if (e == 0) read_force(force, force_pos, d);
      lock.lock();
      if (gen != generation_) continue;  // seeked meanwhile: decode_next_ was reset
      decoded_[e].push_back(std::move(d));
      decode_next_[e] = pos + 1;
      decode_ms_.add((t1 - t0) * 1000.0);
      cv_.notify_all();
    }
  }

  bool ready_locked() const {
    return next_ <= last_ && (playing_ || step_pending_ > 0) && !decoded_[0].empty() && !decoded_[1].empty();
  }

  void pace_loop() {
    // Wake-ups as exact as the kernel gives (the default slack is 50 us).
    ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    const double spin_s = std::clamp(options_.spin_before_due_s, 0.0, 0.02);
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return stopping_ || ready_locked(); });
      if (stopping_) return;
      const std::int64_t pos = next_;
      const bool paced = !as_fast_ && step_pending_ == 0;
      double error_s = std::numeric_limits<double>::quiet_NaN();
      if (paced) {
        if (!anchored_) {
          // Pre-roll: start the clock once the read-ahead is full (at most 0.5 s), so the
          // first pairs after play or a seek are not late while the decoders warm up.
          const auto want = static_cast<std::size_t>(std::min<std::int64_t>(
              static_cast<std::int64_t>(std::max<std::size_t>(options_.read_ahead_pairs, 1)), last_ - next_ + 1));
          const std::uint64_t control = control_;
          cv_.wait_for(lock, std::chrono::milliseconds(500), [&] {
            return stopping_ || control_ != control || (decoded_[0].size() >= want && decoded_[1].size() >= want);
          });
          if (stopping_) return;
          if (control_ != control) continue;
          anchor_clock_s_ = clock_->now_s();
          anchor_session_s_ = session_time(pos);
          anchored_ = true;
        }
        const double due = anchor_clock_s_ + (session_time(pos) - anchor_session_s_) / speed_;
        const std::uint64_t control = control_;
        bool interrupted = false;
        for (;;) {
          const double remaining = due - clock_->now_s();
          if (remaining <= 0) break;
          if (remaining > spin_s + 0.0005) {
            cv_.wait_for(lock, std::chrono::duration<double>(std::min(remaining - spin_s, 0.02)));
          } else {
            // The last spin_s: yield-spin. A sleep here wakes > 1 ms late now and then on this
            // (virtual) machine (a 30 Hz sleep loop: 6-14 of 900 wakes; spinning: 0-3).
            // Bounded in real time, so a stop or a control call (or a test's manual clock
            // that does not move) is seen within spin_s + 1 ms.
            lock.unlock();
            const auto spin_end = std::chrono::steady_clock::now() + std::chrono::duration<double>(spin_s + 0.001);
            while (clock_->now_s() < due && std::chrono::steady_clock::now() < spin_end) std::this_thread::yield();
            lock.lock();
          }
          if (stopping_ || control_ != control) {
            interrupted = true;
            break;
          }
        }
        if (stopping_) return;
        if (interrupted) continue;  // re-evaluate (paused, seeked, new speed)
        error_s = clock_->now_s() - due;
        if (error_s > options_.resync_after_s) {
          // Decoding fell far behind: restart the timeline here instead of a catch-up burst.
          anchor_clock_s_ = clock_->now_s();
          anchor_session_s_ = session_time(pos);
          ++stats_.resyncs;
        }
      }
      Decoded l = std::move(decoded_[0].front());
      Decoded r = std::move(decoded_[1].front());
      decoded_[0].pop_front();
      decoded_[1].pop_front();
      ++next_;
      if (step_pending_ > 0) --step_pending_;
      const bool seeked = seek_pending_;
      seek_pending_ = false;
      const std::uint64_t gen = generation_;
      // Force samples up to this pair's time (after the session's last pair, the tail too).
      std::vector<hal::ForceSample> samples = std::move(l.force);
      emitting_ = true;
      // The decoders refill after the pair went out (the notify below): woken now, both could
      // take the two cores between the due time and the emit.
      lock.unlock();

      std::string error;
      hal::StereoPair pair;
      if (!l.image || !r.image) {
        error = !l.image ? l.image.error() : r.image.error();
      } else {
        const auto& rec = session_->frames()[static_cast<std::size_t>(pos)];
        pair.index = rec.frame;
        pair.left.image = std::move(l.image.value());
        pair.left.time_s = rec.t_left_s;
        pair.left.index = rec.frame;
        pair.right.image = std::move(r.image.value());
        pair.right.time_s = rec.t_right_s;
        pair.right.index = rec.frame;
        pair.force = l.paired_force;
        if (!l.force_error.empty()) error = l.force_error;
      }
      if (seeked) emit q_->seeked(pos);
      if (!samples.empty()) emit q_->forceSamples(samples);
      if (error.empty()) emit q_->pairReady(pair);
      else emit q_->playerError(QString::fromStdString(error));
      emit q_->positionChanged(pos, time_of(pos));

      lock.lock();
      emitting_ = false;
      if (gen == generation_) delivered_ = pos;
      stats_.force_samples_emitted += static_cast<std::int64_t>(samples.size());
      if (error.empty()) ++stats_.pairs_emitted;
      else ++stats_.decode_errors;
      if (std::isfinite(error_s)) {
        const double ms = error_s * 1000.0;
        timing_ms_.add(ms);
        timing_max_ms_ = std::isfinite(timing_max_ms_) ? std::max(timing_max_ms_, ms) : ms;
        if (error_s > options_.late_threshold_s) ++stats_.late_pairs;
      }
      bool ended = false;
      if (gen == generation_ && pos == last_) {
        finished_ = true;
        ended = true;
      }
      cv_.notify_all();
      if (ended) {
        lock.unlock();
        emit q_->finishedPlaying();
        lock.lock();
      }
    }
  }

  SessionPlayer* q_;
  std::shared_ptr<const hs::SessionReader> session_;
  SessionPlayerOptions options_;
  std::shared_ptr<const Clock> clock_;
  std::int64_t first_ = 0, last_ = -1;

  mutable std::mutex mutex_;  // guards everything below (the play state, queues, stats)
  std::condition_variable cv_;
  bool started_ = false, stopping_ = false;
  bool playing_ = true, as_fast_ = false;
  double speed_ = 1.0;
  std::uint64_t control_ = 0;      // bumped by every control call: wakes the pacer's wait
  std::uint64_t generation_ = 0;   // bumped by every seek
  std::int64_t next_ = 0;          // next position to emit
  std::int64_t delivered_ = -1;
  int step_pending_ = 0;
  bool seek_pending_ = false;
  bool finished_ = false;
  bool emitting_ = false;
  bool anchored_ = false;
  double anchor_clock_s_ = 0.0, anchor_session_s_ = 0.0;
  std::deque<Decoded> decoded_[2];
  std::int64_t decode_next_[2] = {0, 0};
  SessionPlayerStats stats_;
  RecentValues timing_ms_{20000}, decode_ms_{20000};
  double timing_max_ms_ = std::numeric_limits<double>::quiet_NaN();

  std::thread decoders_[2];
  std::thread pacer_;
};

Result<std::unique_ptr<SessionPlayer>> SessionPlayer::open(const std::string& dir, SessionPlayerOptions options,
                                                           std::shared_ptr<const Clock> clock) {
  using R = Result<std::unique_ptr<SessionPlayer>>;
  auto s = hs::SessionReader::open(dir);
  if (!s) return R::failure(s.error());
  const auto n = static_cast<std::int64_t>((*s)->frames().size());
  if (n == 0) return R::failure(dir + ": the session has no replayable pairs");
  if (options.first_position < 0 || options.first_position >= n)
    return R::failure("first frame " + std::to_string(options.first_position) + " is outside 0.." + std::to_string(n - 1));
  if (options.last_position >= 0 && options.last_position < options.first_position)
    return R::failure("last frame " + std::to_string(options.last_position) + " is before the first (" +
                      std::to_string(options.first_position) + ")");
  if (!(options.speed > 0) || !std::isfinite(options.speed)) return R::failure("speed must be a positive number");
  auto p = std::make_unique<SessionPlayer>(*s, options, std::move(clock));
  p->start();
  return R(std::move(p));
}

SessionPlayer::SessionPlayer(std::shared_ptr<const hs::SessionReader> session, SessionPlayerOptions options,
                             std::shared_ptr<const Clock> clock, QObject* parent)
    : QObject(parent), session_(session) {
  register_capture_metatypes();
  if (!clock) clock = std::make_shared<MonotonicClock>();
  impl_ = std::make_unique<Impl>(this, std::move(session), options, std::move(clock));
}

SessionPlayer::~SessionPlayer() { stop(); }

void SessionPlayer::start() { impl_->start(); }
void SessionPlayer::play() {
  impl_->start();
  impl_->play();
}
void SessionPlayer::pause() { impl_->pause(); }
bool SessionPlayer::playing() const { return impl_->playing(); }
void SessionPlayer::step(std::int64_t n) {
  impl_->start();
  impl_->step(n);
}
Status SessionPlayer::seek(std::int64_t position) {
  impl_->start();
  return impl_->seek(position);
}
Status SessionPlayer::set_speed(double speed) { return impl_->set_speed(speed); }
void SessionPlayer::set_as_fast(bool f) { impl_->set_as_fast(f); }
void SessionPlayer::stop() {
  if (impl_) impl_->stop();
}
bool SessionPlayer::wait_until_finished(double timeout_s) { return impl_->wait_until_finished(timeout_s); }
std::int64_t SessionPlayer::frame_count() const { return static_cast<std::int64_t>(session_->frames().size()); }
std::int64_t SessionPlayer::first_position() const { return impl_->first(); }
std::int64_t SessionPlayer::last_position() const { return impl_->last(); }
std::int64_t SessionPlayer::position() const { return impl_->position(); }
double SessionPlayer::time_of(std::int64_t position) const { return impl_->time_of(position); }
double SessionPlayer::speed() const { return impl_->speed(); }
bool SessionPlayer::as_fast() const { return impl_->as_fast(); }
bool SessionPlayer::finished() const { return impl_->finished(); }
SessionPlayerStats SessionPlayer::stats() const { return impl_->stats(); }

}  // namespace palpation::acquisition
