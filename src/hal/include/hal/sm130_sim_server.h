#pragma once
// A simulated sm130 interrogator on 127.0.0.1 (tests, benchmarks, `palpation-sm130-sim`): it
// acquires a sample every 1 / rate_hz s into a buffer of buffer_capacity samples (older ones are
// lost when nobody drains it, as on the instrument), answers #GET_DATA with the oldest buffered
// sample (or, when the buffer is empty, the newest one again: a repeat the client drops by
// serial), #GET_UNBUFFERED_DATA with the newest, #IDN? and #GET_SN with text. One client at a
// time; a new connection replaces the old. It misbehaves on command: stall, drop the connection,
// send truncated or garbage frames, a wrong channel count, absurd wavelengths.

#include <core/result.h>
#include <hal/sim/sim_rig.h>
#include <hal/sm130_protocol.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace palpation::hal {

// The four FBG wavelengths of acquisition `serial`.
using FbgSampleSource = std::function<std::array<double, 4>(std::uint64_t serial)>;
// From the simulated rig (its run looped at its force rate).
FbgSampleSource fbg_source_from_rig(std::shared_ptr<const sim::SimRig> rig);
// From a recorded force.csv (wl1_nm..wl4_nm of each row, looped); rows without four peaks skipped.
Result<FbgSampleSource> fbg_source_from_force_csv(const std::string& path);

struct Sm130SimServerOptions {
  std::string bind_address = "127.0.0.1";
  int port = 0;                       // 0: an ephemeral port (see port())
  double rate_hz = 1000.0;
  std::size_t buffer_capacity = 30'000;  // samples (30 s at 1 kHz)
  std::uint32_t granularity = 1'000'000; // counts per nm
  double start_wavelength_nm = 1510.0;
  double end_wavelength_nm = 1590.0;
  double device_clock_start_s = 5000.0;  // the instrument's own clock at its first sample
  std::uint32_t first_serial = 0;
  std::array<std::uint16_t, 4> peaks_per_channel{1, 1, 1, 1};
  std::string identity = "Micron Optics sm130 (palpation simulated interrogator)";
};

class Sm130SimServer {
 public:
  using Steady = std::chrono::steady_clock;
  static Result<std::unique_ptr<Sm130SimServer>> start(const Sm130SimServerOptions& options, FbgSampleSource source);
  ~Sm130SimServer();
  Sm130SimServer(const Sm130SimServer&) = delete;
  Sm130SimServer& operator=(const Sm130SimServer&) = delete;

  int port() const;
  void stop();

  // Misbehaviour (thread-safe, takes effect on the next replies).
  void stall(double seconds);          // neither read nor answer for this long (the link looks dead)
  void drop_connection();              // close the client's connection now (samples keep buffering)
  void send_truncated(int replies);    // the next replies cut to 60 bytes (their samples are lost)
  void send_garbage(int replies);      // junk bytes before each of the next replies (no sample lost)
  void send_wrong_channels(int replies);  // the next replies with peaks per channel 2,1,1,0 (lost)
  void send_bad_wavelength(int replies);  // the next replies with an absurd peak (lost)

  // When sample `serial` was acquired (became available to #GET_DATA), on the steady clock.
  Steady::time_point acquisition_time(std::uint64_t serial) const;
  std::uint64_t samples_acquired() const;  // serials 0 .. n-1 exist now
  std::uint64_t replies_sent() const;
  std::uint64_t connections() const;
  std::uint64_t samples_overwritten() const;  // lost because the buffer was full

 private:
  Sm130SimServer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::hal
