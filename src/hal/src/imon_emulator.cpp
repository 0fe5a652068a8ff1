// The byte-level I-MON USB emulator (hal/imon_emulator.h).
#include <hal/imon_emulator.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <locale>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

namespace palpation::hal {

using Steady = std::chrono::steady_clock;

namespace {

std::array<double, 4> default_trajectory(std::uint64_t k, double rate_hz, double amplitude_pm) {
  const double t = static_cast<double>(k) / std::max(1.0, rate_hz);
  const double a = amplitude_pm * 1e-3;
  constexpr double kTwoPi = 6.283185307179586;
  return {1530.0 + a * std::sin(kTwoPi * 0.5 * t), 1540.0 + a * std::sin(kTwoPi * 0.7 * t + 1.0),
          1550.0 + a * std::sin(kTwoPi * 0.9 * t + 2.0), 1560.0 + a * std::sin(kTwoPi * 1.1 * t + 3.0)};
}

double seconds_since(Steady::time_point t0) { return std::chrono::duration<double>(Steady::now() - t0).count(); }

}  // namespace

struct ImonEmulator::State {
  ImonEmulatorOptions o;
  imon::WavelengthPolynomial poly;
  Steady::time_point t0 = Steady::now();

  mutable std::mutex m;
  std::condition_variable cv;
  bool stop = false;
  bool present = true;
  bool denied = false;
  bool unplug_done = false, replug_done = false;
  std::uint64_t generation = 0;  // bumped by every unplug: older handles are dead
  std::vector<EmulatedControlRequest> controls;
  int latency_ms = 16;           // FTDI default until SET_LATENCY_TIMER

  // The device's state (reset by a replug).
  std::string command_in;
  std::deque<std::uint8_t> out;  // bytes waiting for a bulk-in transfer
  std::uint64_t out_enqueued = 0, out_delivered = 0;
  std::deque<std::uint64_t> spectrum_ends;  // absolute out offsets where queued spectra end
  bool measuring = false, have_measurement = false;
  Steady::time_point done_at{}, last_done{};
  std::uint64_t delivered = 0;   // spectra handed over whole: the trajectory index
  std::uint64_t queued_spectra = 0;
  int naks = 0, garbage = 0, truncations = 0;
  bool held = false;
  std::mt19937_64 rng;

  // The reader (one open handle at a time).
  bool reading = false;
  bool delivering = false;  // a callback runs (stop_reading waits for it)
  std::uint64_t reader_generation = 0;
  UsbHandle::DataCallback on_data;
  UsbHandle::ErrorCallback on_error;
  Steady::time_point last_packet{};

  std::thread worker;

  std::array<double, 4> trajectory(std::uint64_t k) const {
    return o.trajectory ? o.trajectory(k) : default_trajectory(k, o.rate_hz, o.amplitude_pm);
  }

  void enqueue(const std::vector<std::uint8_t>& bytes) {
    if (garbage > 0) {
      --garbage;
      std::uniform_int_distribution<int> len(5, 20), letter('a', 'z');
      const int n = len(rng);
      for (int i = 0; i < n; ++i) out.push_back(static_cast<std::uint8_t>(letter(rng)));
      out_enqueued += static_cast<std::uint64_t>(n);
    }
    out.insert(out.end(), bytes.begin(), bytes.end());
    out_enqueued += bytes.size();
  }
  void enqueue_byte(std::uint8_t b) { enqueue(std::vector<std::uint8_t>{b}); }

  void reset_device() {
    command_in.clear();
    out.clear();
    spectrum_ends.clear();
    out_enqueued = out_delivered = 0;
    measuring = have_measurement = false;
    queued_spectra = delivered;
    latency_ms = 16;
  }

