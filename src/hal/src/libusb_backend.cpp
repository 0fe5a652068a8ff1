// The real UsbBackend: libusb-1.0 (hal/usb_serial_transport.h). One context per backend, one
// event thread that completes the asynchronous bulk-in transfers. Nothing here is exercised by
// the unit tests (no hardware); everything above it is, through the I-MON emulator.
#include <hal/usb_serial_transport.h>

#include <libusb.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace palpation::hal {
namespace {

UsbFault fault_of(int code) {
  switch (code) {
    case LIBUSB_ERROR_NO_DEVICE: return UsbFault::NoDevice;
    case LIBUSB_ERROR_ACCESS: return UsbFault::Access;
    case LIBUSB_ERROR_BUSY: return UsbFault::Busy;
    case LIBUSB_ERROR_TIMEOUT: return UsbFault::Timeout;
    case LIBUSB_ERROR_NOT_FOUND: return UsbFault::NotFound;
    case LIBUSB_ERROR_IO:
    case LIBUSB_ERROR_PIPE:
    case LIBUSB_ERROR_OVERFLOW: return UsbFault::Io;
    default: return UsbFault::Other;
  }
}

std::string text_of(int code) { return std::string(libusb_error_name(code)) + " (" + libusb_strerror(code) + ")"; }

unsigned int to_ms(double s) { return static_cast<unsigned int>(std::clamp(std::ceil(s * 1000.0), 1.0, 3.6e6)); }

// The context and its event thread, shared by the backend and every handle it opened (a handle
// may outlive the backend object).
struct Context {
  libusb_context* ctx = nullptr;
  std::thread events;
  std::atomic<bool> stop{false};
  int init_error = 0;

  Context() {
    init_error = libusb_init(&ctx);
    if (init_error != 0) {
      ctx = nullptr;
      return;
    }
    events = std::thread([this] {
      while (!stop.load()) {
        timeval tv{0, 100'000};
        libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
      }
    });
  }
  ~Context() {
    stop = true;
    if (ctx) libusb_interrupt_event_handler(ctx);
    if (events.joinable()) events.join();
    if (ctx) libusb_exit(ctx);
  }
};

class LibusbHandle final : public UsbHandle {
 public:
  LibusbHandle(std::shared_ptr<Context> c, libusb_device_handle* h) : c_(std::move(c)), h_(h) {}
  ~LibusbHandle() override { close(); }

  UsbResult<bool> claim_interface(int interface) override {
    libusb_set_auto_detach_kernel_driver(h_, 1);  // ftdi_sio binds FTDI bridges; not supported everywhere (ignored then)
    const int r = libusb_claim_interface(h_, interface);
    if (r != 0) return UsbResult<bool>::failure(fault_of(r), text_of(r));
    claimed_ = interface;
    return UsbResult<bool>::success(true);
  }

  UsbResult<bool> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index, double timeout_s) override {
    const int r = libusb_control_transfer(h_, LIBUSB_REQUEST_TYPE_VENDOR | LIBUSB_RECIPIENT_DEVICE | LIBUSB_ENDPOINT_OUT,
                                          request, value, index, nullptr, 0, to_ms(timeout_s));
    if (r < 0) return UsbResult<bool>::failure(fault_of(r), text_of(r));
    return UsbResult<bool>::success(true);
  }

  UsbResult<std::size_t> bulk_out(std::uint8_t endpoint, const std::uint8_t* data, std::size_t n, double timeout_s) override {
    int done = 0;
    const int r = libusb_bulk_transfer(h_, endpoint, const_cast<unsigned char*>(data), static_cast<int>(std::min<std::size_t>(n, 1 << 20)),
                                       &done, to_ms(timeout_s));
    if (r != 0 && !(r == LIBUSB_ERROR_TIMEOUT && done > 0)) return UsbResult<std::size_t>::failure(fault_of(r), text_of(r));
    return UsbResult<std::size_t>::success(static_cast<std::size_t>(done));
  }

