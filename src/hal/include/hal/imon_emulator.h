#pragma once
// A byte-level I-MON 256/512 USB emulator behind the UsbBackend seam: it enumerates as an FTDI
// device, takes the FTDI control requests, receives commands through bulk out and answers
// through asynchronous bulk-in transfers whose packets start with the two FTDI status bytes,
// exactly as the real bridge would (docs/force.md "I-MON emulator"). So FtdiSerialPort, the
// protocol decoder, the peak fit and ImonForceSensor all run for real on its bytes.
//
// The spectra carry four Gaussian FBG peaks at known wavelengths: trajectory(k) for the k-th
// spectrum delivered (default: four peaks moving by +/- 150 pm at 0.5-1.1 Hz around 1530, 1540,
// 1550, 1560 nm). Misbehaviour on command: NAKs, garbage before replies, truncated spectra,
// unplug / replug (now or at a scheduled time), permission denied.

#include <hal/imon_peaks.h>
#include <hal/imon_protocol.h>
#include <hal/usb_serial_transport.h>

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace palpation::hal {

struct ImonEmulatorOptions {
  int pixels = 512;
  double rate_hz = 1000.0;        // measurements per second at most (the exposure may make it slower)
  std::uint16_t vid = 0x0403;     // an FTDI FT232R's ids (what an FTDI bridge enumerates as unless reprogrammed)
  std::uint16_t pid = 0x6001;
  int bus = 1;
  int address = 7;
  std::string serial = "IMON-EMU-0001";
  std::size_t max_packet = 64;    // full-speed bulk endpoint
  double amplitude_pm = 150.0;    // default trajectory: how far the peaks move
  std::function<std::array<double, 4>(std::uint64_t k)> trajectory;  // empty: the default one
  imon::SyntheticSpectrumOptions spectrum{1200.0, 30000.0, 0.5, 40.0};
  std::uint64_t seed = 1;
  double unplug_at_s = -1.0;      // seconds after create(); negative: never
  double replug_at_s = -1.0;
  bool permission_denied = false;
};

// One FTDI control request as the emulator received it.
struct EmulatedControlRequest {
  std::uint8_t request = 0;
  std::uint16_t value = 0;
  std::uint16_t index = 0;
};

class ImonEmulator final : public UsbBackend {
 public:
  static std::shared_ptr<ImonEmulator> create(ImonEmulatorOptions options = {});
  ~ImonEmulator() override;

  UsbResult<std::vector<UsbDeviceEntry>> enumerate(std::uint16_t vid, std::uint16_t pid) override;
  UsbResult<std::unique_ptr<UsbHandle>> open(const UsbDeviceEntry& device) override;

  // Misbehaviour (thread-safe, from any thread).
  void nak_next(int commands);          // the next n MEASure / READ commands answered NAK
  void garbage_next(int replies);       // the next n replies preceded by line noise (letters)
  void truncate_next(int spectra);      // the next n spectrum replies cut to half (never completed)
  void unplug();
  void replug();
  void set_permission_denied(bool denied);
  // Held: measurements never finish (no BELL), so the host gets nothing new; lets a test or a
  // benchmark drain the host and compare counts without a race.
  void hold(bool held);

  // What it did.
  std::uint64_t spectra_delivered() const;  // whole spectrum replies handed to the host
  std::array<double, 4> true_wavelengths_nm(std::uint64_t k) const;  // of the k-th delivered spectrum
  std::vector<EmulatedControlRequest> control_requests() const;
  bool plugged() const;
  const imon::WavelengthPolynomial& polynomial() const;
  const ImonEmulatorOptions& options() const;

  struct State;

 private:
  explicit ImonEmulator(std::shared_ptr<State> s) : s_(std::move(s)) {}
  std::shared_ptr<State> s_;
};

// "imon-emulator:pixels=256,rate=500,unplug=1.5,replug=2.5,amplitude_pm=0" -> options; errors
// name the bad option.
Result<ImonEmulatorOptions> parse_imon_emulator_options(const std::string& text);

}  // namespace palpation::hal
