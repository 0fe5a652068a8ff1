// I-MON USB spectrometer behind hal::ForceSensor (hal/imon_sensor.h).
#include <hal/imon_sensor.h>

#include "device_time.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <thread>

namespace palpation::hal {

namespace {

using Steady = std::chrono::steady_clock;

// Why an exchange failed: the port (with its fault), or the device's answer.
struct ExchangeError {
  bool port = false;          // the port failed (unplug, I/O): reopen
  UsbFault fault = UsbFault::None;
  bool nak = false;
  bool timeout = false;       // nothing in time
  bool incomplete = false;    // part of an answer, never finished
  std::string message;
};

}  // namespace

struct ImonForceSensor::Impl {
  ImonOptions o;
  std::shared_ptr<const Clock> clock;
  std::unique_ptr<SerialPort> port;

  mutable std::mutex m;
  std::condition_variable cv;
  std::deque<ForceSample> queue;
  ImonStats stats;
  ImonIdentity ident;
  FbgCalibration cal;
  std::uint64_t cal_version = 0;
  WavelengthTare tare;
  bool open = false;

  std::thread worker;
  std::atomic<bool> stop{false};

  // Worker-only state (and open() before the worker starts).
  imon::ReplyReader reader;
  std::uint64_t seen_garbage = 0, seen_garbage_bytes = 0, seen_oversized = 0;
  std::uint64_t next_serial = 0;
  bool unplug_reported = false;
  FbgCalibration worker_cal;
  std::uint64_t worker_cal_version = ~0ull;

  void sync_reader() {
    std::lock_guard<std::mutex> lock(m);
    stats.garbage += reader.garbage_events() - seen_garbage;
    stats.garbage_bytes += reader.garbage_bytes() - seen_garbage_bytes;
    stats.oversized += reader.oversized() - seen_oversized;
    seen_garbage = reader.garbage_events();
    seen_garbage_bytes = reader.garbage_bytes();
    seen_oversized = reader.oversized();
  }

  bool sleep_unless_stopped(double s) {
    const auto end = steady_deadline_after(s);
    while (!stop.load()) {
      const auto now = Steady::now();
      if (now >= end) return true;
      std::this_thread::sleep_for(std::min<Steady::duration>(end - now, std::chrono::milliseconds(5)));
    }
    return false;
  }

  // Waits for the next reply of the kind expected (the command, if any, already sent).
  bool await(imon::Expect what, double timeout_s, imon::Reply& reply, ExchangeError& err) {
    reader.expect(what);
    const auto deadline = steady_deadline_after(timeout_s);
    std::uint8_t buf[8192];
    for (;;) {
      const bool got = reader.next(reply);
      sync_reader();
      if (got) {
        if (reply.kind == imon::ReplyKind::Nak) {
          err = ExchangeError{false, UsbFault::None, true, false, false, "NAK"};
          return false;
        }
        return true;
      }
      const double left = std::chrono::duration<double>(deadline - Steady::now()).count();
      if (left <= 0 || stop.load()) {
        const bool partial = reader.buffered() > 0;
        reader.clear();  // resynchronise: whatever half answer there is will not finish
        err = ExchangeError{false, UsbFault::None, false, !partial, partial,
                            partial ? "answer incomplete after " + std::to_string(static_cast<int>(timeout_s * 1000)) + " ms"
                                    : "no answer within " + std::to_string(static_cast<int>(timeout_s * 1000)) + " ms"};
        return false;
      }
      auto n = port->read_some(buf, sizeof buf, std::min(left, 0.02));
      if (!n.ok()) {
        err = ExchangeError{true, n.error.fault, false, false, false, n.error.message};
        return false;
      }
      reader.append(buf, *n.value);
    }
  }

  bool send(const std::string& bytes, ExchangeError& err) {
    auto w = port->write_all(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), o.reply_timeout_s);
    if (!w.ok()) {
      err = ExchangeError{true, w.error.fault, false, false, false, w.error.message};
      return false;
    }
    return true;
  }

  bool query(const char* text, std::string& answer, ExchangeError& err) {
    imon::Reply r;
    if (!send(imon::encode_command(text), err)) return false;
    if (!await(imon::Expect::Text, o.reply_timeout_s * 5, r, err)) {
      err.message = std::string(text) + ": " + err.message;
      return false;
    }
    answer = r.text;
    return true;
  }