  std::size_t max_packet(std::uint8_t endpoint) const override {
    const int r = libusb_get_max_packet_size(libusb_get_device(h_), endpoint);
    return r > 0 ? static_cast<std::size_t>(r) : 64;
  }

  UsbResult<bool> start_reading(std::uint8_t endpoint, std::size_t transfer_bytes, DataCallback on_data,
                                ErrorCallback on_error) override {
    stop_reading();
    on_data_ = std::move(on_data);
    on_error_ = std::move(on_error);
    stopping_ = false;
    error_sent_ = false;
    constexpr int kTransfers = 4;  // in flight at once, so the bridge's FIFO is always being emptied
    for (int k = 0; k < kTransfers; ++k) {
      libusb_transfer* t = libusb_alloc_transfer(0);
      if (!t) {
        stop_reading();
        return UsbResult<bool>::failure(UsbFault::Other, "cannot allocate a USB transfer");
      }
      buffers_.emplace_back(transfer_bytes);
      libusb_fill_bulk_transfer(t, h_, endpoint, buffers_.back().data(), static_cast<int>(transfer_bytes), &LibusbHandle::done, this, 0);
      transfers_.push_back(t);
    }
    for (libusb_transfer* t : transfers_) {
      const int r = libusb_submit_transfer(t);
      if (r != 0) {
        stop_reading();
        return UsbResult<bool>::failure(fault_of(r), "submit: " + text_of(r));
      }
      std::lock_guard<std::mutex> lock(m_);
      ++in_flight_;
    }
    return UsbResult<bool>::success(true);
  }

  void stop_reading() override {
    {
      std::unique_lock<std::mutex> lock(m_);
      stopping_ = true;
    }
    for (libusb_transfer* t : transfers_) libusb_cancel_transfer(t);  // fails harmlessly for completed ones
    {
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait_for(lock, std::chrono::seconds(2), [&] { return in_flight_ == 0; });
      if (in_flight_ != 0) return;  // the event thread is stuck: leak the transfers rather than free them under it
    }
    for (libusb_transfer* t : transfers_) libusb_free_transfer(t);
    transfers_.clear();
    buffers_.clear();
  }

  void close() override {
    if (!h_) return;
    stop_reading();
    if (claimed_ >= 0) libusb_release_interface(h_, claimed_);
    claimed_ = -1;
    libusb_close(h_);
    h_ = nullptr;
  }

 private:
  static void LIBUSB_CALL done(libusb_transfer* t) { static_cast<LibusbHandle*>(t->user_data)->completed(t); }

  void completed(libusb_transfer* t) {
    bool resubmit = false;
    std::optional<UsbError> err;
    {
      std::lock_guard<std::mutex> lock(m_);
      if (t->status == LIBUSB_TRANSFER_COMPLETED || t->status == LIBUSB_TRANSFER_TIMED_OUT) {
        resubmit = !stopping_;
      } else if (t->status != LIBUSB_TRANSFER_CANCELLED && !error_sent_) {
        error_sent_ = true;
        err = t->status == LIBUSB_TRANSFER_NO_DEVICE ? UsbError{UsbFault::NoDevice, "device unplugged"}
                                                     : UsbError{UsbFault::Io, "bulk-in transfer failed (status " +
                                                                                  std::to_string(static_cast<int>(t->status)) + ")"};
      }
    }
    if (t->status == LIBUSB_TRANSFER_COMPLETED && t->actual_length > 0 && on_data_)
      on_data_(t->buffer, static_cast<std::size_t>(t->actual_length));
    if (err && on_error_) on_error_(*err);
    if (resubmit) {
      const int r = libusb_submit_transfer(t);
      if (r == 0) return;
      std::lock_guard<std::mutex> lock(m_);
      if (!error_sent_ && on_error_) {
        error_sent_ = true;
        err = UsbError{fault_of(r), "resubmit: " + text_of(r)};
      }
    }
    {
      std::lock_guard<std::mutex> lock(m_);
      --in_flight_;
      cv_.notify_all();
    }
    if (resubmit && err && on_error_) on_error_(*err);
  }

