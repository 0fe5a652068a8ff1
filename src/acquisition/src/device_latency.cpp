#include <acquisition/device_latency.h>

#include <utility>

namespace palpation::acquisition {
namespace {

class LatencyCorrectedCamera final : public hal::CameraDevice {
 public:
  LatencyCorrectedCamera(std::unique_ptr<hal::CameraDevice> camera, double latency_s)
      : camera_(std::move(camera)), latency_s_(latency_s) {}
  Status open() override { return camera_->open(); }
  Result<hal::Frame> grab(double timeout_s) override {
    auto frame = camera_->grab(timeout_s);
    if (frame) frame->time_s -= latency_s_;
    return frame;
  }
  void close() override { camera_->close(); }
  bool is_open() const override { return camera_->is_open(); }
  hal::CameraInfo info() const override { return camera_->info(); }

 private:
  std::unique_ptr<hal::CameraDevice> camera_;
  double latency_s_;
};

class LatencyCorrectedForceSensor final : public hal::ForceSensor {
 public:
  LatencyCorrectedForceSensor(std::unique_ptr<hal::ForceSensor> sensor, double latency_s)
      : sensor_(std::move(sensor)), latency_s_(latency_s) {}
  Status open() override { return sensor_->open(); }
  Result<std::vector<hal::ForceSample>> read(double timeout_s) override {
    auto samples = sensor_->read(timeout_s);
    if (samples)
      for (auto& s : *samples) s.time_s -= latency_s_;
    return samples;
  }
  void close() override { sensor_->close(); }
  bool is_open() const override { return sensor_->is_open(); }
  hal::ForceSensorInfo info() const override { return sensor_->info(); }
  bool supports_tare() const override { return sensor_->supports_tare(); }
  Status tare(int samples) override { return sensor_->tare(samples); }

 private:
  std::unique_ptr<hal::ForceSensor> sensor_;
  double latency_s_;
};

}  // namespace

std::unique_ptr<hal::CameraDevice> with_latency(std::unique_ptr<hal::CameraDevice> camera, double latency_s) {
  if (!camera || latency_s == 0.0) return camera;
  return std::make_unique<LatencyCorrectedCamera>(std::move(camera), latency_s);
}

std::unique_ptr<hal::ForceSensor> with_latency(std::unique_ptr<hal::ForceSensor> sensor, double latency_s) {
  if (!sensor || latency_s == 0.0) return sensor;
  return std::make_unique<LatencyCorrectedForceSensor>(std::move(sensor), latency_s);
}

}  // namespace palpation::acquisition
