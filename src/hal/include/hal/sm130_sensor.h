#pragma once
// ForceSensor for a Micron Optics sm130 interrogator over TCP (`sm130://HOST[:PORT]`, port 1852).
//
// A worker thread owns the connection: it asks for the buffered samples (#GET_DATA) one after the
// other as fast as they come, and when the interrogator has nothing new (it answers with a sample
// already seen) it waits poll_interval_s before asking again. Each sample is kept once: repeats
// (serial already delivered) are dropped, gaps (serials skipped) counted. No valid reply within
// dead_link_s means a dead link: the connection is closed and reopened with backoff. read() never
// blocks longer than its timeout; while the link is down it fails with a one-line reason and the
// sensor stays open (the worker keeps reconnecting). No exception leaves the worker.
//
// At open() the instrument's backlog (samples buffered before we connected) is skipped until the
// first repeat shows we are level with it (at most 5 s): those are not the session's samples, and
// their timestamps could not be mapped. Backlog after a reconnect is delivered.
//
// Wavelengths become force through hal's force model (FbgCalibration); without a calibration
// the samples carry the wavelengths and force_valid = false. tare() re-zeroes the rest
// wavelengths with the tool in air.

#include <core/clock.h>
#include <hal/byte_transport.h>
#include <hal/devices.h>
#include <hal/force_model.h>
#include <hal/sm130_protocol.h>

#include <functional>
#include <memory>
#include <string>

namespace palpation::hal {

struct Sm130Options {
  std::string host = "127.0.0.1";
  int port = sm130::kDefaultPort;
  double connect_timeout_s = 1.0;
  double reply_timeout_s = 0.1;       // a reply not complete by then: dropped (counted truncated), asked again
  double dead_link_s = 0.5;           // no valid reply for this long: reconnect
  double backoff_initial_s = 0.05;    // reconnect delays: initial, doubling, capped
  double backoff_max_s = 2.0;
  double poll_interval_s = 0.0002;    // pause after a reply with nothing new
  double nominal_rate_hz = 1000.0;    // for info() (the sm130 samples at up to 1 kHz)
  std::size_t queue_capacity = 120'000;  // samples waiting for read(): 2 min at 1 kHz; beyond: oldest dropped, counted
  sm130::DecodeOptions decode;
  // Force model; `calibrated` false: force_valid = false on every sample (wavelengths only).
  FbgCalibration calibration;
  bool calibrated = false;
  // |f| above this: the sample's out_of_range flag (beyond the calibrated range of the tool).
  double max_force_n = 20.0;
  // |f| above this: counted in over_safety_max (the cue's red line; the workstation warns).
  double safety_max_n = 12.0;
};

struct Sm130Stats {
  std::uint64_t replies = 0;          // #GET_DATA replies decoded
  std::uint64_t samples = 0;          // new samples queued
  std::uint64_t repeats = 0;          // replies with an already seen serial (dropped)
  std::uint64_t stale_skipped = 0;    // samples buffered before open(), skipped (not this session's)
  std::uint64_t gaps = 0;             // serials skipped by the interrogator (samples lost before us)
  std::uint64_t garbage = 0;          // garbage runs in the byte stream (resynchronised)
  std::uint64_t garbage_bytes = 0;
  std::uint64_t truncated = 0;
  std::uint64_t oversized = 0;
  std::uint64_t wrong_channel_count = 0;
  std::uint64_t bad_wavelength = 0;
  std::uint64_t device_errors = 0;
  std::uint64_t queue_overflow = 0;   // samples dropped because read() was not called for too long
  std::uint64_t connects = 0;         // successful connections (1 + reconnects)
  std::uint64_t link_losses = 0;      // dead or closed links
  std::uint64_t out_of_range = 0;
  std::uint64_t over_safety_max = 0;
  bool connected = false;
  std::string last_problem;           // one line, empty when none
};

// Maps the interrogator's own timestamps onto the host clock: offset = the smallest
// (receive time - device time) seen, aged upwards by drift_ppm so that it follows a device clock
// slower than the host's. The result is never later than the receive time.
class DeviceClockMapper {
 public:
  explicit DeviceClockMapper(double drift_ppm = 200.0) : drift_(drift_ppm * 1e-6) {}
  double map(double device_s, double receive_s);
  void reset() { have_ = false; }

 private:
  double drift_;
  bool have_ = false;
  double offset_ = 0.0;
  double last_receive_s_ = 0.0;
};

class Sm130ForceSensor final : public ForceSensor {
 public:
  using TransportFactory = std::function<std::unique_ptr<ByteTransport>()>;
  Sm130ForceSensor(Sm130Options options, std::shared_ptr<const Clock> clock,
                   TransportFactory transport = make_tcp_transport);
  ~Sm130ForceSensor() override;

  // Connects once (within connect_timeout_s; asks #IDN?) and starts the worker.
  Status open() override;
  Result<std::vector<ForceSample>> read(double timeout_s) override;
  void close() override;
  bool is_open() const override;
  ForceSensorInfo info() const override;

  // Tare (tool in air): the mean of the next `samples` samples' wavelengths becomes the rest
  // wavelengths; from then on their force is zero. Thread-safe; returns at once.
  Status tare(int samples = 200) override;
  bool supports_tare() const override { return true; }
  bool tare_pending() const;
  FbgCalibration calibration() const;
  Sm130Stats stats() const;
  std::string identity() const;  // the #IDN? reply

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::hal
