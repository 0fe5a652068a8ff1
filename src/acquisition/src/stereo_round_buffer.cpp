#include <acquisition/stereo_round_buffer.h>

#include <cmath>

namespace palpation::acquisition {

std::int64_t FrameIndexGaps::observe(std::int64_t index) {
  const std::int64_t skipped = (last_ >= 0 && index > last_ + 1) ? index - last_ - 1 : 0;
  last_ = index;
  return skipped;
}

void StereoRoundBuffer::reset() {
  slots_.clear();
  queued_.clear();
  gaps_left_.reset();
  gaps_right_.reset();
  counters_ = RoundBufferCounters{};
}

void StereoRoundBuffer::open_round(std::int64_t round, double trigger_time_s) {
  const double give_up_before_s = trigger_time_s - options_.grab_timeout_s - 2.0 * options_.round_period_s;
  while (!slots_.empty() && slots_.begin()->second.trigger_time_s < give_up_before_s) {
    slots_.erase(slots_.begin());
    ++counters_.incomplete_rounds;
  }
  slots_[round].trigger_time_s = trigger_time_s;
  while (slots_.size() > kMaxOpenRounds) {
    slots_.erase(slots_.begin());
    ++counters_.incomplete_rounds;
  }
}

void StereoRoundBuffer::close_open_rounds() {
  counters_.incomplete_rounds += static_cast<std::int64_t>(slots_.size());
  slots_.clear();
}

void StereoRoundBuffer::put(hal::SourceId eye, std::int64_t round, hal::Frame frame, double now_s) {
  const bool left = eye == hal::SourceId::Left;
  if (left) {
    counters_.dropped_left += gaps_left_.observe(frame.index);
  } else {
    counters_.dropped_right += gaps_right_.observe(frame.index);
  }
  auto it = slots_.find(round);
  if (it == slots_.end()) return;  // round already given up: the other eye moved on without it
  (left ? it->second.left : it->second.right) = std::move(frame);
  Slot& slot = it->second;
  if (!slot.left || !slot.right) return;

  QueuedPair q;
  q.pair.index = round;
  q.pair.left = std::move(*slot.left);
  q.pair.right = std::move(*slot.right);
  q.completed_s = now_s;
  const double skew_s = q.pair.skew_s();
  counters_.skew_last_s = skew_s;
  counters_.skew_max_abs_s =
      std::isnan(counters_.skew_max_abs_s) ? std::abs(skew_s) : std::max(counters_.skew_max_abs_s, std::abs(skew_s));
  if (options_.round_period_s > 0.0 && now_s - slot.trigger_time_s > options_.round_period_s) ++counters_.late_rounds;
  queued_.push_back(std::move(q));

  // Rounds before this one can no longer complete: both eyes work through rounds in order.
  for (auto old = slots_.begin(); old != it;) {
    old = slots_.erase(old);
    ++counters_.incomplete_rounds;
  }
  slots_.erase(it);
}

std::vector<hal::StereoPair> StereoRoundBuffer::take_ready(const ForceHistory& force, bool force_live, double now_s,
                                                          bool flush) {
  std::vector<hal::StereoPair> ready;
  while (!queued_.empty()) {
    QueuedPair& q = queued_.front();
    const double t_s = q.pair.time_s();
    const bool decided = flush || !force_live || force.covers(t_s) ||
                         now_s - q.completed_s >= options_.force_pairing_wait_s;
    if (!decided) break;  // keep round order: later pairs wait behind this one
    q.pair.force = force.nearest(t_s, options_.max_force_distance_s);
    if (!q.pair.force) ++counters_.pairs_without_force;
    ++counters_.pairs;
    ready.push_back(std::move(q.pair));
    queued_.pop_front();
  }
  return ready;
}

}  // namespace palpation::acquisition
