#include <acquisition/stereo_round_buffer.h>

#include <cmath>

namespace palpation::acquisition {

std::int64_t FrameIndexGaps::observe(std::int64_t index) {
  const std::int64_t skipped = (last_ >= 0 && index > last_ + 1) ? index - last_ - 1 : 0;
  last_ = index;
  return skipped;
}

void StereoRoundBuffer::reset() {
  rounds_.clear();
  left_.clear();
  right_.clear();
  queued_.clear();
  gaps_left_.reset();
  gaps_right_.reset();
  counters_ = RoundBufferCounters{};
}

void StereoRoundBuffer::open_round(std::int64_t round, double trigger_time_s) {
  const double give_up_before_s = trigger_time_s - options_.grab_timeout_s - 2.0 * options_.round_period_s;
  while (!rounds_.empty() && rounds_.begin()->second.trigger_time_s < give_up_before_s) {
    rounds_.erase(rounds_.begin());
    ++counters_.incomplete_rounds;
  }
  rounds_[round].trigger_time_s = trigger_time_s;
  while (rounds_.size() > kMaxOpenRounds) {
    rounds_.erase(rounds_.begin());
    ++counters_.incomplete_rounds;
  }
  // A frame waiting that long has no partner coming (the other eye is stuck or dead).
  for (auto* q : {&left_, &right_}) {
    while (!q->empty() && q->front().stored_s < give_up_before_s) {
      q->pop_front();
      ++(q == &left_ ? counters_.unpaired_left : counters_.unpaired_right);
    }
  }
}

void StereoRoundBuffer::close_open_rounds() {
  counters_.incomplete_rounds += static_cast<std::int64_t>(rounds_.size());
  counters_.unpaired_left += static_cast<std::int64_t>(left_.size());
  counters_.unpaired_right += static_cast<std::int64_t>(right_.size());
  rounds_.clear();
  left_.clear();
  right_.clear();
}

void StereoRoundBuffer::put(hal::SourceId eye, std::int64_t round, hal::Frame frame, double now_s) {
  const bool is_left = eye == hal::SourceId::Left;
  if (is_left) {
    counters_.dropped_left += gaps_left_.observe(frame.index);
  } else {
    counters_.dropped_right += gaps_right_.observe(frame.index);
  }
  WaitingFrame w{std::move(frame), round, now_s, now_s};
  auto it = rounds_.find(round);
  if (it != rounds_.end()) {
    w.trigger_time_s = it->second.trigger_time_s;
    (is_left ? it->second.left : it->second.right) = true;
    if (it->second.left && it->second.right) {
      // Rounds before a complete one can no longer complete: both eyes work through rounds in order.
      for (auto old = rounds_.begin(); old != it;) {
        old = rounds_.erase(old);
        ++counters_.incomplete_rounds;
      }
      rounds_.erase(it);
    }
  }
  (is_left ? left_ : right_).push_back(std::move(w));
  match(now_s);
}

void StereoRoundBuffer::match(double now_s) {
  // Both queues are in time order, so greedy matching of the fronts is optimal: a front
  // frame more than max_pair_skew_s older than the other eye's front can never find a partner.
  while (!left_.empty() && !right_.empty()) {
    WaitingFrame& l = left_.front();
    WaitingFrame& r = right_.front();
    const double skew_s = r.frame.time_s - l.frame.time_s;
    if (skew_s > options_.max_pair_skew_s) {
      left_.pop_front();
      ++counters_.unpaired_left;
      continue;
    }
    if (-skew_s > options_.max_pair_skew_s) {
      right_.pop_front();
      ++counters_.unpaired_right;
      continue;
    }
    QueuedPair q;
    const bool right_later = r.round >= l.round;
    q.pair.index = right_later ? r.round : l.round;  // the round that completed the pair
    const double trigger_s = right_later ? r.trigger_time_s : l.trigger_time_s;
    q.pair.left = std::move(l.frame);
    q.pair.right = std::move(r.frame);
    q.completed_s = now_s;
    left_.pop_front();
    right_.pop_front();
    counters_.skew_last_s = skew_s;
    counters_.skew_max_abs_s = std::isnan(counters_.skew_max_abs_s) ? std::abs(skew_s)
                                                                      : std::max(counters_.skew_max_abs_s, std::abs(skew_s));
    if (options_.round_period_s > 0.0 && now_s - trigger_s > options_.round_period_s) ++counters_.late_rounds;
    queued_.push_back(std::move(q));
  }
}

std::vector<hal::StereoPair> StereoRoundBuffer::take_ready(const ForceHistory& force, bool force_live, double now_s,
                                                          bool flush) {
  std::vector<hal::StereoPair> ready;
  while (!queued_.empty()) {
    QueuedPair& q = queued_.front();
    const double t_s = q.pair.time_s();
    const bool decided = flush || !force_live || force.covers(t_s) ||
                         now_s - q.completed_s >= options_.force_pairing_wait_s;
    if (!decided) break;  // keep order: later pairs wait behind this one
    q.pair.force = force.nearest(t_s, options_.max_force_distance_s);
    if (!q.pair.force) ++counters_.pairs_without_force;
    ++counters_.pairs;
    ready.push_back(std::move(q.pair));
    queued_.pop_front();
  }
  return ready;
}

}  // namespace palpation::acquisition
