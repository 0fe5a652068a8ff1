#pragma once
// A USB-serial byte stream through an FTDI bridge (the I-MON USB's), over libusb-1.0.
//
// Three layers, each a narrow seam:
//  - UsbBackend / UsbHandle: the few libusb calls we need (enumerate, open, claim, vendor
//    control requests, bulk out, asynchronous bulk in, release). make_libusb_backend() is the
//    real one; the I-MON emulator (hal/imon_emulator.h) is another, byte for byte, so the tests
//    drive everything above it without hardware.
//  - FtdiSerialPort: our FTDI driver on a UsbBackend: device selection, claim, the FTDI setup
//    requests (reset, purge, baud rate, data characteristics, flow control, latency timer), the
//    two modem-status bytes at the start of every bulk-in packet stripped, received bytes kept in
//    a bounded buffer fed by the asynchronous reads, hot-unplug reported, reopen by serial.
//  - SerialPort: what a device protocol (ImonForceSensor) sees: open / write / read_some.
// Pure functions (selection, status stripping, baud divisor) are separate so they are tested alone.
// FTDI facts and their sources: docs/force.md "FTDI USB-serial".

#include <core/result.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace palpation::hal {

// What kind of failure, so the caller can tell an unplugged device from a permission problem.
enum class UsbFault { None, NotFound, Ambiguous, NoDevice, Access, Busy, Timeout, Io, Other };
const char* to_string(UsbFault f);

struct UsbError {
  UsbFault fault = UsbFault::Other;
  std::string message;  // one line
};

template <typename T>
struct UsbResult {  // a value or a UsbError (Result<T> with the fault kind kept)
  std::optional<T> value;
  UsbError error;
  bool ok() const { return value.has_value(); }
  static UsbResult success(T v) { return UsbResult{std::move(v), {UsbFault::None, ""}}; }
  static UsbResult failure(UsbFault f, std::string m) { return UsbResult{std::nullopt, {f, std::move(m)}}; }
};

struct UsbDeviceEntry {
  std::uint16_t vid = 0;
  std::uint16_t pid = 0;
  int bus = 0;
  int address = 0;
  std::string serial;        // iSerialNumber; empty when it could not be read (e.g. no permission)
  std::string description;   // iProduct when readable
};

struct UsbSelector {
  std::uint16_t vid = 0;
  std::uint16_t pid = 0;
  std::optional<int> bus;        // with address: this one device
  std::optional<int> address;
  std::string serial;            // non-empty: only the device with this serial
};

std::string usb_id_text(std::uint16_t vid, std::uint16_t pid);  // "0403:6001"
std::string describe(const UsbSelector& s);                    // "USB device 0403:6001 (bus 1 address 5)"

// The index in `devices` that the selector picks: VID/PID must match, then bus/address and
// serial when given. Several matches without bus/address or serial: Ambiguous (the message
// lists them). None: NotFound, "no USB device VID:PID found".
UsbResult<std::size_t> select_usb_device(const std::vector<UsbDeviceEntry>& devices, const UsbSelector& selector);

// FTDI bulk-in: every packet of max_packet bytes (the endpoint's wMaxPacketSize: 64 full speed,
// 512 high speed) starts with two status bytes (modem status, line status). `data` is one
// transfer (several packets, the last may be short); the payload bytes are appended to `out`.
struct FtdiStatusSummary {
  std::size_t packets = 0;
  std::uint8_t modem_status = 0;  // of the last packet
  std::uint8_t line_status = 0;   // OR of every packet's line status
  bool line_error() const { return (line_status & 0x8e) != 0; }  // overrun, parity, framing, FIFO error
};
FtdiStatusSummary strip_ftdi_status(const std::uint8_t* data, std::size_t n, std::size_t max_packet,
                                    std::vector<std::uint8_t>& out);

// FTDI control requests (vendor, host to device: bmRequestType 0x40).
namespace ftdi {
inline constexpr std::uint8_t kRequestTypeOut = 0x40;
inline constexpr std::uint8_t kReset = 0x00;          // wValue 0 reset, 1 purge RX, 2 purge TX
inline constexpr std::uint8_t kSetModemCtrl = 0x01;
inline constexpr std::uint8_t kSetFlowCtrl = 0x02;    // wIndex high byte: 0 none, 1 RTS/CTS, 2 DTR/DSR, 4 XON/XOFF
inline constexpr std::uint8_t kSetBaudRate = 0x03;
inline constexpr std::uint8_t kSetData = 0x04;        // wValue: data bits | parity << 8 | stop bits << 11
inline constexpr std::uint8_t kSetLatencyTimer = 0x09;  // wValue 1-255 ms
inline constexpr std::uint16_t kResetSio = 0, kPurgeRx = 1, kPurgeTx = 2;
enum class Flow : std::uint8_t { None = 0, RtsCts = 1, DtrDsr = 2, XonXoff = 4 };
// wValue / wIndex of SET_BAUD_RATE for the 3 MHz base clock of the FT232B/R and FT2232 family
// (divisor = 3e6 / baud with eighths; 3 Mbaud and 2 Mbaud are special codes), plus the actual
// baud rate that divisor gives. Fails outside 183 .. 3,000,000 baud.
struct BaudDivisor {
  std::uint16_t value = 0;
  std::uint16_t index = 0;  // the interface number still has to be OR-ed in for multi-port chips
  double actual_baud = 0.0;
};
Result<BaudDivisor> baud_divisor(int baud);
}  // namespace ftdi

