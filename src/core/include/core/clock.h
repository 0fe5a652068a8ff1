#pragma once
// Clock: every component that needs the time takes one, so the simulated rig and the
// tests run on deterministic time while the real devices use the monotonic clock.

#include <atomic>
#include <chrono>
#include <cstdint>

namespace palpation {

class Clock {
 public:
  virtual ~Clock() = default;
  // Seconds on a monotonic time base (never jumps back); origin is clock-specific.
  virtual double now_s() const = 0;
};

// std::chrono::steady_clock, seconds since this object was constructed.
class MonotonicClock final : public Clock {
 public:
  MonotonicClock() : origin_(std::chrono::steady_clock::now()) {}
  double now_s() const override {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - origin_).count();
  }

 private:
  std::chrono::steady_clock::time_point origin_;
};

// A clock that moves only when told to; thread-safe to read while one thread advances it.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(double start_s = 0.0) : now_ns_(to_ns(start_s)) {}
  double now_s() const override { return static_cast<double>(now_ns_.load()) * 1e-9; }
  void set_s(double t_s) { now_ns_.store(to_ns(t_s)); }
  void advance_s(double dt_s) { now_ns_.fetch_add(to_ns(dt_s)); }

 private:
  static std::int64_t to_ns(double t_s) { return static_cast<std::int64_t>(t_s * 1e9 + (t_s >= 0 ? 0.5 : -0.5)); }
  std::atomic<std::int64_t> now_ns_;
};

}  // namespace palpation
