#pragma once
// The simulated rig behind the same device interfaces as the real grabbers and
// interrogator. Time comes from a Clock: with a MonotonicClock the devices pace themselves
// in real time (a new frame every 1/fps s, force samples at the interrogator rate); with a
// ManualClock the tests decide when time passes.

#include <core/clock.h>
#include <hal/devices.h>
#include <hal/sim/sim_rig.h>

#include <memory>

namespace palpation::hal::sim {

// grab() returns the newest frame whose time (index / fps) is <= clock.now_s(); if that
// frame was already delivered it waits (up to the timeout) for the next one. Skipped
// indices are frames the consumer was too slow for (dropped frames).
// The rig's run is looped: frame index k shows scene time (k mod frame_count) / fps.
class SimCamera final : public CameraDevice {
 public:
  SimCamera(std::shared_ptr<const SimRig> rig, SourceId eye, std::shared_ptr<const Clock> clock);
  Status open() override;
  Result<Frame> grab(double timeout_s) override;
  void close() override;
  bool is_open() const override;
  CameraInfo info() const override;

 private:
  std::shared_ptr<const SimRig> rig_;
  SourceId eye_;
  std::shared_ptr<const Clock> clock_;
  bool open_ = false;
  std::int64_t last_index_ = -1;  // newest index delivered (each camera renders only its own eye)
};

// read() returns every sample with time in (last read, clock.now_s()].
class SimForceSensor final : public ForceSensor {
 public:
  SimForceSensor(std::shared_ptr<const SimRig> rig, std::shared_ptr<const Clock> clock);
  Status open() override;
  Result<std::vector<ForceSample>> read(double timeout_s) override;
  void close() override;
  bool is_open() const override;
  ForceSensorInfo info() const override;
  // As an interrogator's: the mean wavelengths of the next `samples` samples become the rest
  // wavelengths of the rig's calibration (the current reading is subtracted from then on; the
  // rig's ground truth is untouched). Called by the reading thread.
  bool supports_tare() const override { return true; }
  Status tare(int samples) override;

 private:
  std::shared_ptr<const SimRig> rig_;
  std::shared_ptr<const Clock> clock_;
  bool open_ = false;
  WavelengthTare tare_;
  bool tared_ = false;
  FbgCalibration tared_cal_;
  double last_time_s_ = 0.0;       // time of the newest sample delivered
  std::uint64_t next_serial_ = 0;  // first serial not yet delivered
};

}  // namespace palpation::hal::sim