class UsbHandle {
 public:
  virtual ~UsbHandle() = default;
  virtual UsbResult<bool> claim_interface(int interface) = 0;
  virtual UsbResult<bool> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index, double timeout_s) = 0;
  virtual UsbResult<std::size_t> bulk_out(std::uint8_t endpoint, const std::uint8_t* data, std::size_t n, double timeout_s) = 0;
  // Asynchronous bulk-in: `on_data` receives every completed transfer (raw, with the FTDI status
  // bytes), `on_error` once when reading stops for good (NoDevice on unplug). Both are called on
  // the backend's event thread. wMaxPacketSize of the endpoint is returned by max_packet().
  using DataCallback = std::function<void(const std::uint8_t* data, std::size_t n)>;
  using ErrorCallback = std::function<void(const UsbError& error)>;
  virtual UsbResult<bool> start_reading(std::uint8_t endpoint, std::size_t transfer_bytes, DataCallback on_data,
                                        ErrorCallback on_error) = 0;
  virtual void stop_reading() = 0;  // returns when no callback runs any more
  virtual std::size_t max_packet(std::uint8_t endpoint) const = 0;
  virtual void close() = 0;  // releases the interface
};

class UsbBackend {
 public:
  virtual ~UsbBackend() = default;
  // Every device; the strings (serial, product) are read only for those matching vid:pid (reading
  // them means opening the device).
  virtual UsbResult<std::vector<UsbDeviceEntry>> enumerate(std::uint16_t vid, std::uint16_t pid) = 0;
  virtual UsbResult<std::unique_ptr<UsbHandle>> open(const UsbDeviceEntry& device) = 0;
};

// libusb-1.0: one context, an event thread for the asynchronous transfers.
std::unique_ptr<UsbBackend> make_libusb_backend();

// The byte stream a device protocol uses.
class SerialPort {
 public:
  virtual ~SerialPort() = default;
  virtual UsbResult<bool> open() = 0;
  virtual UsbResult<bool> write_all(const std::uint8_t* data, std::size_t n, double timeout_s) = 0;
  // What arrived, waiting up to timeout_s for the first byte: the count (0 = nothing in time);
  // bytes received before an unplug are handed out before the NoDevice failure.
  virtual UsbResult<std::size_t> read_some(std::uint8_t* buffer, std::size_t capacity, double timeout_s) = 0;
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  virtual std::string name() const = 0;
};

struct FtdiPortOptions {
  UsbSelector selector;
  int interface = 0;
  std::uint8_t endpoint_in = 0x81;   // FT232R / FT2232 interface A
  std::uint8_t endpoint_out = 0x02;
  int baud = 3'000'000;              // assumed for the I-MON (docs/force.md); 8N1
  ftdi::Flow flow = ftdi::Flow::RtsCts;
  int latency_timer_ms = 1;          // FTDI default 16 ms: far too slow for request / answer at 1 kHz
  std::size_t transfer_bytes = 4096;
  std::size_t buffer_capacity = 1 << 20;  // received bytes not yet read; beyond: oldest dropped, counted
  double control_timeout_s = 0.5;
};

struct FtdiPortStats {
  std::uint64_t bytes_in = 0;
  std::uint64_t packets_in = 0;
  std::uint64_t line_errors = 0;      // packets whose line status reports overrun / parity / framing
  std::uint64_t overflow_bytes = 0;   // dropped because nobody read
  std::uint64_t opens = 0;
  std::uint64_t unplugs = 0;
};

class FtdiSerialPort final : public SerialPort {
 public:
  FtdiSerialPort(std::shared_ptr<UsbBackend> backend, FtdiPortOptions options);
  ~FtdiSerialPort() override;
  // Enumerates, selects (after the first open: the same serial), opens, claims and configures.
  UsbResult<bool> open() override;
  UsbResult<bool> write_all(const std::uint8_t* data, std::size_t n, double timeout_s) override;
  UsbResult<std::size_t> read_some(std::uint8_t* buffer, std::size_t capacity, double timeout_s) override;
  void close() override;
  bool is_open() const override;
  std::string name() const override;
  FtdiPortStats stats() const;
  std::string serial() const;  // of the device opened (kept for reopening after an unplug)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// "... permission denied ..." explained: where the udev rule is (docs/force.md).
std::string usb_permission_hint(std::uint16_t vid, std::uint16_t pid);

}  // namespace palpation::hal
