#include <acquisition/capture_session.h>
#include <acquisition/force_history.h>
#include <acquisition/stereo_round_buffer.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <string>
#include <thread>

namespace palpation::acquisition {

const char* to_string(ThreadState state) {
  switch (state) {
    case ThreadState::Initialised: return "initialised";
    case ThreadState::Ready: return "ready";
    case ThreadState::Running: return "running";
    case ThreadState::Waiting: return "waiting";
    case ThreadState::Blocked: return "blocked";
    case ThreadState::Terminated: return "terminated";
  }
  return "unknown";
}

const char* to_string(CaptureThread thread) {
  switch (thread) {
    case CaptureThread::Left: return "left camera";
    case CaptureThread::Right: return "right camera";
    case CaptureThread::Force: return "force sensor";
  }
  return "unknown";
}

void register_capture_metatypes() {
  static std::once_flag once;
  std::call_once(once, [] {
    qRegisterMetaType<palpation::hal::StereoPair>("palpation::hal::StereoPair");
    qRegisterMetaType<palpation::hal::ForceSample>("palpation::hal::ForceSample");
    qRegisterMetaType<std::vector<palpation::hal::ForceSample>>("std::vector<palpation::hal::ForceSample>");
    qRegisterMetaType<palpation::acquisition::CaptureThread>("palpation::acquisition::CaptureThread");
    qRegisterMetaType<palpation::acquisition::ThreadState>("palpation::acquisition::ThreadState");
  });
}

namespace {
int index_of(CaptureThread t) { return static_cast<int>(t); }
}  // namespace

// ---------------------------------------------------------------------------------------
// The threads are std::threads and the locks std::mutex / std::condition_variable (not
// QThread / QMutex): ThreadSanitizer sees pthread primitives, while Qt 5's QMutex is a futex
// it cannot see, so with Qt's it would report every handover as a race (docs/acquisition.md).
// A thread of the session: started and joined by the session.
class SessionThread {
 public:
  virtual ~SessionThread() = default;  // the session joins its threads (stop()) before they go
  void start() {
    wait();
    before_start();
    thread_ = std::thread([this] { run(); });
  }
  // Asks run() to return (threads that wait on something of their own), then joins.
  void stop() {
    interrupt();
    wait();
  }
  void wait() {
    if (thread_.joinable()) thread_.join();
  }

 protected:
  virtual void run() = 0;
  virtual void before_start() {}
  virtual void interrupt() {}

 private:
  std::thread thread_;
};

// Shared state of the threads. Lock order (never the other way round):
//   round_trigger_mutex_ -> frame_buffer_mutex_ -> force_history_mutex_;
//   pair_delivery_mutex_ -> frame_buffer_mutex_.
class CaptureSession::Impl {
 public:
  Impl(CaptureSession* q, CaptureDevices devices, std::shared_ptr<const Clock> clock, CaptureOptions options);
  ~Impl();

  void start();
  void stop();
  void trigger_round();
  void set_devices(CaptureDevices devices);  // not while capturing

  // Called by the threads.
  bool wait_for_round(std::int64_t& last_round);
  void set_state(CaptureThread t, ThreadState s);
  void report(CaptureThread t, const std::string& device_message);
  void clear_report(CaptureThread t);
  void store_frame(hal::SourceId eye, std::int64_t round, hal::Frame frame);
  void store_force(std::vector<hal::ForceSample> samples);
  void deliver_ready_pairs(bool flush = false);
  bool force_live() const {
    return force_thread_ && state(CaptureThread::Force) != ThreadState::Terminated;
  }
  ThreadState state(CaptureThread t) const { return states_[index_of(t)].load(); }
  double now_s() const { return clock_->now_s(); }
  const CaptureOptions& options() const { return options_; }

  CaptureSession* q_;
  std::shared_ptr<const Clock> clock_;
  CaptureOptions options_;
  std::array<QString, kCaptureThreadCount> names_;