  // Opens the port and runs the identification exchange. On failure the port is closed.
  UsbResult<bool> connect() {
    using R = UsbResult<bool>;
    auto op = port->open();
    if (!op.ok()) return op;
    reader.set_options(imon::ReaderOptions{512, 256});
    ImonIdentity id;
    std::string pixels, range, coeffs;
    ExchangeError err;
    auto fail = [&](UsbFault f, const std::string& why) {
      port->close();
      return R::failure(f, why);
    };
    if (!query(imon::command::kIdentify, id.idn, err) || !query(imon::command::kPixels, pixels, err) ||
        !query(imon::command::kSerial, id.serial, err) || !query(imon::command::kWavelengthRange, range, err) ||
        !query(imon::command::kFitCoefficients, coeffs, err))
      return fail(err.port ? err.fault : UsbFault::Other, err.message);
    auto px = imon::parse_pixel_count(pixels);
    if (!px) return fail(UsbFault::Other, px.error());
    auto rg = imon::parse_wavelength_range(range);
    if (!rg) return fail(UsbFault::Other, rg.error());
    auto cf = imon::parse_coefficients(coeffs);
    if (!cf) return fail(UsbFault::Other, cf.error());
    id.pixels = *px;
    id.range_nm = *rg;
    id.polynomial.c = *cf;
    if (Status s = imon::check_polynomial(id.polynomial, id.pixels); !s) return fail(UsbFault::Other, s.error());
    // The polynomial and the reported range must agree (a wrong coefficient order would not).
    if (std::abs(id.polynomial.at(0.0) - id.range_nm[0]) > 2.0 || std::abs(id.polynomial.at(id.pixels - 1.0) - id.range_nm[1]) > 2.0)
      return fail(UsbFault::Other, "wavelength polynomial (" + std::to_string(id.polynomial.at(0.0)) + "-" +
                                       std::to_string(id.polynomial.at(id.pixels - 1.0)) + " nm) disagrees with *CONFigure:WRANge? '" +
                                       imon::printable(range) + "'");
    if (Status w = imon::check_windows(o.peaks, id.polynomial, id.pixels); !w) return fail(UsbFault::Other, w.error());
    id.idn = imon::printable(id.idn, 200);
    id.serial = imon::printable(id.serial, 64);
    reader.set_options(imon::ReaderOptions{id.pixels, 256});
    seen_garbage = seen_garbage_bytes = seen_oversized = 0;
    std::lock_guard<std::mutex> lock(m);
    ident = id;
    stats.connected = true;
    return R::success(true);
  }

  void lose_port(const ExchangeError& e) {
    port->close();
    std::lock_guard<std::mutex> lock(m);
    stats.connected = false;
    if (e.fault == UsbFault::NoDevice) {
      if (!unplug_reported) {
        unplug_reported = true;
        ++stats.unplugs;
        stats.last_problem = o.name + ": device unplugged; waiting for it to return";
      }
    } else {
      stats.last_problem = o.name + ": " + e.message;
    }
    cv.notify_all();
  }

  void note_open_failure(const UsbError& e) {
    std::lock_guard<std::mutex> lock(m);
    stats.connected = false;
    if (e.fault == UsbFault::Access) ++stats.permission_errors;
    // While it is unplugged, "not found" is expected: the unplug was reported once already.
    if (unplug_reported && (e.fault == UsbFault::NotFound || e.fault == UsbFault::NoDevice)) return;
    stats.last_problem = o.name + ": " + e.message;
  }

  void deliver(const imon::Reply& spectrum, double time_s) {
    const std::uint64_t serial = next_serial++;
    const auto fit = imon::find_fbg_peaks(spectrum.counts, ident.polynomial, o.peaks);
    std::lock_guard<std::mutex> lock(m);
    ++stats.spectra;
    if (!fit.ok) {
      ++stats.peak_refused;
      stats.last_problem = o.name + ": spectrum refused: " + fit.message;
      return;
    }
    ForceSample out;
    out.serial = serial;
    out.time_s = time_s;
    out.wavelength_nm = fit.wavelength_nm;
    if (tare.add(out.wavelength_nm, cal)) ++cal_version;
    if (worker_cal_version != cal_version) {
      worker_cal = cal;
      worker_cal_version = cal_version;
    }
    if (o.calibrated) {
      apply_force_model(worker_cal, out);
    } else {
      out.fx_n = out.fy_n = out.f_n = std::numeric_limits<double>::quiet_NaN();
      out.force_valid = false;
    }
    if (fit.saturated) ++stats.saturated;
    out.out_of_range = fit.saturated || fit.at_window_edge || (out.force_valid && out.f_n > o.max_force_n);
    if (out.out_of_range) ++stats.out_of_range;
    if (out.force_valid && out.f_n > o.safety_max_n) ++stats.over_safety_max;
    if (queue.size() >= std::max<std::size_t>(1, o.queue_capacity)) {
      queue.pop_front();
      ++stats.queue_overflow;
    }
    queue.push_back(out);
    ++stats.samples;
    cv.notify_all();
  }

  void count(const ExchangeError& e) {
    std::lock_guard<std::mutex> lock(m);
    if (e.nak) ++stats.naks;
    else if (e.incomplete) ++stats.truncated;
    else if (e.timeout) ++stats.timeouts;
    stats.last_problem = o.name + ": " + e.message;
  }