  void handle_command(const std::string& raw) {
    std::string c = raw;
    while (!c.empty() && (c.back() == '\n' || c.back() == ' ')) c.pop_back();
    while (!c.empty() && (c.front() == '\n' || c.front() == ' ')) c.erase(c.begin());
    if (c.empty()) return;
    namespace cmd = imon::command;
    const bool measure = c.rfind(cmd::kMeasurePrefix, 0) == 0;
    const bool read = c == cmd::kReadSpectrum;
    if ((measure || read) && naks > 0) {
      --naks;
      enqueue_byte(imon::kNak);
      return;
    }
    if (c == cmd::kIdentify) {
      enqueue(imon::encode_text_reply("Ibsen Photonics,I-MON-" + std::to_string(o.pixels) + "-USB (emulator)," + o.serial + ",1.0"));
    } else if (c == cmd::kPixels) {
      enqueue(imon::encode_text_reply(std::to_string(o.pixels)));
    } else if (c == cmd::kSerial) {
      enqueue(imon::encode_text_reply(o.serial));
    } else if (c == cmd::kWavelengthRange) {
      std::ostringstream r;
      r.imbue(std::locale::classic());
      r.setf(std::ios::fixed);
      r.precision(3);
      r << poly.at(0.0) << ',' << poly.at(o.pixels - 1.0);
      const std::string s = r.str();
      enqueue(imon::encode_text_reply(s));
    } else if (c == cmd::kFitCoefficients) {
      enqueue(imon::encode_text_reply(imon::format_coefficients(poly.c)));
    } else if (measure) {
      int exposure_us = 0;
      const std::string arg = c.substr(std::string(cmd::kMeasurePrefix).size());
      const auto r = std::from_chars(arg.data(), arg.data() + arg.size(), exposure_us);
      if (r.ec != std::errc() || exposure_us < 1 || measuring) {
        enqueue_byte(imon::kNak);
        return;
      }
      enqueue_byte(imon::kAck);
      const auto now = Steady::now();
      const auto period = std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(1.0 / std::max(1.0, o.rate_hz)));
      done_at = std::max(now + std::chrono::microseconds(exposure_us), last_done + period);
      measuring = true;
      have_measurement = false;
    } else if (read) {
      if (!have_measurement) {
        enqueue_byte(imon::kNak);
        return;
      }
      have_measurement = false;
      const std::uint64_t k = queued_spectra;
      auto counts = imon::synthetic_spectrum(o.pixels, poly, trajectory(k), o.spectrum, &rng);
      auto bytes = imon::encode_spectrum_reply(counts);
      if (truncations > 0) {
        --truncations;
        bytes.resize(bytes.size() / 2);  // cut: the rest never comes
        enqueue(bytes);
        return;
      }
      enqueue(bytes);
      spectrum_ends.push_back(out_enqueued);
      ++queued_spectra;
    } else {
      enqueue_byte(imon::kNak);  // unknown command
    }
  }

