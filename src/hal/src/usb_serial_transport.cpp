// FTDI USB-serial port over a UsbBackend (hal/usb_serial_transport.h). The libusb backend is
// in libusb_backend.cpp; this file has no libusb call.
#include <hal/usb_serial_transport.h>

#include "device_time.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <mutex>

namespace palpation::hal {

const char* to_string(UsbFault f) {
  switch (f) {
    case UsbFault::None: return "ok";
    case UsbFault::NotFound: return "not found";
    case UsbFault::Ambiguous: return "ambiguous";
    case UsbFault::NoDevice: return "unplugged";
    case UsbFault::Access: return "permission denied";
    case UsbFault::Busy: return "busy";
    case UsbFault::Timeout: return "timeout";
    case UsbFault::Io: return "I/O error";
    case UsbFault::Other: return "error";
  }
  return "error";
}

std::string usb_id_text(std::uint16_t vid, std::uint16_t pid) {
  char b[16];
  std::snprintf(b, sizeof b, "%04x:%04x", vid, pid);
  return b;
}

std::string describe(const UsbSelector& s) {
  std::string t = "USB device " + usb_id_text(s.vid, s.pid);
  if (s.bus && s.address) t += " (bus " + std::to_string(*s.bus) + " address " + std::to_string(*s.address) + ")";
  if (!s.serial.empty()) t += " (serial " + s.serial + ")";
  return t;
}

std::string usb_permission_hint(std::uint16_t vid, std::uint16_t pid) {
  char v[8], p[8];
  std::snprintf(v, sizeof v, "%04x", vid);
  std::snprintf(p, sizeof p, "%04x", pid);
  return std::string("permission denied opening USB device ") + v + ":" + p +
         ": install the udev rule in docs/force.md (\"USB permissions\": SUBSYSTEM==\"usb\", ATTR{idVendor}==\"" + v +
         "\", ATTR{idProduct}==\"" + p + "\", MODE=\"0660\", GROUP=\"plugdev\") and replug the device";
}

UsbResult<std::size_t> select_usb_device(const std::vector<UsbDeviceEntry>& devices, const UsbSelector& s) {
  using R = UsbResult<std::size_t>;
  std::vector<std::size_t> hits;
  for (std::size_t i = 0; i < devices.size(); ++i) {
    const UsbDeviceEntry& d = devices[i];
    if (d.vid != s.vid || d.pid != s.pid) continue;
    if (s.bus && d.bus != *s.bus) continue;
    if (s.address && d.address != *s.address) continue;
    if (!s.serial.empty() && d.serial != s.serial) continue;
    hits.push_back(i);
  }
  if (hits.empty()) {
    std::string m = "no " + describe(s) + " found";
    std::size_t same_id = 0;
    for (const auto& d : devices) same_id += d.vid == s.vid && d.pid == s.pid;
    if (same_id > 0) m += " (" + std::to_string(same_id) + " other " + usb_id_text(s.vid, s.pid) + " present)";
    return R::failure(UsbFault::NotFound, m);
  }
  if (hits.size() > 1) {
    std::string m = std::to_string(hits.size()) + " USB devices " + usb_id_text(s.vid, s.pid) + " found (";
    for (std::size_t k = 0; k < hits.size() && k < 6; ++k) {
      const auto& d = devices[hits[k]];
      m += (k ? ", " : "") + std::string("bus ") + std::to_string(d.bus) + " address " + std::to_string(d.address) +
           (d.serial.empty() ? "" : " serial " + d.serial);
    }
    return R::failure(UsbFault::Ambiguous, m + "): choose one with bus=,address= or serial=");
  }
  return R::success(hits.front());
}

FtdiStatusSummary strip_ftdi_status(const std::uint8_t* data, std::size_t n, std::size_t max_packet,
                                    std::vector<std::uint8_t>& out) {
  FtdiStatusSummary s;
  if (max_packet < 3) max_packet = 64;
  for (std::size_t pos = 0; pos < n; pos += max_packet) {
    const std::size_t len = std::min(max_packet, n - pos);
    ++s.packets;
    if (len >= 1) s.modem_status = data[pos];
    if (len >= 2) s.line_status = static_cast<std::uint8_t>(s.line_status | data[pos + 1]);
    if (len > 2) out.insert(out.end(), data + pos + 2, data + pos + len);
  }
  return s;
}

namespace ftdi {

Result<BaudDivisor> baud_divisor(int baud) {
  if (baud < 183 || baud > 3'000'000) return Error{"baud rate " + std::to_string(baud) + " is outside 183-3000000"};
  constexpr double kBase = 3'000'000.0;
  long eighths = std::lround(kBase * 8.0 / baud);
  // Divisors between 1 and 2 other than 1.5 do not exist: take the nearest of 1, 1.5, 2.
  if (eighths > 8 && eighths < 16) eighths = eighths < 10 ? 8 : eighths < 14 ? 12 : 16;
  eighths = std::min(eighths, 16383L * 8 + 7);
  static constexpr std::uint8_t kFracCode[8] = {0, 3, 2, 4, 1, 5, 6, 7};  // eighths -> sub-integer code
  std::uint32_t encoded = static_cast<std::uint32_t>(eighths >> 3) | (static_cast<std::uint32_t>(kFracCode[eighths & 7]) << 14);
  if (eighths == 8) encoded = 0;        // 3 Mbaud
  else if (eighths == 12) encoded = 1;  // 2 Mbaud
  BaudDivisor d;
  d.value = static_cast<std::uint16_t>(encoded & 0xffff);
  d.index = static_cast<std::uint16_t>(encoded >> 16);
  d.actual_baud = kBase * 8.0 / static_cast<double>(eighths);
  return d;
}

}  // namespace ftdi

namespace {
using Steady = std::chrono::steady_clock;
}  // namespace

struct FtdiSerialPort::Impl {
  std::shared_ptr<UsbBackend> backend;
  FtdiPortOptions o;
  std::unique_ptr<UsbHandle> handle;  // touched only by the owning thread (open / write / read / close)
  std::size_t max_packet = 64;

