#include <hal/sim/sim_devices.h>

#include <locale>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <thread>

namespace palpation::hal::sim {

namespace {

// Waiting is measured on the steady clock (a ManualClock may never move); the device's own
// clock decides what is available. Small sleeps keep a ManualClock test responsive.
using Steady = std::chrono::steady_clock;
constexpr double kSlackS = 1e-6;

Steady::time_point deadline_after(double timeout_s) {
  const double t = std::clamp(timeout_s, 0.0, 1e6);
  return Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(t));
}

void nap(double max_s) {
  const double s = std::clamp(max_s, 0.0002, 0.002);
  std::this_thread::sleep_for(std::chrono::duration<double>(s));
}

std::string seconds_text(double s) {
  std::ostringstream os;
  os.imbue(std::locale::classic());
  os << s;
  return os.str();
}

}  // namespace

SimCamera::SimCamera(std::shared_ptr<const SimRig> rig, SourceId eye, std::shared_ptr<const Clock> clock)
    : rig_(std::move(rig)), eye_(eye), clock_(std::move(clock)) {}

Status SimCamera::open() {
  if (!rig_) return Status::failure("sim camera: no simulated rig");
  if (!clock_) return Status::failure("sim camera: no clock");
  if (eye_ != SourceId::Left && eye_ != SourceId::Right) return Status::failure("sim camera: eye must be left or right");
  open_ = true;
  last_index_ = -1;
  return Status::success();
}

Result<Frame> SimCamera::grab(double timeout_s) {
  const std::string name = info().name;
  if (!open_) return Result<Frame>::failure(name + ": not open");
  const double fps = rig_->options().fps;
  const auto deadline = deadline_after(timeout_s);
  for (;;) {
    const double now = clock_->now_s();
    // Newest frame whose time index / fps is <= now (1 us of slack absorbs the rounding of
    // k / fps in clocks that count nanoseconds).
    const auto newest = static_cast<std::int64_t>(std::floor((now + kSlackS) * fps));
    if (newest > last_index_ && newest >= 0) {
      Frame f;
      f.index = newest;
      f.time_s = static_cast<double>(newest) / fps;
      f.source = eye_;
      // The run loops: device frame k shows scene frame k mod frame_count.
      rig_->render_eye(newest % rig_->frame_count(), eye_, f.image);
      last_index_ = newest;
      return f;
    }
    const auto left = std::chrono::duration<double>(deadline - Steady::now()).count();
    if (left <= 0) return Result<Frame>::failure(name + ": timeout after " + seconds_text(timeout_s) + " s waiting for a frame");
    nap(left);
  }
}

void SimCamera::close() { open_ = false; }
bool SimCamera::is_open() const { return open_; }

CameraInfo SimCamera::info() const {
  CameraInfo i;
  i.name = std::string("sim:") + to_string(eye_);
  if (rig_) {
    i.width = rig_->model().width;
    i.height = rig_->model().height;
    i.fps = rig_->options().fps;
  }
  return i;
}

SimForceSensor::SimForceSensor(std::shared_ptr<const SimRig> rig, std::shared_ptr<const Clock> clock)
    : rig_(std::move(rig)), clock_(std::move(clock)) {}

Status SimForceSensor::open() {
  if (!rig_) return Status::failure("sim force sensor: no simulated rig");
  if (!clock_) return Status::failure("sim force sensor: no clock");
  open_ = true;
  next_serial_ = 0;
  last_time_s_ = 0.0;
  return Status::success();
}

Result<std::vector<ForceSample>> SimForceSensor::read(double timeout_s) {
  using R = Result<std::vector<ForceSample>>;
  if (!open_) return R::failure("sim: force sensor not open");
  const double rate = rig_->options().force_rate_hz;
  // Samples per loop of the run, so force stays in step with the looping cameras.
  const auto loop = static_cast<std::uint64_t>(std::max<long long>(1, std::llround(rig_->duration_s() * rate)));
  const auto deadline = deadline_after(timeout_s);
  for (;;) {
    const double now = clock_->now_s();
    const double newest_d = std::floor((now + kSlackS) * rate);
    if (newest_d >= 0 && static_cast<std::uint64_t>(newest_d) + 1 > next_serial_) {
      const auto newest = static_cast<std::uint64_t>(newest_d);
      std::vector<ForceSample> out;
      out.reserve(static_cast<std::size_t>(newest + 1 - next_serial_));
      for (std::uint64_t k = next_serial_; k <= newest; ++k) {
        ForceSample s = rig_->force_sample(k % loop);
        s.serial = k;
        s.time_s = static_cast<double>(k) / rate;
        if (tare_.add(s.wavelength_nm, tared_cal_)) tared_ = true;
        if (tared_) apply_force_model(tared_cal_, s);
        out.push_back(s);
      }
      next_serial_ = newest + 1;
      last_time_s_ = out.back().time_s;
      return out;
    }
    const auto left = std::chrono::duration<double>(deadline - Steady::now()).count();
    if (left <= 0) return R::failure("sim: timeout after " + seconds_text(timeout_s) + " s waiting for force samples");
    nap(left);
  }
}

void SimForceSensor::close() { open_ = false; }

Status SimForceSensor::tare(int samples) {
  if (!tared_) tared_cal_ = rig_->fbg_calibration();  // the rig's matrix; the tare sets the rest wavelengths
  tare_.start(samples);
  return Status::success();
}
bool SimForceSensor::is_open() const { return open_; }

ForceSensorInfo SimForceSensor::info() const {
  ForceSensorInfo i;
  i.name = "sim";
  i.rate_hz = rig_ ? rig_->options().force_rate_hz : 0.0;
  return i;
}

}  // namespace palpation::hal::sim
