#pragma once
// Deterministic fake devices for the capture-session tests: each grab / read pops the next
// scripted step, so a test decides frame indices, times, gaps and failures exactly.

#include <hal/devices.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace palpation::acquisition::testing {

struct FakeGrab {
  FakeGrab() = default;
  FakeGrab(std::int64_t i, double t, std::string err = {}, bool unplug_device = false, bool throws = false)
      : index(i), time_s(t), error(std::move(err)), unplug(unplug_device), throw_exception(throws) {}
  std::int64_t index = 0;
  double time_s = 0.0;
  std::string error;      // non-empty: grab fails with this message
  bool unplug = false;    // with error: the device closes (stays closed)
  bool throw_exception = false;
};

// Shared between the test and the device (the session owns the device).
struct FakeCameraScript {
  std::mutex m;
  std::condition_variable cv;
  std::deque<FakeGrab> grabs;
  bool fail_open = false;
  // Exhausted script: true -> grab blocks until the timeout (a camera that stopped sending),
  // false -> keeps producing consecutive frames (index + 1, time + 1/30 s).
  bool block_when_empty = false;
  std::atomic<int> opens{0};
  std::atomic<int> closes{0};
  std::atomic<int> grabs_done{0};

  void push(FakeGrab g) {
    std::lock_guard<std::mutex> lock(m);
    grabs.push_back(std::move(g));
    cv.notify_all();
  }
};

class FakeCamera final : public hal::CameraDevice {
 public:
  FakeCamera(std::shared_ptr<FakeCameraScript> script, std::string name) : script_(std::move(script)), name_(std::move(name)) {}
  Status open() override {
    script_->opens++;
    if (script_->fail_open) return Status::failure("no such device");
    open_ = true;
    return Status::success();
  }
  Result<hal::Frame> grab(double timeout_s) override {
    if (!open_) return Result<hal::Frame>::failure("device is closed");
    FakeGrab g;
    {
      std::unique_lock<std::mutex> lock(script_->m);
      if (script_->grabs.empty()) {
        if (script_->block_when_empty) {
          const bool got = script_->cv.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                                [&] { return !script_->grabs.empty(); });
          if (!got) return Result<hal::Frame>::failure("timeout after " + std::to_string(timeout_s) + " s");
          g = script_->grabs.front();
          script_->grabs.pop_front();
        } else {
          g.index = next_index_;
          g.time_s = next_time_s_;
        }
      } else {
        g = script_->grabs.front();
        script_->grabs.pop_front();
      }
    }
    script_->grabs_done++;
    if (g.throw_exception) throw std::runtime_error("fake driver exploded");
    if (!g.error.empty()) {
      if (g.unplug) open_ = false;
      return Result<hal::Frame>::failure(g.error);
    }
    next_index_ = g.index + 1;
    next_time_s_ = g.time_s + 1.0 / 30.0;
    hal::Frame f;
    f.image = cv::Mat(6, 8, CV_8UC3, cv::Scalar::all(static_cast<double>(g.index % 256)));
    f.index = g.index;
    f.time_s = g.time_s;
    return f;
  }
  void close() override {
    if (open_) script_->closes++;
    open_ = false;
  }
  bool is_open() const override { return open_; }
  hal::CameraInfo info() const override { return {name_, 8, 6, 30.0}; }

 private:
  std::shared_ptr<FakeCameraScript> script_;
  std::string name_;
  bool open_ = false;
  std::int64_t next_index_ = 0;
  double next_time_s_ = 0.0;
};

struct FakeRead {
  FakeRead() = default;
  FakeRead(std::vector<hal::ForceSample> s) : samples(std::move(s)) {}  // NOLINT: batches read naturally
  FakeRead(std::string err, bool unplug_device) : error(std::move(err)), unplug(unplug_device) {}
  std::vector<hal::ForceSample> samples;
  std::string error;
  bool unplug = false;
};

struct FakeForceScript {
  std::mutex m;
  std::deque<FakeRead> reads;
  std::atomic<int> opens{0};
  std::atomic<int> closes{0};
  std::atomic<int> reads_done{0};
  void push(FakeRead r) {
    std::lock_guard<std::mutex> lock(m);
    reads.push_back(std::move(r));
  }
};

inline hal::ForceSample force_sample(std::uint64_t serial, double time_s, double f_n) {
  hal::ForceSample s;
  s.serial = serial;
  s.time_s = time_s;
  s.fx_n = f_n;
  s.fy_n = 0.0;
  s.f_n = f_n;
  s.force_valid = true;
  return s;
}

// Samples serial first..first+count-1 at rate_hz from t0_s, force = serial / 1000 N.
inline std::vector<hal::ForceSample> force_batch(std::uint64_t first, int count, double t0_s, double rate_hz = 1000.0) {
  std::vector<hal::ForceSample> v;
  for (int i = 0; i < count; ++i)
    v.push_back(force_sample(first + static_cast<std::uint64_t>(i), t0_s + i / rate_hz, (first + i) / 1000.0));
  return v;
}

class FakeForceSensor final : public hal::ForceSensor {
 public:
  explicit FakeForceSensor(std::shared_ptr<FakeForceScript> script) : script_(std::move(script)) {}
  Status open() override {
    script_->opens++;
    open_ = true;
    return Status::success();
  }
  Result<std::vector<hal::ForceSample>> read(double) override {
    if (!open_) return Result<std::vector<hal::ForceSample>>::failure("device is closed");
    FakeRead r;
    script_->reads_done++;
    {
      std::lock_guard<std::mutex> lock(script_->m);
      if (script_->reads.empty()) return std::vector<hal::ForceSample>{};
      r = script_->reads.front();
      script_->reads.pop_front();
    }
    if (!r.error.empty()) {
      if (r.unplug) open_ = false;
      return Result<std::vector<hal::ForceSample>>::failure(r.error);
    }
    return r.samples;
  }
  void close() override {
    if (open_) script_->closes++;
    open_ = false;
  }
  bool is_open() const override { return open_; }
  hal::ForceSensorInfo info() const override { return {"fake-fbg", 1000.0}; }

 private:
  std::shared_ptr<FakeForceScript> script_;
  bool open_ = false;
};

}  // namespace palpation::acquisition::testing
