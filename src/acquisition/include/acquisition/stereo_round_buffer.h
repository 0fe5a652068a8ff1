#pragma once
// The shared frame buffer of the two frame-grabber threads (thesis fig. 2.9-2.10): each timer
// round opens a slot, each eye puts the frame it grabbed for that round, and a slot holding
// both eyes becomes a stereo pair. Complete pairs wait here until the force stream has
// passed their time, so the force attached is really the nearest sample, not merely the
// newest one read so far. Not thread-safe: CaptureSession guards it with its
// frame-buffer mutex. Pure bookkeeping, so the pairing and the counters are tested
// without threads.

#include <acquisition/capture_types.h>
#include <acquisition/force_history.h>
#include <hal/types.h>

#include <cstdint>
#include <deque>
#include <limits>
#include <optional>
#include <map>
#include <vector>

namespace palpation::acquisition {

// Dropped-frame count from a device's frame counter: a gap of k indices is k lost frames.
class FrameIndexGaps {
 public:
  // Frames skipped before `index` (0 for the first frame or a consecutive one; an index that
  // goes backwards or repeats restarts the count rather than counting negative drops).
  std::int64_t observe(std::int64_t index);
  void reset() { last_ = -1; }

 private:
  std::int64_t last_ = -1;
};

struct RoundBufferCounters {
  std::int64_t pairs = 0;
  std::int64_t late_rounds = 0;
  std::int64_t incomplete_rounds = 0;
  std::int64_t dropped_left = 0;
  std::int64_t dropped_right = 0;
  std::int64_t pairs_without_force = 0;
  double skew_last_s = std::numeric_limits<double>::quiet_NaN();
  double skew_max_abs_s = std::numeric_limits<double>::quiet_NaN();
};

class StereoRoundBuffer {
 public:
  explicit StereoRoundBuffer(const CaptureOptions& options) : options_(options) {}

  void reset();
  // A timer round was triggered at trigger_time_s. Rounds that can no longer complete (older
  // than grab_timeout_s + 2 periods: no grab for them can still be running) are given up.
  void open_round(std::int64_t round, double trigger_time_s);
  // Capture stopped: every open round is given up (incomplete).
  void close_open_rounds();
  // An eye's frame for `round`, stored at now_s. Completing a round queues its pair and
  // gives up the older rounds that are still missing an eye (incomplete rounds).
  void put(hal::SourceId eye, std::int64_t round, hal::Frame frame, double now_s);
  // The queued pairs whose force can be decided now, in round order, with the nearest
  // force sample attached. A pair is decided once the force stream covers its time, once it
  // waited force_pairing_wait_s, at once when there is no live force stream, or on `flush`.
  std::vector<hal::StereoPair> take_ready(const ForceHistory& force, bool force_live, double now_s,
                                          bool flush = false);

  const RoundBufferCounters& counters() const { return counters_; }
  std::size_t open_rounds() const { return slots_.size(); }
  std::size_t queued_pairs() const { return queued_.size(); }

 private:
  struct Slot {
    double trigger_time_s = 0.0;
    std::optional<hal::Frame> left;
    std::optional<hal::Frame> right;
  };
  struct QueuedPair {
    hal::StereoPair pair;
    double completed_s = 0.0;
  };
  static constexpr std::size_t kMaxOpenRounds = 16;  // a stuck eye must not grow the buffer

  CaptureOptions options_;
  std::map<std::int64_t, Slot> slots_;
  std::deque<QueuedPair> queued_;
  FrameIndexGaps gaps_left_;
  FrameIndexGaps gaps_right_;
  RoundBufferCounters counters_;
};

}  // namespace palpation::acquisition