  mutable std::mutex m;
  std::condition_variable cv;
  std::deque<std::uint8_t> rx;
  std::optional<UsbError> pending;  // the reader stopped (NoDevice on unplug): reported after the bytes
  bool open = false;
  std::string serial;
  FtdiPortStats stats;
  std::vector<std::uint8_t> scratch;  // event thread only

  std::string name() const { return describe(o.selector); }

  UsbResult<bool> fail(UsbFault f, const std::string& what) {
    if (handle) {
      handle->stop_reading();
      handle->close();
      handle.reset();
    }
    return UsbResult<bool>::failure(f, what);
  }

  UsbResult<bool> control(std::uint8_t request, std::uint16_t value, std::uint16_t index, const char* what) {
    auto r = handle->control_out(request, value, index, o.control_timeout_s);
    if (!r.ok()) return fail(r.error.fault, name() + ": FTDI " + what + ": " + r.error.message);
    return UsbResult<bool>::success(true);
  }

  void on_data(const std::uint8_t* data, std::size_t n) {
    scratch.clear();
    const FtdiStatusSummary s = strip_ftdi_status(data, n, max_packet, scratch);
    std::lock_guard<std::mutex> lock(m);
    stats.packets_in += s.packets;
    stats.bytes_in += scratch.size();
    if (s.line_error()) ++stats.line_errors;
    rx.insert(rx.end(), scratch.begin(), scratch.end());
    if (rx.size() > o.buffer_capacity) {
      const std::size_t drop = rx.size() - o.buffer_capacity;
      rx.erase(rx.begin(), rx.begin() + static_cast<std::ptrdiff_t>(drop));
      stats.overflow_bytes += drop;
    }
    if (!scratch.empty()) cv.notify_all();
  }

  void on_error(const UsbError& e) {
    std::lock_guard<std::mutex> lock(m);
    if (pending) return;
    pending = e;
    if (e.fault == UsbFault::NoDevice) ++stats.unplugs;
    cv.notify_all();
  }

  UsbResult<bool> do_open() {
    const UsbSelector& s0 = o.selector;
    UsbSelector s = s0;
    {
      std::lock_guard<std::mutex> lock(m);
      if (s.serial.empty() && !serial.empty() && !(s.bus && s.address)) s.serial = serial;  // the same device again
    }
    auto list = backend->enumerate(s.vid, s.pid);
    if (!list.ok()) return UsbResult<bool>::failure(list.error.fault, name() + ": " + list.error.message);
    auto pick = select_usb_device(*list.value, s);
    if (!pick.ok()) return UsbResult<bool>::failure(pick.error.fault, pick.error.message);
    const UsbDeviceEntry entry = (*list.value)[*pick.value];
    auto h = backend->open(entry);
    if (!h.ok()) {
      if (h.error.fault == UsbFault::Access)
        return UsbResult<bool>::failure(UsbFault::Access, name() + ": " + usb_permission_hint(s.vid, s.pid));
      return UsbResult<bool>::failure(h.error.fault, name() + ": open: " + h.error.message);
    }
    handle = std::move(*h.value);
    if (auto c = handle->claim_interface(o.interface); !c.ok()) {
      const std::string why = c.error.fault == UsbFault::Busy
                                  ? "interface " + std::to_string(o.interface) + " is in use (another program, or the ftdi_sio driver could not be detached)"
                                  : c.error.message;
      if (c.error.fault == UsbFault::Access) return fail(UsbFault::Access, name() + ": " + usb_permission_hint(s.vid, s.pid));
      return fail(c.error.fault, name() + ": claim: " + why);
    }
    max_packet = std::max<std::size_t>(3, handle->max_packet(o.endpoint_in));
    const auto port = static_cast<std::uint16_t>(o.interface + 1);  // FTDI's wIndex port: 1 = A
    auto div = ftdi::baud_divisor(o.baud);
    if (!div) return fail(UsbFault::Other, name() + ": " + div.error());
    if (auto r = control(ftdi::kReset, ftdi::kResetSio, port, "reset"); !r.ok()) return r;
    if (auto r = control(ftdi::kSetBaudRate, div->value, div->index, "set baud rate"); !r.ok()) return r;
    if (auto r = control(ftdi::kSetData, 0x0008, port, "set data characteristics (8N1)"); !r.ok()) return r;
    if (auto r = control(ftdi::kSetFlowCtrl, 0, static_cast<std::uint16_t>((static_cast<std::uint16_t>(o.flow) << 8) | port),
                         "set flow control");
        !r.ok())
      return r;
    if (auto r = control(ftdi::kSetLatencyTimer, static_cast<std::uint16_t>(std::clamp(o.latency_timer_ms, 1, 255)), port,
                         "set latency timer");
        !r.ok())
      return r;
    if (auto r = control(ftdi::kReset, ftdi::kPurgeRx, port, "purge RX"); !r.ok()) return r;
    if (auto r = control(ftdi::kReset, ftdi::kPurgeTx, port, "purge TX"); !r.ok()) return r;
    {
      std::lock_guard<std::mutex> lock(m);
      rx.clear();
      pending.reset();
    }
    auto sr = handle->start_reading(
        o.endpoint_in, std::max(max_packet, o.transfer_bytes / max_packet * max_packet),
        [this](const std::uint8_t* d, std::size_t n) { on_data(d, n); }, [this](const UsbError& e) { on_error(e); });
    if (!sr.ok()) return fail(sr.error.fault, name() + ": start reading: " + sr.error.message);
    std::lock_guard<std::mutex> lock(m);
    if (!entry.serial.empty()) serial = entry.serial;
    open = true;
    ++stats.opens;
    return UsbResult<bool>::success(true);
  }