  std::unique_ptr<SessionThread> left_thread_;
  std::unique_ptr<SessionThread> right_thread_;
  std::unique_ptr<SessionThread> force_thread_;
  std::unique_ptr<SessionThread> timer_thread_;

  std::atomic<bool> capturing_{false};
  std::array<std::atomic<ThreadState>, kCaptureThreadCount> states_;

  // Round trigger: the timer announces a round, the three threads wait for it.
  mutable std::mutex round_trigger_mutex_;
  std::condition_variable round_triggered_;
  std::int64_t latest_round_ = 0;
  bool stopping_ = false;
  double last_trigger_s_ = std::numeric_limits<double>::quiet_NaN();
  std::int64_t periods_ = 0;
  double period_sum_s_ = 0.0;
  double period_dev_sq_sum_ = 0.0;
  double period_dev_max_s_ = 0.0;

  // The shared frame buffer the two grabbers serialise on (thesis 2.2).
  mutable std::mutex frame_buffer_mutex_;
  StereoRoundBuffer frame_buffer_;
  // Keeps pairReady in round order while emitting outside frame_buffer_mutex_.
  std::mutex pair_delivery_mutex_;

  mutable std::mutex force_history_mutex_;
  ForceHistory force_history_;
  std::int64_t force_samples_ = 0;
  std::int64_t force_serial_gaps_ = 0;
  std::int64_t last_serial_ = -1;

  mutable std::mutex status_mutex_;
  std::array<QString, kCaptureThreadCount> status_;

  // Tare: the GUI asks (any thread), the force reader carries it out on its own thread, where
  // the device lives (0 = nothing asked).
  bool force_supports_tare_ = false;
  std::atomic<int> tare_request_{0};
};

namespace {

// Base of the three device threads: opens the device, then on every round reads it and stores
// what it read; a failed read is reported (once per distinct message) and the thread stays
// Blocked until a read succeeds again; a device that closed itself (unplugged) ends the
// thread. Any escaping exception becomes a status message; the thread always ends Terminated.
class CaptureWorker : public SessionThread {
 public:
  CaptureWorker(CaptureSession::Impl& session, CaptureThread which) : session_(session), which_(which) {}

 protected:
  void run() final {
    try {
      capture_rounds();
    } catch (const std::exception& e) {
      session_.report(which_, std::string("internal error: ") + e.what());
    } catch (...) {
      session_.report(which_, "internal error (unknown exception)");
    }
    session_.set_state(which_, ThreadState::Terminated);
  }
  virtual Status open_device() = 0;
  virtual bool device_open() const = 0;
  virtual void close_device() = 0;
  // Reads the device once (blocking up to its timeout) and keeps what it read.
  virtual Status read_device() = 0;
  // What was read is usable (a read that succeeded can still deliver nothing usable).
  virtual Status check_read() { return Status::success(); }
  virtual void store_read(std::int64_t round) = 0;

  CaptureSession::Impl& session_;
  CaptureThread which_;

 private:
  void capture_rounds() {
    if (Status st = open_device(); !st) {
      session_.report(which_, "cannot open: " + st.error());
      return;
    }
    session_.set_state(which_, ThreadState::Ready);
    std::int64_t round = 0;
    bool failing = false;
    while (true) {
      // After a transient failure the thread stays Blocked until a read succeeds again.
      session_.set_state(which_, failing ? ThreadState::Blocked : ThreadState::Waiting);
      if (!session_.wait_for_round(round)) break;
      session_.set_state(which_, failing ? ThreadState::Blocked : ThreadState::Running);
      if (Status st = read_device(); !st) {
        session_.report(which_, st.error());
        if (!device_open()) break;  // unplugged: the device says it stays closed
        failing = true;
        continue;
      }
      if (failing) session_.clear_report(which_);
      failing = false;
      if (Status st = check_read(); !st) {
        session_.report(which_, st.error());
        failing = true;
        continue;
      }
      session_.set_state(which_, ThreadState::Running);
      store_read(round);
    }
    close_device();
  }
};

// One frame grabber (thesis fig. 2.10): wait for the round, grab, store under the mutex.
class FrameGrabberThread final : public CaptureWorker {
 public:
  FrameGrabberThread(CaptureSession::Impl& s, CaptureThread which, std::unique_ptr<hal::CameraDevice> camera)
      : CaptureWorker(s, which), camera_(std::move(camera)) {}

