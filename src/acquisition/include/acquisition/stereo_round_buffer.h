#pragma once
// The shared frame buffer of the two frame-grabber threads (thesis fig. 2.9-2.10). Each
// timer round opens a slot; each eye puts the frame it grabbed for that round. Frames are
// paired by TIME, not blindly by round: the left and right frames nearest in time (within
// max_pair_skew_s, half a round by default) form a stereo pair, normally the two of one
// round. Why: two free-running grabbers woken by the same tick can straddle a frame
// boundary, one grabbing frame k and the other k+1, for a whole run (measured on the
// simulated rig: median skew 30 ms when pairing by round only); a 30 ms skew turns tool
// motion into false disparity. A frame whose partner cannot come any more (the other eye's
// frames are already later) is discarded and counted, never paired with a stale frame.
// Complete pairs then wait here until the force stream has passed their time, so the force
// attached is really the nearest sample. Not thread-safe: CaptureSession guards it with its
// frame-buffer mutex. Pure bookkeeping, so pairing and counters are tested without threads.

#include <acquisition/capture_types.h>
#include <acquisition/force_history.h>
#include <hal/types.h>

#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <optional>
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
  std::int64_t unpaired_left = 0;
  std::int64_t unpaired_right = 0;
  std::int64_t pairs_without_force = 0;
  double skew_last_s = std::numeric_limits<double>::quiet_NaN();
  double skew_max_abs_s = std::numeric_limits<double>::quiet_NaN();
};

class StereoRoundBuffer {
 public:
  explicit StereoRoundBuffer(const CaptureOptions& options) : options_(options) {}

  void reset();
  // A timer round was triggered at trigger_time_s. Rounds and waiting frames that can no
  // longer complete (older than grab_timeout_s + 2 periods: no grab for them can still be
  // running) are given up and counted.
  void open_round(std::int64_t round, double trigger_time_s);
  // Capture stopped: every open round is incomplete, every waiting frame unpaired.
  void close_open_rounds();
  // An eye's frame grabbed in `round`, stored at now_s; pairs it if its partner is here.
  void put(hal::SourceId eye, std::int64_t round, hal::Frame frame, double now_s);
  // The queued pairs whose force can be decided now, in order, with the nearest force
  // sample attached. A pair is decided once the force stream covers its time, once it
  // waited force_pairing_wait_s, at once when there is no live force stream, or on `flush`.
  std::vector<hal::StereoPair> take_ready(const ForceHistory& force, bool force_live, double now_s,
                                          bool flush = false);

  const RoundBufferCounters& counters() const { return counters_; }
  std::size_t open_rounds() const { return rounds_.size(); }
  std::size_t waiting_frames() const { return left_.size() + right_.size(); }
  std::size_t queued_pairs() const { return queued_.size(); }

 private:
  struct RoundSlot {
    double trigger_time_s = 0.0;
    bool left = false;
    bool right = false;
  };
  struct WaitingFrame {
    hal::Frame frame;
    std::int64_t round = 0;
    double trigger_time_s = 0.0;
    double stored_s = 0.0;
  };
  struct QueuedPair {
    hal::StereoPair pair;
    double completed_s = 0.0;
  };
  static constexpr std::size_t kMaxOpenRounds = 16;  // a stuck eye must not grow the buffer

  void match(double now_s);

  CaptureOptions options_;
  std::map<std::int64_t, RoundSlot> rounds_;
  std::deque<WaitingFrame> left_;
  std::deque<WaitingFrame> right_;
  std::deque<QueuedPair> queued_;
  FrameIndexGaps gaps_left_;
  FrameIndexGaps gaps_right_;
  RoundBufferCounters counters_;
};

}  // namespace palpation::acquisition