  std::shared_ptr<Context> c_;
  libusb_device_handle* h_ = nullptr;
  int claimed_ = -1;
  std::vector<libusb_transfer*> transfers_;
  std::vector<std::vector<unsigned char>> buffers_;
  DataCallback on_data_;
  ErrorCallback on_error_;
  std::mutex m_;
  std::condition_variable cv_;
  int in_flight_ = 0;
  bool stopping_ = false;
  bool error_sent_ = false;
};

class LibusbBackend final : public UsbBackend {
 public:
  LibusbBackend() : c_(std::make_shared<Context>()) {}

  UsbResult<std::vector<UsbDeviceEntry>> enumerate(std::uint16_t vid, std::uint16_t pid) override {
    using R = UsbResult<std::vector<UsbDeviceEntry>>;
    if (!c_->ctx) return R::failure(UsbFault::Other, "libusb_init: " + text_of(c_->init_error));
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(c_->ctx, &list);
    if (n < 0) return R::failure(fault_of(static_cast<int>(n)), "libusb_get_device_list: " + text_of(static_cast<int>(n)));
    std::vector<UsbDeviceEntry> out;
    for (ssize_t i = 0; i < n; ++i) {
      libusb_device_descriptor desc{};
      if (libusb_get_device_descriptor(list[i], &desc) != 0) continue;
      UsbDeviceEntry e;
      e.vid = desc.idVendor;
      e.pid = desc.idProduct;
      e.bus = libusb_get_bus_number(list[i]);
      e.address = libusb_get_device_address(list[i]);
      if (e.vid == vid && e.pid == pid) {
        libusb_device_handle* h = nullptr;
        if (libusb_open(list[i], &h) == 0) {  // without permission the serial stays empty; open() then explains
          unsigned char buf[128];
          if (desc.iSerialNumber && libusb_get_string_descriptor_ascii(h, desc.iSerialNumber, buf, sizeof buf) > 0)
            e.serial = reinterpret_cast<char*>(buf);
          if (desc.iProduct && libusb_get_string_descriptor_ascii(h, desc.iProduct, buf, sizeof buf) > 0)
            e.description = reinterpret_cast<char*>(buf);
          libusb_close(h);
        }
      }
      out.push_back(std::move(e));
    }
    libusb_free_device_list(list, 1);
    return R::success(std::move(out));
  }

  UsbResult<std::unique_ptr<UsbHandle>> open(const UsbDeviceEntry& want) override {
    using R = UsbResult<std::unique_ptr<UsbHandle>>;
    if (!c_->ctx) return R::failure(UsbFault::Other, "libusb_init: " + text_of(c_->init_error));
    libusb_device** list = nullptr;
    const ssize_t n = libusb_get_device_list(c_->ctx, &list);
    if (n < 0) return R::failure(fault_of(static_cast<int>(n)), text_of(static_cast<int>(n)));
    int r = LIBUSB_ERROR_NO_DEVICE;
    libusb_device_handle* h = nullptr;
    for (ssize_t i = 0; i < n; ++i) {
      libusb_device_descriptor desc{};
      if (libusb_get_device_descriptor(list[i], &desc) != 0) continue;
      if (desc.idVendor == want.vid && desc.idProduct == want.pid && libusb_get_bus_number(list[i]) == want.bus &&
          libusb_get_device_address(list[i]) == want.address) {
        r = libusb_open(list[i], &h);
        break;
      }
    }
    libusb_free_device_list(list, 1);
    if (r != 0) return R::failure(fault_of(r), text_of(r));
    return R::success(std::make_unique<LibusbHandle>(c_, h));
  }

 private:
  std::shared_ptr<Context> c_;
};

}  // namespace

std::unique_ptr<UsbBackend> make_libusb_backend() { return std::make_unique<LibusbBackend>(); }

}  // namespace palpation::hal
