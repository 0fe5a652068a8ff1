#include <hal/replay.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

namespace palpation::hal {

namespace {
constexpr const char* kEndOfSession = "end of session";
// How often a waiting grab()/read() looks at the timeline again: well under a frame period.
constexpr auto kPollInterval = std::chrono::milliseconds(1);
}  // namespace

bool is_end_of_session(const std::string& error) { return error.rfind(kEndOfSession, 0) == 0; }

ReplayTimeline::ReplayTimeline(std::shared_ptr<const session::SessionReader> session, ReplayOptions options,
                               std::shared_ptr<const Clock> clock)
    : session_(std::move(session)), options_(options), clock_(clock ? std::move(clock) : std::make_shared<MonotonicClock>()) {
  if (!(options_.speed > 0.0)) options_.speed = 1.0;
  paused_ = options_.start_paused;
  if (paused_) held_ = frame_count() > 0 ? 0 : -1;
  const auto& f = session_->frames();
  const auto& force = session_->force_blocks();
  anchor_session_s_ = !f.empty() ? f.front().time_s() : (!force.empty() ? force.front().first_time_s : 0.0);
}

std::int64_t ReplayTimeline::frame_count() const { return static_cast<std::int64_t>(session_->frames().size()); }

double ReplayTimeline::frame_time(std::int64_t position) const {
  return session_->frames()[static_cast<std::size_t>(position)].time_s();
}

void ReplayTimeline::start_locked() {
  if (started_) return;
  started_ = true;
  anchor_clock_s_ = clock_->now_s();
}

double ReplayTimeline::session_time_locked() const {
  return anchor_session_s_ + (clock_->now_s() - anchor_clock_s_) * options_.speed;
}

// Newest frame whose (pair) time is <= t, or -1.
std::int64_t ReplayTimeline::due_locked(double t) const {
  const auto& f = session_->frames();
  auto it = std::upper_bound(f.begin(), f.end(), t,
                             [](double v, const session::FrameRecord& r) { return v < r.time_s(); });
  return static_cast<std::int64_t>(it - f.begin()) - 1;
}

std::int64_t ReplayTimeline::position_locked() const {
  if (paused_) return held_;
  if (options_.mode == ReplayMode::AsFastAsPossible) return max_delivered_;
  if (!started_) return -1;
  return due_locked(session_time_locked());
}

void ReplayTimeline::play() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!paused_) return;
  paused_ = false;
  start_locked();
  if (held_ >= 0) {
    anchor_session_s_ = frame_time(held_);
    max_delivered_ = held_;
  }
  anchor_clock_s_ = clock_->now_s();
}

void ReplayTimeline::pause() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (paused_) return;
  held_ = position_locked();
  paused_ = true;
}

bool ReplayTimeline::paused() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return paused_;
}

void ReplayTimeline::step(std::int64_t frames) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::int64_t current = position_locked();
  paused_ = true;
  const std::int64_t target = std::clamp<std::int64_t>(current + frames, frame_count() > 0 ? 0 : -1, frame_count() - 1);
  if (target < current) {  // backwards: devices must rewind
    ++generation_;
    reset_to_ = target;
  }
  held_ = target;
}

Status ReplayTimeline::seek(std::int64_t position) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (position < 0 || position >= frame_count())
    return Status::failure("seek: frame " + std::to_string(position) + " outside 0.." + std::to_string(frame_count() - 1));
  ++generation_;
  reset_to_ = position;
  start_locked();
  if (paused_) held_ = position;
  anchor_session_s_ = frame_time(position);
  anchor_clock_s_ = clock_->now_s();
  max_delivered_ = position - 1;
  return Status::success();
}

Status ReplayTimeline::set_speed(double speed) {
  if (!(speed > 0.0) || !std::isfinite(speed)) return Status::failure("replay speed must be > 0");
  std::lock_guard<std::mutex> lock(mutex_);
  if (started_ && !paused_) {  // keep the current session time continuous
    anchor_session_s_ = session_time_locked();
    anchor_clock_s_ = clock_->now_s();
  }
  options_.speed = speed;
  return Status::success();
}

std::int64_t ReplayTimeline::position() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return position_locked();
}

ReplayTimeline::View ReplayTimeline::view() {
  std::lock_guard<std::mutex> lock(mutex_);
  start_locked();
  View v;
  v.generation = generation_;
  v.reset_to = reset_to_;
  v.as_fast = !paused_ && options_.mode == ReplayMode::AsFastAsPossible;
  const std::int64_t n = frame_count();
  if (paused_) {
    v.due = held_;
    v.limit_time_s = held_ >= 0 ? frame_time(held_) : -std::numeric_limits<double>::infinity();
  } else if (v.as_fast) {
    v.due = max_delivered_;
    v.limit_time_s = max_delivered_ >= 0 ? frame_time(max_delivered_) : -std::numeric_limits<double>::infinity();
    v.all_frames_due = n == 0 || max_delivered_ >= n - 1;
  } else {
    const double t = session_time_locked();
    v.due = due_locked(t);
    v.limit_time_s = t;
  }
  return v;
}

