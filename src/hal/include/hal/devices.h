#pragma once
// Blocking, thread-agnostic device interfaces. acquisition owns the threads; a device is
// used by one thread at a time. Every failure is a Result with a one-line message.

#include <core/result.h>
#include <hal/types.h>

#include <memory>
#include <string>
#include <vector>

namespace palpation::hal {

struct CameraInfo {
  std::string name;       // "sim:left", "/dev/video0", "replay:DIR/left.mkv"
  int width = 0;
  int height = 0;
  double fps = 0.0;       // nominal frame rate
};

class CameraDevice {
 public:
  virtual ~CameraDevice() = default;
  virtual Status open() = 0;
  // Blocks until the next frame or `timeout_s` (then an error mentioning "timeout"). An unplug is
  // reported: closed for good (is_open false), or open and failing unchanged until back (V4L2).
  virtual Result<Frame> grab(double timeout_s) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  virtual CameraInfo info() const = 0;
};

struct ForceSensorInfo {
  std::string name;       // "sim", "sm130://10.0.0.5:1852", "usb:1234:5678", "replay:DIR"
  double rate_hz = 0.0;   // nominal sample rate of the interrogator
};

class ForceSensor {
 public:
  virtual ~ForceSensor() = default;
  virtual Status open() = 0;
  // Returns every sample that arrived since the previous call (possibly many: the
  // interrogator streams faster than the 30 ms capture round), blocking up to `timeout_s`
  // for at least one. Samples are in serial order; none is dropped.
  virtual Result<std::vector<ForceSample>> read(double timeout_s) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  virtual ForceSensorInfo info() const = 0;
  // Tare (tool in air): from the next `samples` samples on, the reading is zero there. Returns at
  // once (the device averages on its own). Called by the thread that reads the device.
  virtual bool supports_tare() const { return false; }
  virtual Status tare(int samples) {
    (void)samples;
    return Status::failure(info().name + ": this force sensor cannot tare");
  }
};

}  // namespace palpation::hal