  void do_close() {
    if (handle) {
      handle->stop_reading();
      handle->close();
      handle.reset();
    }
    std::lock_guard<std::mutex> lock(m);
    open = false;
    rx.clear();
    cv.notify_all();
  }
};

FtdiSerialPort::FtdiSerialPort(std::shared_ptr<UsbBackend> backend, FtdiPortOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->backend = std::move(backend);
  impl_->o = std::move(options);
}

FtdiSerialPort::~FtdiSerialPort() { close(); }

UsbResult<bool> FtdiSerialPort::open() {
  if (is_open()) return UsbResult<bool>::success(true);
  if (!impl_->backend) return UsbResult<bool>::failure(UsbFault::Other, impl_->name() + ": no USB backend");
  return impl_->do_open();
}

UsbResult<bool> FtdiSerialPort::write_all(const std::uint8_t* data, std::size_t n, double timeout_s) {
  Impl& i = *impl_;
  if (!i.handle) return UsbResult<bool>::failure(UsbFault::NoDevice, i.name() + ": not open");
  const auto deadline = steady_deadline_after(timeout_s);
  std::size_t done = 0;
  while (done < n) {
    const double left = std::chrono::duration<double>(deadline - Steady::now()).count();
    if (left <= 0) return UsbResult<bool>::failure(UsbFault::Timeout, i.name() + ": write timeout");
    auto w = i.handle->bulk_out(i.o.endpoint_out, data + done, n - done, left);
    if (!w.ok()) {
      if (w.error.fault == UsbFault::NoDevice) i.on_error(w.error);
      return UsbResult<bool>::failure(w.error.fault, i.name() + ": write: " + w.error.message);
    }
    done += *w.value;
  }
  return UsbResult<bool>::success(true);
}

UsbResult<std::size_t> FtdiSerialPort::read_some(std::uint8_t* buffer, std::size_t capacity, double timeout_s) {
  using R = UsbResult<std::size_t>;
  Impl& i = *impl_;
  std::unique_lock<std::mutex> lock(i.m);
  if (!i.open) return R::failure(UsbFault::NoDevice, i.name() + ": not open");
  i.cv.wait_until(lock, steady_deadline_after(timeout_s), [&] { return !i.rx.empty() || i.pending || !i.open; });
  if (!i.rx.empty()) {
    const std::size_t n = std::min(capacity, i.rx.size());
    std::copy_n(i.rx.begin(), n, buffer);
    i.rx.erase(i.rx.begin(), i.rx.begin() + static_cast<std::ptrdiff_t>(n));
    return R::success(n);
  }
  if (i.pending) {
    const UsbError e = *i.pending;
    lock.unlock();
    i.do_close();
    return R::failure(e.fault, i.name() + ": " + (e.fault == UsbFault::NoDevice ? "device unplugged" : e.message));
  }
  if (!i.open) return R::failure(UsbFault::NoDevice, i.name() + ": closed");
  return R::success(0);
}

void FtdiSerialPort::close() { impl_->do_close(); }

bool FtdiSerialPort::is_open() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->open;
}

std::string FtdiSerialPort::name() const { return impl_->name(); }

FtdiPortStats FtdiSerialPort::stats() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->stats;
}

std::string FtdiSerialPort::serial() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->serial;
}

}  // namespace palpation::hal