  void do_unplug(std::unique_lock<std::mutex>& lock) {
    if (!present) return;
    present = false;
    ++generation;
    reset_device();
    if (reading && on_error) {
      reading = false;
      auto err = on_error;
      delivering = true;
      lock.unlock();
      err(UsbError{UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE (emulated unplug)"});
      lock.lock();
      delivering = false;
      cv.notify_all();
    }
    reading = false;
  }

  void run() {
    std::unique_lock<std::mutex> lock(m);
    std::vector<std::uint8_t> transfer;
    while (!stop) {
      const double t = seconds_since(t0);
      if (o.unplug_at_s >= 0 && !unplug_done && t >= o.unplug_at_s) {
        unplug_done = true;
        do_unplug(lock);
      }
      if (o.replug_at_s >= 0 && !replug_done && t >= o.replug_at_s && (unplug_done || o.unplug_at_s < 0)) {
        replug_done = true;
        if (!present) {
          present = true;
          reset_device();
        }
      }
      const auto now = Steady::now();
      if (present && measuring && !held && now >= done_at) {
        measuring = false;
        have_measurement = true;
        last_done = done_at;
        enqueue_byte(imon::kBell);
      }
      const bool status_due = reading && now - last_packet >= std::chrono::milliseconds(latency_ms);
      if (present && reading && (!out.empty() || status_due)) {
        // One bulk-in transfer: up to 8 packets, each the two status bytes then data.
        transfer.clear();
        const std::size_t payload = o.max_packet - 2;
        std::size_t taken = 0;
        for (int p = 0; p < 8 && (p == 0 || !out.empty()); ++p) {
          transfer.push_back(0x01);  // modem status: low nibble 1 (as FTDI bridges report), CTS/DSR clear
          transfer.push_back(0x60);  // line status: transmitter holding / shift register empty
          const std::size_t n = std::min(payload, out.size());
          transfer.insert(transfer.end(), out.begin(), out.begin() + static_cast<std::ptrdiff_t>(n));
          out.erase(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(n));
          taken += n;
          if (n < payload) break;  // a short packet ends the transfer
        }
        out_delivered += taken;
        while (!spectrum_ends.empty() && spectrum_ends.front() <= out_delivered) {
          spectrum_ends.pop_front();
          ++delivered;
        }
        last_packet = now;
        auto cb = on_data;
        delivering = true;
        lock.unlock();
        cb(transfer.data(), transfer.size());
        lock.lock();
        delivering = false;
        cv.notify_all();
        continue;
      }
      // Sleep until something is due: the BELL, a status packet, a schedule, or a command.
      auto wake = now + std::chrono::milliseconds(reading ? latency_ms : 20);
      if (present && measuring) wake = std::min(wake, done_at);
      cv.wait_until(lock, wake);
    }
  }

  void accept(const std::uint8_t* data, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      const char ch = static_cast<char>(data[i]);
      if (ch == '\r') {
        handle_command(command_in);
        command_in.clear();
      } else if (command_in.size() < 512) {
        command_in.push_back(ch);
      }
    }
    cv.notify_all();
  }
};

namespace {

class EmuHandle final : public UsbHandle {
 public:
  EmuHandle(std::shared_ptr<ImonEmulator::State> s, std::uint64_t generation) : s_(std::move(s)), generation_(generation) {}
  ~EmuHandle() override { close(); }