 private:
  Status open_device() override { return camera_->open(); }
  bool device_open() const override { return camera_->is_open(); }
  void close_device() override { camera_->close(); }
  Status read_device() override {
    Result<hal::Frame> frame = camera_->grab(session_.options().grab_timeout_s);
    if (!frame) return Status::failure(frame.error());
    frame_ = std::move(*frame);
    return Status::success();
  }
  Status check_read() override {
    return frame_.empty() ? Status::failure("device delivered an empty frame") : Status::success();
  }
  void store_read(std::int64_t round) override {
    const hal::SourceId eye = which_ == CaptureThread::Left ? hal::SourceId::Left : hal::SourceId::Right;
    frame_.source = eye;
    session_.store_frame(eye, round, std::move(frame_));
    frame_ = hal::Frame{};
  }

  std::unique_ptr<hal::CameraDevice> camera_;
  hal::Frame frame_;
};

// The interrogator reader: on every round it takes all samples that arrived since the last
// one (about 30 at 1 kHz) and keeps each of them.
class ForceReaderThread final : public CaptureWorker {
 public:
  ForceReaderThread(CaptureSession::Impl& s, std::unique_ptr<hal::ForceSensor> sensor)
      : CaptureWorker(s, CaptureThread::Force), sensor_(std::move(sensor)) {}

 private:
  Status open_device() override { return sensor_->open(); }
  bool device_open() const override { return sensor_->is_open(); }
  void close_device() override { sensor_->close(); }
  Status read_device() override {
    if (const int n = session_.tare_request_.exchange(0); n > 0) {
      const Status st = sensor_->tare(n);
      emit session_.q_->tareStarted(st.ok(), st.ok() ? QString() : QString::fromStdString(st.error()));
    }
    auto samples = sensor_->read(session_.options().force_read_timeout_s);
    if (!samples) return Status::failure(samples.error());
    samples_ = std::move(*samples);
    return Status::success();
  }
  void store_read(std::int64_t) override {
    session_.store_force(std::move(samples_));
    samples_.clear();
  }

  std::unique_ptr<hal::ForceSensor> sensor_;
  std::vector<hal::ForceSample> samples_;
};

// The 30 ms timer (thesis: the timer interrupts every 30 ms to trigger a new capture round):
// absolute deadlines on the steady clock, so the period does not drift; a tick that comes
// more than a period late is not caught up in a burst (the next one is a period later).
class RoundTimerThread final : public SessionThread {
 public:
  explicit RoundTimerThread(CaptureSession::Impl& s) : session_(s) {}
  ~RoundTimerThread() override { stop(); }

 private:
  void before_start() override {
    std::lock_guard<std::mutex> lock(timer_mutex_);
    quit_ = false;
  }
  void interrupt() override {
    {
      std::lock_guard<std::mutex> lock(timer_mutex_);
      quit_ = true;
    }
    timer_cv_.notify_all();
  }
  void run() override {
    using clock = std::chrono::steady_clock;
    const auto period = std::chrono::duration_cast<clock::duration>(
        std::chrono::duration<double>(session_.options().round_period_s));
    auto next = clock::now() + period;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(timer_mutex_);
        if (timer_cv_.wait_until(lock, next, [this] { return quit_; })) return;
      }
      session_.trigger_round();
      next += period;
      if (const auto now = clock::now(); next < now) next = now + period;
    }
  }
  CaptureSession::Impl& session_;
  std::mutex timer_mutex_;  // guards quit_
  std::condition_variable timer_cv_;
  bool quit_ = false;
};

}  // namespace