void ReplayTimeline::note_delivered(std::int64_t position) {
  std::lock_guard<std::mutex> lock(mutex_);
  max_delivered_ = std::max(max_delivered_, position);
}

// ---------------------------------------------------------------------------------------

ReplayCamera::ReplayCamera(std::shared_ptr<ReplayTimeline> timeline, SourceId eye)
    : timeline_(std::move(timeline)), eye_(eye) {}

Status ReplayCamera::open() {
  if (eye_ != SourceId::Left && eye_ != SourceId::Right) return Status::failure("replay camera: eye must be left or right");
  video_ = std::make_unique<session::SessionVideoReader>(timeline_->session_ptr(), eye_);
  open_ = true;
  return Status::success();
}

void ReplayCamera::close() {
  video_.reset();
  open_ = false;
}

CameraInfo ReplayCamera::info() const {
  const auto& meta = timeline_->session().metadata();
  return {"replay:" + timeline_->session().dir() + "/" + to_string(eye_), meta.video.width, meta.video.height, meta.fps};
}

bool ReplayCamera::at_end() const { return last_delivered_ >= timeline_->frame_count() - 1; }

Result<Frame> ReplayCamera::deliver(std::int64_t position) {
  auto image = video_->read(position);
  if (!image) return Result<Frame>::failure(image.error());
  const auto& rec = timeline_->session().frames()[static_cast<std::size_t>(position)];
  Frame f;
  f.image = std::move(*image);
  f.time_s = eye_ == SourceId::Left ? rec.t_left_s : rec.t_right_s;
  f.index = rec.frame;
  f.source = eye_;
  last_delivered_ = position;
  timeline_->note_delivered(position);
  return f;
}

Result<Frame> ReplayCamera::grab(double timeout_s) {
  using R = Result<Frame>;
  if (!open_) return R::failure("replay camera: not open");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::max(0.0, timeout_s));
  const std::int64_t n = timeline_->frame_count();
  for (;;) {
    ReplayTimeline::View v = timeline_->view();
    if (v.generation != generation_) {  // a seek: rewind
      generation_ = v.generation;
      last_delivered_ = v.reset_to - 1;
    }
    if (v.as_fast) {
      if (last_delivered_ + 1 >= n) return R::failure(std::string(kEndOfSession) + " (" + std::to_string(n) + " frames)");
      return deliver(last_delivered_ + 1);
    }
    if (v.due > last_delivered_) return deliver(v.due);  // frames skipped in between were too late
    if (last_delivered_ >= n - 1) return R::failure(std::string(kEndOfSession) + " (" + std::to_string(n) + " frames)");
    if (std::chrono::steady_clock::now() >= deadline)
      return R::failure(timeline_->paused() ? "timeout: replay paused" : "timeout: no new replay frame");
    std::this_thread::sleep_for(kPollInterval);
  }
}

// ---------------------------------------------------------------------------------------

ReplayForceSensor::ReplayForceSensor(std::shared_ptr<ReplayTimeline> timeline)
    : timeline_(std::move(timeline)), force_(timeline_->shared_session()) {}

Status ReplayForceSensor::open() {
  open_ = true;
  return Status::success();
}

void ReplayForceSensor::close() { open_ = false; }

ForceSensorInfo ReplayForceSensor::info() const {
  return {"replay:" + timeline_->session().dir(), timeline_->session().metadata().force_rate_hz};
}

Result<std::vector<ForceSample>> ReplayForceSensor::read(double timeout_s) {
  using R = Result<std::vector<ForceSample>>;
  // At most one block per read, so an as-fast replay never holds the whole table.
  constexpr auto kMaxBatch = static_cast<std::size_t>(session::kForceBlockRows);
  if (!open_) return R::failure("replay force sensor: not open");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(std::max(0.0, timeout_s));
  for (;;) {
    ReplayTimeline::View v = timeline_->view();
    if (v.generation != generation_) {  // a seek: continue after the frame before the target
      generation_ = v.generation;
      if (Status st = force_.seek_to_pair(v.reset_to); !st) return R::failure(st.error());
    }
    if (force_.at_end())
      return R::failure(std::string(kEndOfSession) + " (" + std::to_string(timeline_->session().force_count()) +
                        " force samples)");
    std::vector<ForceSample> out;
    const double limit = v.all_frames_due ? std::numeric_limits<double>::infinity() : v.limit_time_s;
    if (Status st = force_.read_until(limit, out, kMaxBatch); !st) return R::failure(st.error());
    if (!out.empty()) return out;
    if (std::chrono::steady_clock::now() >= deadline)
      return R::failure(timeline_->paused() ? "timeout: replay paused" : "timeout: no new replay force sample");
    std::this_thread::sleep_for(kPollInterval);
  }
}

Result<std::shared_ptr<ReplayTimeline>> open_replay(const std::string& dir, ReplayOptions options,
                                                    std::shared_ptr<const Clock> clock) {
  auto session = session::SessionReader::open(dir);
  if (!session) return Result<std::shared_ptr<ReplayTimeline>>::failure(session.error());
  return std::make_shared<ReplayTimeline>(*session, options, std::move(clock));
}

}  // namespace palpation::hal
