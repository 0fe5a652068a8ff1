#pragma once
// Replay devices: a recorded session behind the same CameraDevice / ForceSensor interfaces
// as the live grabbers, so the whole pipeline runs unchanged on a recording.
//
// One ReplayTimeline per session is shared by its ReplayCamera (left, right) and
// ReplayForceSensor; it says which recorded frame is due:
//  - RealTime: session time runs with the Clock (times `speed`) from the first grab/read;
//    grab() returns the newest frame due (frames the consumer was too slow for are
//    skipped, as with a live grabber) and waits for the next one otherwise;
//  - AsFastAsPossible: every grab() returns the next frame at once; force read() returns
//    the samples up to the newest frame delivered;
//  - paused: nothing new is due; step() makes the next frame due, seek() any frame.
// Frames come back with their recorded timestamps and frame numbers. When every frame
// was delivered, grab()/read() fail at once with an error starting "end of session"
// (see is_end_of_session) instead of blocking.

#include <core/clock.h>
#include <hal/devices.h>
#include <hal/session/session_reader.h>

#include <memory>
#include <mutex>

namespace palpation::hal {

enum class ReplayMode { RealTime, AsFastAsPossible };

struct ReplayOptions {
  ReplayMode mode = ReplayMode::RealTime;
  double speed = 1.0;         // RealTime: session seconds per clock second (> 0)
  bool start_paused = false;  // start paused at frame 0 (step/seek/play to move)
};

// True for the error grab()/read() return once the recording is exhausted.
bool is_end_of_session(const std::string& error);

class ReplayTimeline {
 public:
  ReplayTimeline(std::shared_ptr<const session::SessionReader> session, ReplayOptions options,
                 std::shared_ptr<const Clock> clock);

  void play();
  void pause();
  bool paused() const;
  // Pauses and makes the frame `frames` positions after the current one due (clamped).
  void step(std::int64_t frames = 1);
  // Makes `position` (0 .. frame_count()-1) the next frame every device delivers; keeps
  // playing or paused as it was.
  Status seek(std::int64_t position);
  Status set_speed(double speed);

  std::int64_t frame_count() const;
  // The position of the frame due now (-1 before the first one).
  std::int64_t position() const;
  const session::SessionReader& session() const { return *session_; }
  const std::shared_ptr<const session::SessionReader>& shared_session() const { return session_; }
  std::shared_ptr<const session::SessionReader> session_ptr() const { return session_; }

  // Device side.
  struct View {
    std::uint64_t generation = 0;     // changes on every seek
    std::int64_t reset_to = 0;        // after a new generation, the next position to deliver
    bool as_fast = false;             // AsFastAsPossible and not paused
    std::int64_t due = -1;            // newest position due (not for as_fast)
    double limit_time_s = 0.0;        // force samples up to this time are due
    bool all_frames_due = false;      // force: the whole tail is due
  };
  View view();
  void note_delivered(std::int64_t position);  // AsFastAsPossible bookkeeping

 private:
  double frame_time(std::int64_t position) const;
  std::int64_t due_locked(double session_time_s) const;
  double session_time_locked() const;
  std::int64_t position_locked() const;
  void start_locked();

  std::shared_ptr<const session::SessionReader> session_;
  ReplayOptions options_;
  std::shared_ptr<const Clock> clock_;
  mutable std::mutex mutex_;
  bool started_ = false;
  bool paused_ = false;
  double anchor_clock_s_ = 0.0;
  double anchor_session_s_ = 0.0;
  std::int64_t held_ = -1;            // paused position
  std::int64_t max_delivered_ = -1;   // AsFastAsPossible progress
  std::uint64_t generation_ = 0;
  std::int64_t reset_to_ = 0;
};

class ReplayCamera final : public CameraDevice {
 public:
  ReplayCamera(std::shared_ptr<ReplayTimeline> timeline, SourceId eye);
  Status open() override;
  Result<Frame> grab(double timeout_s) override;
  void close() override;
  bool is_open() const override { return open_; }
  CameraInfo info() const override;
  bool at_end() const;  // every frame was delivered

 private:
  Result<Frame> deliver(std::int64_t position);

  std::shared_ptr<ReplayTimeline> timeline_;
  SourceId eye_;
  std::unique_ptr<session::SessionVideoReader> video_;
  bool open_ = false;
  std::uint64_t generation_ = 0;
  std::int64_t last_delivered_ = -1;
};

class ReplayForceSensor final : public ForceSensor {
 public:
  explicit ReplayForceSensor(std::shared_ptr<ReplayTimeline> timeline);
  Status open() override;
  Result<std::vector<ForceSample>> read(double timeout_s) override;
  void close() override;
  bool is_open() const override { return open_; }
  ForceSensorInfo info() const override;

 private:
  std::shared_ptr<ReplayTimeline> timeline_;
  bool open_ = false;
  std::uint64_t generation_ = 0;
  session::ForceCursor force_;
};

// Convenience: opens DIR and builds the timeline.
Result<std::shared_ptr<ReplayTimeline>> open_replay(const std::string& dir, ReplayOptions options,
                                                    std::shared_ptr<const Clock> clock);

}  // namespace palpation::hal