CaptureSession::Impl::Impl(CaptureSession* q, CaptureDevices devices, std::shared_ptr<const Clock> clock,
                           CaptureOptions options)
    : q_(q), clock_(std::move(clock)), options_(options), frame_buffer_(options), force_history_(options.force_history_s) {
  set_devices(std::move(devices));
  if (options_.timer_enabled && options_.round_period_s > 0.0) timer_thread_ = std::make_unique<RoundTimerThread>(*this);
}

CaptureSession::Impl::~Impl() { stop(); }

void CaptureSession::Impl::set_devices(CaptureDevices devices) {
  for (auto& s : states_) s.store(ThreadState::Initialised);
  for (auto& n : names_) n.clear();
  names_[index_of(CaptureThread::Left)] = QString::fromStdString(devices.left->info().name);
  names_[index_of(CaptureThread::Right)] = QString::fromStdString(devices.right->info().name);
  if (devices.force) names_[index_of(CaptureThread::Force)] = QString::fromStdString(devices.force->info().name);
  force_supports_tare_ = devices.force && devices.force->supports_tare();
  left_thread_ = std::make_unique<FrameGrabberThread>(*this, CaptureThread::Left, std::move(devices.left));
  right_thread_ = std::make_unique<FrameGrabberThread>(*this, CaptureThread::Right, std::move(devices.right));
  force_thread_.reset();
  if (devices.force) force_thread_ = std::make_unique<ForceReaderThread>(*this, std::move(devices.force));
}

void CaptureSession::Impl::start() {
  if (capturing_.load()) return;
  {
    std::lock_guard<std::mutex> round_lock(round_trigger_mutex_);
    stopping_ = false;
    latest_round_ = 0;
    last_trigger_s_ = std::numeric_limits<double>::quiet_NaN();
    periods_ = 0;
    period_sum_s_ = period_dev_sq_sum_ = period_dev_max_s_ = 0.0;
  }
  {
    std::lock_guard<std::mutex> buffer_lock(frame_buffer_mutex_);
    frame_buffer_.reset();
  }
  {
    std::lock_guard<std::mutex> force_lock(force_history_mutex_);
    force_history_.clear();
    force_samples_ = force_serial_gaps_ = 0;
    last_serial_ = -1;
  }
  tare_request_.store(0);  // a request from before this start is stale
  for (int i = 0; i < kCaptureThreadCount; ++i) {
    clear_report(static_cast<CaptureThread>(i));
    if (i != index_of(CaptureThread::Force) || force_thread_) set_state(static_cast<CaptureThread>(i), ThreadState::Initialised);
  }
  capturing_.store(true);
  left_thread_->start();
  right_thread_->start();
  if (force_thread_) force_thread_->start();
  if (timer_thread_) timer_thread_->start();
  emit q_->capturingChanged(true);
}

void CaptureSession::Impl::stop() {
  if (!capturing_.exchange(false)) return;
  if (timer_thread_) timer_thread_->stop();
  {
    std::lock_guard<std::mutex> round_lock(round_trigger_mutex_);
    stopping_ = true;
    round_triggered_.notify_all();
  }
  left_thread_->wait();
  right_thread_->wait();
  if (force_thread_) force_thread_->wait();
  deliver_ready_pairs(/*flush=*/true);
  {
    std::lock_guard<std::mutex> buffer_lock(frame_buffer_mutex_);
    frame_buffer_.close_open_rounds();
  }
  emit q_->capturingChanged(false);
}