  void run() {
    double backoff = o.backoff_initial_s;
    auto last_spectrum = Steady::now();
    const double exposure_s = o.exposure_us * 1e-6;
    imon::Reply r;
    while (!stop.load()) {
      if (!port->is_open()) {
        if (!sleep_unless_stopped(backoff)) break;
        backoff = std::min(o.backoff_max_s, backoff * 2.0);
        auto c = connect();
        if (!c.ok()) {
          note_open_failure(c.error);
          continue;
        }
        backoff = o.backoff_initial_s;
        last_spectrum = Steady::now();
        std::lock_guard<std::mutex> lock(m);
        ++stats.reopens;
        unplug_reported = false;
        stats.last_problem.clear();
      }
      ExchangeError err;
      // One measurement: MEASure -> ACK, BELL, READ -> spectrum.
      bool ok = send(imon::measure_command(o.exposure_us), err) && await(imon::Expect::Ack, o.reply_timeout_s, r, err) &&
                await(imon::Expect::Bell, exposure_s + o.bell_timeout_s, r, err);
      const double done_s = clock->now_s() - 0.5 * exposure_s;  // mid-exposure, on the session clock
      ok = ok && send(imon::encode_command(imon::command::kReadSpectrum), err) &&
           await(imon::Expect::Spectrum, o.reply_timeout_s, r, err);
      if (ok) {
        deliver(r, done_s);
        last_spectrum = Steady::now();
        continue;
      }
      if (stop.load()) break;
      if (err.port) {
        lose_port(err);
        continue;
      }
      count(err);
      if (std::chrono::duration<double>(Steady::now() - last_spectrum).count() > o.dead_link_s) {
        lose_port(ExchangeError{true, UsbFault::Timeout, false, false, false,
                                "no spectrum for " + std::to_string(static_cast<int>(o.dead_link_s * 1000)) + " ms: reopening"});
      }
    }
    port->close();
    std::lock_guard<std::mutex> lock(m);
    stats.connected = false;
  }
};

ImonForceSensor::ImonForceSensor(ImonOptions options, std::shared_ptr<const Clock> clock, std::unique_ptr<SerialPort> port)
    : impl_(std::make_unique<Impl>()) {
  impl_->o = std::move(options);
  impl_->clock = std::move(clock);
  impl_->port = std::move(port);
  impl_->cal = impl_->o.calibration;
}

ImonForceSensor::~ImonForceSensor() { close(); }

Status ImonForceSensor::open() {
  Impl& i = *impl_;
  if (is_open()) return Status::success();
  if (!i.clock) return Status::failure(i.o.name + ": no clock");
  if (!i.port) return Status::failure(i.o.name + ": no port");
  auto c = i.connect();
  if (!c.ok()) {
    i.note_open_failure(c.error);
    return Status::failure(i.o.name + ": " + c.error.message);
  }
  i.stop = false;
  {
    std::lock_guard<std::mutex> lock(i.m);
    i.queue.clear();
    i.open = true;
  }
  try {
    i.worker = std::thread([&i] {
      try {
        i.run();
      } catch (const std::exception& e) {
        i.lose_port(ExchangeError{true, UsbFault::Other, false, false, false, std::string("worker stopped: ") + e.what()});
      } catch (...) {
        i.lose_port(ExchangeError{true, UsbFault::Other, false, false, false, "worker stopped"});
      }
    });
  } catch (const std::exception& e) {
    i.port->close();
    std::lock_guard<std::mutex> lock(i.m);
    i.open = false;
    return Status::failure(i.o.name + ": cannot start the reader thread: " + e.what());
  }
  return Status::success();
}

Result<std::vector<ForceSample>> ImonForceSensor::read(double timeout_s) {
  using R = Result<std::vector<ForceSample>>;
  Impl& i = *impl_;
  std::unique_lock<std::mutex> lock(i.m);
  if (!i.open) return R::failure(i.o.name + ": force sensor not open");
  const double t = std::isfinite(timeout_s) ? std::clamp(timeout_s, 0.0, 3600.0) : 0.0;
  i.cv.wait_until(lock, steady_deadline_after(t), [&] { return !i.queue.empty() || !i.open; });
  if (i.queue.empty()) {
    if (!i.stats.connected)
      return R::failure(i.stats.last_problem.empty() ? i.o.name + ": device not connected, retrying" : i.stats.last_problem);
    return R::failure(i.o.name + ": timeout after " + std::to_string(static_cast<int>(t * 1000)) + " ms waiting for spectra");
  }
  std::vector<ForceSample> out(std::make_move_iterator(i.queue.begin()), std::make_move_iterator(i.queue.end()));
  i.queue.clear();
  return out;
}

void ImonForceSensor::close() {
  Impl& i = *impl_;
  i.stop = true;
  if (i.worker.joinable()) i.worker.join();
  if (i.port) i.port->close();
  std::lock_guard<std::mutex> lock(i.m);
  i.open = false;
  i.stats.connected = false;
  i.cv.notify_all();
}

bool ImonForceSensor::is_open() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->open;
}

ForceSensorInfo ImonForceSensor::info() const {
  ForceSensorInfo info;
  info.name = impl_->o.name;
  info.rate_hz = impl_->o.nominal_rate_hz;
  return info;
}

Status ImonForceSensor::tare(int samples) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->tare.start(samples);
  return Status::success();
}

bool ImonForceSensor::tare_pending() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->tare.pending();
}

FbgCalibration ImonForceSensor::calibration() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->cal;
}

ImonStats ImonForceSensor::stats() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->stats;
}

ImonIdentity ImonForceSensor::identity() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->ident;
}

}  // namespace palpation::hal