  UsbResult<bool> claim_interface(int interface) override {
    std::lock_guard<std::mutex> lock(s_->m);
    if (!alive()) return UsbResult<bool>::failure(UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE");
    if (interface != 0) return UsbResult<bool>::failure(UsbFault::NotFound, "LIBUSB_ERROR_NOT_FOUND (no such interface)");
    return UsbResult<bool>::success(true);
  }
  UsbResult<bool> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index, double) override {
    std::lock_guard<std::mutex> lock(s_->m);
    if (!alive()) return UsbResult<bool>::failure(UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE");
    if (s_->controls.size() < 10'000) s_->controls.push_back({request, value, index});
    if (request == ftdi::kSetLatencyTimer) s_->latency_ms = std::clamp<int>(value, 1, 255);
    if (request == ftdi::kReset && value == ftdi::kPurgeRx) {
      s_->out.clear();
      s_->spectrum_ends.clear();
      s_->out_delivered = s_->out_enqueued;
      s_->queued_spectra = s_->delivered;
    }
    return UsbResult<bool>::success(true);
  }
  UsbResult<std::size_t> bulk_out(std::uint8_t endpoint, const std::uint8_t* data, std::size_t n, double) override {
    std::lock_guard<std::mutex> lock(s_->m);
    if (!alive()) return UsbResult<std::size_t>::failure(UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE");
    if (endpoint != 0x02) return UsbResult<std::size_t>::failure(UsbFault::Io, "LIBUSB_ERROR_PIPE (no such endpoint)");
    s_->accept(data, n);
    return UsbResult<std::size_t>::success(n);
  }
  UsbResult<bool> start_reading(std::uint8_t endpoint, std::size_t, DataCallback on_data, ErrorCallback on_error) override {
    std::lock_guard<std::mutex> lock(s_->m);
    if (!alive()) return UsbResult<bool>::failure(UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE");
    if (endpoint != 0x81) return UsbResult<bool>::failure(UsbFault::Io, "LIBUSB_ERROR_PIPE (no such endpoint)");
    s_->on_data = std::move(on_data);
    s_->on_error = std::move(on_error);
    s_->reading = true;
    s_->reader_generation = generation_;
    s_->cv.notify_all();
    return UsbResult<bool>::success(true);
  }
  void stop_reading() override {
    std::unique_lock<std::mutex> lock(s_->m);
    if (s_->reader_generation == generation_) s_->reading = false;
    s_->cv.wait(lock, [&] { return !s_->delivering; });
    if (!s_->reading) {
      s_->on_data = nullptr;
      s_->on_error = nullptr;
    }
  }
  std::size_t max_packet(std::uint8_t) const override { return s_->o.max_packet; }
  void close() override { stop_reading(); }

 private:
  bool alive() const { return s_->present && s_->generation == generation_; }
  std::shared_ptr<ImonEmulator::State> s_;
  std::uint64_t generation_;
};

}  // namespace

std::shared_ptr<ImonEmulator> ImonEmulator::create(ImonEmulatorOptions options) {
  auto s = std::make_shared<State>();
  s->o = std::move(options);
  if (s->o.pixels != 256) s->o.pixels = 512;
  s->o.max_packet = std::clamp<std::size_t>(s->o.max_packet, 8, 1024);
  s->poly = imon::example_polynomial(s->o.pixels);
  s->denied = s->o.permission_denied;
  s->rng.seed(s->o.seed);
  s->last_done = Steady::now() - std::chrono::seconds(1);
  State* raw = s.get();
  s->worker = std::thread([raw] { raw->run(); });
  return std::shared_ptr<ImonEmulator>(new ImonEmulator(std::move(s)));
}

ImonEmulator::~ImonEmulator() {
  {
    std::lock_guard<std::mutex> lock(s_->m);
    s_->stop = true;
    s_->cv.notify_all();
  }
  if (s_->worker.joinable()) s_->worker.join();
}

UsbResult<std::vector<UsbDeviceEntry>> ImonEmulator::enumerate(std::uint16_t, std::uint16_t) {
  std::lock_guard<std::mutex> lock(s_->m);
  std::vector<UsbDeviceEntry> out;
  out.push_back(UsbDeviceEntry{0x1d6b, 0x0002, s_->o.bus, 1, "", "root hub"});  // something else on the bus
  if (s_->present) {
    UsbDeviceEntry e{s_->o.vid, s_->o.pid, s_->o.bus, s_->o.address, s_->denied ? "" : s_->o.serial, "I-MON emulator"};
    out.push_back(e);
  }
  return UsbResult<std::vector<UsbDeviceEntry>>::success(std::move(out));
}

UsbResult<std::unique_ptr<UsbHandle>> ImonEmulator::open(const UsbDeviceEntry& d) {
  using R = UsbResult<std::unique_ptr<UsbHandle>>;
  std::lock_guard<std::mutex> lock(s_->m);
  if (!s_->present || d.vid != s_->o.vid || d.pid != s_->o.pid || d.address != s_->o.address)
    return R::failure(UsbFault::NoDevice, "LIBUSB_ERROR_NO_DEVICE");
  if (s_->denied) return R::failure(UsbFault::Access, "LIBUSB_ERROR_ACCESS (Access denied (insufficient permissions))");
  return R::success(std::make_unique<EmuHandle>(s_, s_->generation));
}

void ImonEmulator::nak_next(int n) {
  std::lock_guard<std::mutex> lock(s_->m);
  s_->naks += std::max(0, n);
}
void ImonEmulator::garbage_next(int n) {
  std::lock_guard<std::mutex> lock(s_->m);
  s_->garbage += std::max(0, n);
}
void ImonEmulator::truncate_next(int n) {
  std::lock_guard<std::mutex> lock(s_->m);
  s_->truncations += std::max(0, n);
}
void ImonEmulator::unplug() {
  std::unique_lock<std::mutex> lock(s_->m);
  s_->do_unplug(lock);
}
void ImonEmulator::replug() {
  std::lock_guard<std::mutex> lock(s_->m);
  if (!s_->present) {
    s_->present = true;
    s_->reset_device();
  }
}
void ImonEmulator::hold(bool held) {
  std::lock_guard<std::mutex> lock(s_->m);
  s_->held = held;
  s_->cv.notify_all();
}
void ImonEmulator::set_permission_denied(bool denied) {
  std::lock_guard<std::mutex> lock(s_->m);
  s_->denied = denied;
}
std::uint64_t ImonEmulator::spectra_delivered() const {
  std::lock_guard<std::mutex> lock(s_->m);
  return s_->delivered;
}
std::array<double, 4> ImonEmulator::true_wavelengths_nm(std::uint64_t k) const { return s_->trajectory(k); }
std::vector<EmulatedControlRequest> ImonEmulator::control_requests() const {
  std::lock_guard<std::mutex> lock(s_->m);
  return s_->controls;
}
bool ImonEmulator::plugged() const {
  std::lock_guard<std::mutex> lock(s_->m);
  return s_->present;
}
const imon::WavelengthPolynomial& ImonEmulator::polynomial() const { return s_->poly; }
const ImonEmulatorOptions& ImonEmulator::options() const { return s_->o; }

Result<ImonEmulatorOptions> parse_imon_emulator_options(const std::string& text) {
  ImonEmulatorOptions o;
  std::size_t a = 0;
  while (a < text.size()) {
    auto c = text.find(',', a);
    if (c == std::string::npos) c = text.size();
    const std::string item = text.substr(a, c - a);
    a = c + 1;
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) return Error{"imon-emulator: option '" + item + "' is not key=value"};
    const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
    double v = 0.0;
    std::istringstream in(value);
    in.imbue(std::locale::classic());
    in >> v;
    const bool number = !in.fail() && (in >> std::ws).eof() && std::isfinite(v);
    if (key == "pixels") {
      if (!number || (v != 256 && v != 512)) return Error{"imon-emulator: pixels must be 256 or 512, not '" + value + "'"};
      o.pixels = static_cast<int>(v);
    } else if (key == "rate") {
      if (!number || v < 1 || v > 20000) return Error{"imon-emulator: rate must be 1-20000 Hz, not '" + value + "'"};
      o.rate_hz = v;
    } else if (key == "unplug") {
      if (!number || v < 0) return Error{"imon-emulator: unplug must be seconds >= 0, not '" + value + "'"};
      o.unplug_at_s = v;
    } else if (key == "replug") {
      if (!number || v < 0) return Error{"imon-emulator: replug must be seconds >= 0, not '" + value + "'"};
      o.replug_at_s = v;
    } else if (key == "amplitude_pm") {
      if (!number || v < 0 || v > 2000) return Error{"imon-emulator: amplitude_pm must be 0-2000, not '" + value + "'"};
      o.amplitude_pm = v;
    } else if (key == "noise") {
      if (!number || v < 0 || v > 10000) return Error{"imon-emulator: noise must be 0-10000 counts, not '" + value + "'"};
      o.spectrum.noise_counts = v;
    } else if (key == "seed") {
      if (!number || v < 0) return Error{"imon-emulator: seed must be >= 0, not '" + value + "'"};
      o.seed = static_cast<std::uint64_t>(v);
    } else if (key == "denied") {
      if (value != "0" && value != "1") return Error{"imon-emulator: denied must be 0 or 1"};
      o.permission_denied = value == "1";
    } else {
      return Error{"imon-emulator: unknown option '" + key + "' (pixels, rate, unplug, replug, amplitude_pm, noise, seed, denied)"};
    }
  }
  if (o.replug_at_s >= 0 && o.unplug_at_s >= 0 && o.replug_at_s <= o.unplug_at_s)
    return Error{"imon-emulator: replug must come after unplug"};
  return o;
}

}  // namespace palpation::hal