void CaptureSession::Impl::trigger_round() {
  if (!capturing_.load()) return;
  const double t_s = now_s();
  {
    std::lock_guard<std::mutex> round_lock(round_trigger_mutex_);
    if (stopping_) return;
    if (!std::isnan(last_trigger_s_)) {
      const double period_s = t_s - last_trigger_s_;
      const double dev_s = period_s - options_.round_period_s;
      ++periods_;
      period_sum_s_ += period_s;
      period_dev_sq_sum_ += dev_s * dev_s;
      period_dev_max_s_ = std::max(period_dev_max_s_, std::abs(dev_s));
    }
    last_trigger_s_ = t_s;
    const std::int64_t round = ++latest_round_;
    {
      std::lock_guard<std::mutex> buffer_lock(frame_buffer_mutex_);
      frame_buffer_.open_round(round, t_s);
    }
    round_triggered_.notify_all();
  }
  deliver_ready_pairs();  // pairs that waited long enough for their force sample
}

bool CaptureSession::Impl::wait_for_round(std::int64_t& last_round) {
  std::unique_lock<std::mutex> round_lock(round_trigger_mutex_);
  round_triggered_.wait(round_lock, [&] { return stopping_ || latest_round_ > last_round; });
  if (stopping_) return false;
  // A thread still busy when rounds came goes straight to the newest one; the rounds it
  // skipped stay incomplete (counted) rather than queueing stale work.
  last_round = latest_round_;
  return true;
}

void CaptureSession::Impl::set_state(CaptureThread t, ThreadState s) {
  if (states_[index_of(t)].exchange(s) != s) emit q_->threadStateChanged(t, s);
}

void CaptureSession::Impl::report(CaptureThread t, const std::string& device_message) {
  QString name = names_[index_of(t)];
  QString line = QString::fromUtf8(to_string(t)) + (name.isEmpty() ? QString() : " " + name) + ": " +
                 QString::fromStdString(device_message);
  line.replace('\n', ' ');
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    if (status_[index_of(t)] == line) return;
    status_[index_of(t)] = line;
  }
  emit q_->deviceStatusChanged(t, line);
}

void CaptureSession::Impl::clear_report(CaptureThread t) {
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    if (status_[index_of(t)].isEmpty()) return;
    status_[index_of(t)].clear();
  }
  emit q_->deviceStatusChanged(t, QString());
}

void CaptureSession::Impl::store_frame(hal::SourceId eye, std::int64_t round, hal::Frame frame) {
  const CaptureThread t = eye == hal::SourceId::Left ? CaptureThread::Left : CaptureThread::Right;
  {
    std::unique_lock<std::mutex> buffer_lock(frame_buffer_mutex_, std::try_to_lock);
    if (!buffer_lock.owns_lock()) {
      set_state(t, ThreadState::Blocked);  // the other grabber holds the buffer (thesis fig. 2.11)
      buffer_lock.lock();
      set_state(t, ThreadState::Running);
    }
    frame_buffer_.put(eye, round, std::move(frame), now_s());
  }
  deliver_ready_pairs();
}

void CaptureSession::Impl::store_force(std::vector<hal::ForceSample> samples) {
  if (samples.empty()) return;
  {
    std::lock_guard<std::mutex> force_lock(force_history_mutex_);
    for (const auto& s : samples) {
      const auto serial = static_cast<std::int64_t>(s.serial);
      if (last_serial_ >= 0 && serial > last_serial_ + 1) force_serial_gaps_ += serial - last_serial_ - 1;
      last_serial_ = serial;
    }
    force_samples_ += static_cast<std::int64_t>(samples.size());
    force_history_.append(samples);
  }
  emit q_->forceSamples(samples);
  deliver_ready_pairs();
}

void CaptureSession::Impl::deliver_ready_pairs(bool flush) {
  std::lock_guard<std::mutex> delivery_lock(pair_delivery_mutex_);
  std::vector<hal::StereoPair> ready;
  {
    std::lock_guard<std::mutex> buffer_lock(frame_buffer_mutex_);
    std::lock_guard<std::mutex> force_lock(force_history_mutex_);
    ready = frame_buffer_.take_ready(force_history_, force_live(), now_s(), flush);
  }
  for (const auto& pair : ready) emit q_->pairReady(pair);
}

// ---------------------------------------------------------------------------------------

