#pragma once
// A device's fixed latency (issue 14 item 5, docs/acquisition.md "Temporal calibration"): the
// time from the event to the timestamp the device gives it (a grabber's buffer timestamp comes
// after the exposure; an interrogator's clock runs behind or ahead of the host's). The wrapper
// moves every timestamp back by the configured latency, so frames and force samples are
// paired and recorded on one time base. `palpation time-calibrate` measures the camera-to-force
// offset that goes here.

#include <hal/devices.h>

#include <memory>

namespace palpation::acquisition {

// The camera's frame times (and the force sensor's sample times) minus latency_s; everything
// else passes through. latency_s == 0 returns the device itself.
std::unique_ptr<hal::CameraDevice> with_latency(std::unique_ptr<hal::CameraDevice> camera, double latency_s);
std::unique_ptr<hal::ForceSensor> with_latency(std::unique_ptr<hal::ForceSensor> sensor, double latency_s);

}  // namespace palpation::acquisition
