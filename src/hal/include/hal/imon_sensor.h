#pragma once
// ForceSensor for an Ibsen I-MON 256/512 USB spectrometer reading the needle driver's four FBGs
// (`usb:VID:PID`, or `imon-emulator:` for the byte-level emulator). docs/force.md "I-MON".
//
// open(): opens the port (FtdiSerialPort over libusb, or the emulator), asks *IDN?, the pixel
// count, the serial number, the wavelength range and the polynomial coefficients, checks them,
// and starts the worker thread, which owns the port from then on (no exception leaves it):
// *MEASure:RAW -> ACK, BELL when done, *READ:RAW? -> the spectrum -> the four peaks (subpixel
// fit) -> wavelengths -> force (FbgCalibration, as for sm130). Each spectrum gets the next serial
// (a refused spectrum leaves a gap in the serials, so the capture session counts it). read()
// never blocks longer than its timeout.
//
// An unplug (LIBUSB_ERROR_NO_DEVICE) is reported once ("... device unplugged; waiting for it to
// return"); the worker re-enumerates with backoff and resumes, with the same serial number when
// the device reported one. A permission error names the udev rule in docs/force.md.

#include <core/clock.h>
#include <hal/devices.h>
#include <hal/force_model.h>
#include <hal/imon_peaks.h>
#include <hal/imon_protocol.h>
#include <hal/usb_serial_transport.h>

#include <memory>
#include <string>

namespace palpation::hal {

struct ImonOptions {
  std::string name = "usb";           // for messages and info() ("usb:0403:6001", "imon-emulator:")
  int exposure_us = 200;
  double reply_timeout_s = 0.1;       // an answer not complete by then: dropped (counted), asked again
  double bell_timeout_s = 0.2;        // beyond the exposure: the BELL must have come
  double dead_link_s = 1.0;           // no spectrum for this long (device present): reopen
  double backoff_initial_s = 0.05;    // reopen delays: initial, doubling, capped
  double backoff_max_s = 1.0;
  double nominal_rate_hz = 1000.0;    // for info()
  std::size_t queue_capacity = 120'000;
  imon::PeakFitOptions peaks;
  FbgCalibration calibration;
  bool calibrated = false;            // false: wavelengths only, force_valid = false
  double max_force_n = 20.0;          // |f| above: out_of_range
  double safety_max_n = 12.0;         // |f| above: counted in over_safety_max
};

struct ImonStats {
  std::uint64_t spectra = 0;          // whole spectra received
  std::uint64_t samples = 0;          // samples queued (spectra whose four peaks were found)
  std::uint64_t naks = 0;
  std::uint64_t garbage = 0;          // garbage runs skipped in the byte stream
  std::uint64_t garbage_bytes = 0;
  std::uint64_t oversized = 0;
  std::uint64_t truncated = 0;        // answers that never completed
  std::uint64_t timeouts = 0;         // no answer at all in time
  std::uint64_t peak_refused = 0;     // spectra without four good peaks (lost grating, failed fit)
  std::uint64_t saturated = 0;
  std::uint64_t unplugs = 0;          // reported once each
  std::uint64_t reopens = 0;          // successful opens after the first
  std::uint64_t permission_errors = 0;
  std::uint64_t queue_overflow = 0;
  std::uint64_t out_of_range = 0;
  std::uint64_t over_safety_max = 0;
  bool connected = false;
  std::string last_problem;
};

struct ImonIdentity {
  std::string idn;
  std::string serial;
  int pixels = 0;
  std::array<double, 2> range_nm{};
  imon::WavelengthPolynomial polynomial;
};

class ImonForceSensor final : public ForceSensor {
 public:
  ImonForceSensor(ImonOptions options, std::shared_ptr<const Clock> clock, std::unique_ptr<SerialPort> port);
  ~ImonForceSensor() override;

  Status open() override;
  Result<std::vector<ForceSample>> read(double timeout_s) override;
  void close() override;
  bool is_open() const override;
  ForceSensorInfo info() const override;
  // Tool in air: the mean of the next `samples` samples' wavelengths become the rest wavelengths.
  Status tare(int samples) override;
  bool supports_tare() const override { return true; }

  bool tare_pending() const;
  FbgCalibration calibration() const;
  ImonStats stats() const;
  ImonIdentity identity() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::hal