CaptureSession::CaptureSession(CaptureDevices devices, std::shared_ptr<const Clock> clock, CaptureOptions options,
                               QObject* parent)
    : QObject(parent) {
  register_capture_metatypes();
  impl_ = std::make_unique<Impl>(this, std::move(devices), std::move(clock), options);
}

CaptureSession::~CaptureSession() { impl_->stop(); }

bool CaptureSession::is_capturing() const { return impl_->capturing_.load(); }
bool CaptureSession::has_force() const { return impl_->force_thread_ != nullptr; }
bool CaptureSession::force_supports_tare() const { return impl_->force_supports_tare_; }

void CaptureSession::request_tare(int samples) {
  if (!impl_->force_thread_) {
    emit tareStarted(false, tr("tare: no force sensor"));
    return;
  }
  if (!impl_->force_supports_tare_) {
    emit tareStarted(false, tr("tare: %1 cannot tare").arg(impl_->names_[static_cast<std::size_t>(CaptureThread::Force)]));
    return;
  }
  if (!impl_->capturing_.load()) {
    emit tareStarted(false, tr("tare: start capturing first (the force sensor is read only while capturing)"));
    return;
  }
  impl_->tare_request_.store(std::clamp(samples, 1, 100'000));
}
ThreadState CaptureSession::state(CaptureThread thread) const { return impl_->state(thread); }
const CaptureOptions& CaptureSession::options() const { return impl_->options_; }
QString CaptureSession::device_name(CaptureThread thread) const { return impl_->names_[index_of(thread)]; }

QString CaptureSession::device_status(CaptureThread thread) const {
  std::lock_guard<std::mutex> lock(impl_->status_mutex_);
  return impl_->status_[index_of(thread)];
}

CaptureCounters CaptureSession::counters() const {
  CaptureCounters c;
  {
    std::lock_guard<std::mutex> round_lock(impl_->round_trigger_mutex_);
    c.rounds = impl_->latest_round_;
    if (impl_->periods_ > 0) {
      const double n = static_cast<double>(impl_->periods_);
      c.period_mean_s = impl_->period_sum_s_ / n;
      c.period_jitter_rms_s = std::sqrt(impl_->period_dev_sq_sum_ / n);
      c.period_jitter_max_s = impl_->period_dev_max_s_;
    }
  }
  {
    std::lock_guard<std::mutex> buffer_lock(impl_->frame_buffer_mutex_);
    const RoundBufferCounters& b = impl_->frame_buffer_.counters();
    c.pairs = b.pairs;
    c.late_rounds = b.late_rounds;
    c.incomplete_rounds = b.incomplete_rounds;
    c.unpaired_left = b.unpaired_left;
    c.unpaired_right = b.unpaired_right;
    c.dropped_left = b.dropped_left;
    c.dropped_right = b.dropped_right;
    c.pairs_without_force = b.pairs_without_force;
    c.skew_last_s = b.skew_last_s;
    c.skew_max_abs_s = b.skew_max_abs_s;
  }
  {
    std::lock_guard<std::mutex> force_lock(impl_->force_history_mutex_);
    c.force_samples = impl_->force_samples_;
    c.force_serial_gaps = impl_->force_serial_gaps_;
  }
  return c;
}

Status CaptureSession::replace_devices(CaptureDevices devices) {
  if (impl_->capturing_.load()) return Status::failure("stop capturing before changing the devices");
  if (!devices.left || !devices.right) return Status::failure("both cameras are needed");
  impl_->set_devices(std::move(devices));
  for (int i = 0; i < kCaptureThreadCount; ++i) {
    impl_->clear_report(static_cast<CaptureThread>(i));
    emit threadStateChanged(static_cast<CaptureThread>(i), ThreadState::Initialised);
  }
  return Status::success();
}

void CaptureSession::start_capturing() { impl_->start(); }
void CaptureSession::stop_capturing() { impl_->stop(); }
void CaptureSession::trigger_round() { impl_->trigger_round(); }

}  // namespace palpation::acquisition
