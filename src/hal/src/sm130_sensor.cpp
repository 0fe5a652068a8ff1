// sm130 TCP interrogator behind hal::ForceSensor (hal/sm130_sensor.h).
#include <hal/sm130_sensor.h>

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

double DeviceClockMapper::map(double device_s, double receive_s) {
  const double candidate = receive_s - device_s;
  if (!have_) {
    have_ = true;
    offset_ = candidate;
  } else {
    // Age the minimum upwards (a device clock slower than ours), then take the new minimum.
    offset_ += drift_ * std::max(0.0, receive_s - last_receive_s_);
    offset_ = std::min(offset_, candidate);
  }
  last_receive_s_ = receive_s;
  return device_s + offset_;
}

namespace {

using Steady = std::chrono::steady_clock;

constexpr std::uint64_t kRestartWindow = 100'000;  // a serial this far behind: the interrogator restarted
constexpr double kCatchUpS = 5.0;                  // longest skip of the instrument's backlog at open()
const std::string kGetData = "#GET_DATA\n";

std::string seconds_text(double s) {
  std::string t = std::to_string(s);
  while (t.size() > 1 && t.back() == '0') t.pop_back();
  if (!t.empty() && t.back() == '.') t.pop_back();
  return t;
}

}  // namespace

struct Sm130ForceSensor::Impl {
  Sm130Options o;
  std::shared_ptr<const Clock> clock;
  TransportFactory factory;
  std::string name;

  mutable std::mutex m;
  std::condition_variable cv;
  std::deque<ForceSample> queue;
  Sm130Stats stats;
  FbgCalibration cal;
  std::uint64_t cal_version = 0;
  WavelengthTare tare;  // tare(): the next samples' mean becomes the rest wavelengths
  bool open = false;
  std::string identity;

  std::thread worker;
  std::atomic<bool> stop{false};

  // Worker-only state.
  std::unique_ptr<ByteTransport> t;
  sm130::FrameReader reader{sm130::DecodeOptions{}.max_payload_bytes};
  std::uint64_t reader_garbage_seen = 0, reader_garbage_bytes_seen = 0, reader_oversized_seen = 0;
  sm130::SerialUnwrapper unwrap;
  bool have_last = false;
  std::uint64_t last_device_serial = 0;
  std::uint64_t serial_base = 0;
  DeviceClockMapper clock_map;
  // After open(): samples the instrument buffered before we came are not this session's (their
  // receive times would also compress their timestamps); skipped until the first repeat says we
  // are level with it, for at most kCatchUpS.
  bool catching_up = false;
  Steady::time_point catch_up_until{};
  FbgCalibration worker_cal;
  std::uint64_t worker_cal_version = ~0ull;

  void note_problem(const std::string& p) {
    std::lock_guard<std::mutex> lock(m);
    stats.last_problem = p;
  }

  bool sleep_unless_stopped(double s) {
    const auto end = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(s));
    while (!stop.load()) {
      const auto now = Steady::now();
      if (now >= end) return true;
      std::this_thread::sleep_for(std::min<Steady::duration>(end - now, std::chrono::milliseconds(5)));
    }
    return false;
  }

  // One whole reply: the identity string for #IDN?.
  Result<std::vector<std::uint8_t>> read_reply(double timeout_s) {
    using R = Result<std::vector<std::uint8_t>>;
    const auto deadline = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(timeout_s));
    std::vector<std::uint8_t> payload;
    std::uint8_t buf[4096];
    while (!reader.next(payload)) {
      const double left = std::chrono::duration<double>(deadline - Steady::now()).count();
      if (left <= 0) return R::failure("no reply within " + seconds_text(timeout_s) + " s");
      auto n = t->read_some(buf, sizeof buf, left);
      if (!n) return R::failure(n.error());
      reader.append(buf, *n);
    }
    return payload;
  }

  Status connect_and_identify() {
    t = factory ? factory() : nullptr;
    if (!t) return Status::failure("no transport");
    reader.clear();
    if (Status s = t->connect(o.host, o.port, o.connect_timeout_s); !s) return s;
    const std::string idn = "#IDN?\n";
    if (Status s = t->write_all(reinterpret_cast<const std::uint8_t*>(idn.data()), idn.size(), o.connect_timeout_s); !s)
      return Status::failure("#IDN?: " + s.error());
    auto reply = read_reply(o.connect_timeout_s);
    if (!reply) {
      t->close();
      return Status::failure("#IDN?: " + reply.error());
    }
    std::string text(reply->begin(), reply->end());
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == '\0')) text.pop_back();
    for (char& c : text)
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
    std::lock_guard<std::mutex> lock(m);
    identity = text.substr(0, 200);
    ++stats.connects;
    stats.connected = true;
    return Status::success();
  }

  void sync_reader_counters() {
    std::lock_guard<std::mutex> lock(m);
    stats.garbage += reader.garbage_events() - reader_garbage_seen;
    stats.garbage_bytes += reader.garbage_bytes() - reader_garbage_bytes_seen;
    stats.oversized += reader.oversized() - reader_oversized_seen;
    reader_garbage_seen = reader.garbage_events();
    reader_garbage_bytes_seen = reader.garbage_bytes();
    reader_oversized_seen = reader.oversized();
  }

  void lose_link(const std::string& why) {
    if (t) t->close();
    std::lock_guard<std::mutex> lock(m);
    ++stats.link_losses;
    stats.connected = false;
    stats.last_problem = name + ": link lost: " + why;
    cv.notify_all();
  }

  // Returns true when the reply carried a new sample.
  bool handle_payload(const std::vector<std::uint8_t>& payload) {
    const sm130::Decoded d = sm130::decode_data(payload.data(), payload.size(), o.decode);
    const double receive_s = clock->now_s();
    std::lock_guard<std::mutex> lock(m);
    if (!d.ok()) {
      switch (d.refusal) {
        case sm130::Refusal::Truncated: ++stats.truncated; break;
        case sm130::Refusal::Oversized: ++stats.oversized; break;
        case sm130::Refusal::WrongChannelCount: ++stats.wrong_channel_count; break;
        case sm130::Refusal::BadWavelength: ++stats.bad_wavelength; break;
        case sm130::Refusal::DeviceError: ++stats.device_errors; break;
        default: ++stats.garbage; break;
      }
      stats.last_problem = name + ": refused reply: " + d.message;
      return false;
    }
    ++stats.replies;
    const std::uint64_t s = unwrap.unwrap(d.reply.header.serial);
    if (catching_up) {
      const bool level = (have_last && s <= last_device_serial) || Steady::now() >= catch_up_until;
      if (!level) {
        have_last = true;
        last_device_serial = s;
        ++stats.stale_skipped;
        return true;  // ask again at once
      }
      catching_up = false;
    }
    if (have_last && s <= last_device_serial) {
      if (last_device_serial - s < kRestartWindow) {
        ++stats.repeats;
        return false;
      }
      // The interrogator restarted its count: continue our serials after the last one delivered.
      serial_base += last_device_serial + 1 - s;
    } else if (have_last && s > last_device_serial + 1) {
      stats.gaps += s - last_device_serial - 1;
    }
    have_last = true;
    last_device_serial = s;

    ForceSample out;
    out.serial = s + serial_base;
    out.time_s = clock_map.map(d.reply.header.timestamp_s_total(), receive_s);
    out.wavelength_nm = d.reply.wavelength_nm;
    if (tare.add(out.wavelength_nm, cal)) ++cal_version;
    if (worker_cal_version != cal_version) {
      worker_cal = cal;
      worker_cal_version = cal_version;
    }
    if (o.calibrated) {
      apply_force_model(worker_cal, out);
    } else {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      out.fx_n = out.fy_n = out.f_n = nan;
      out.force_valid = false;
    }
    out.out_of_range = d.reply.at_window_edge || (out.force_valid && out.f_n > o.max_force_n);
    if (out.out_of_range) ++stats.out_of_range;
    if (out.force_valid && out.f_n > o.safety_max_n) ++stats.over_safety_max;
    if (queue.size() >= std::max<std::size_t>(1, o.queue_capacity)) {
      queue.pop_front();
      ++stats.queue_overflow;
    }
    queue.push_back(out);
    ++stats.samples;
    cv.notify_all();
    return true;
  }

  void run() {
    double backoff = o.backoff_initial_s;
    auto last_valid = Steady::now();
    std::vector<std::uint8_t> payload;
    std::uint8_t buf[16384];
    while (!stop.load()) {
      if (!t || !t->connected()) {
        if (!sleep_unless_stopped(backoff)) break;
        backoff = std::min(o.backoff_max_s, backoff * 2.0);
        if (Status s = connect_and_identify(); !s) {
          note_problem(name + ": reconnecting: " + s.error());
          continue;
        }
        backoff = o.backoff_initial_s;
        last_valid = Steady::now();
      }
      if (Status s = t->write_all(reinterpret_cast<const std::uint8_t*>(kGetData.data()), kGetData.size(), o.reply_timeout_s); !s) {
        lose_link("#GET_DATA: " + s.error());
        continue;
      }
      // Wait for the reply; take every whole reply that is there (late replies of earlier requests too).
      const auto deadline = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(o.reply_timeout_s));
      bool got_reply = false, got_new = false, broken = false;
      while (!stop.load()) {
        while (reader.next(payload)) {
          got_reply = true;
          last_valid = Steady::now();  // any whole reply proves the link alive
          if (handle_payload(payload)) got_new = true;
        }
        sync_reader_counters();
        if (got_reply) break;
        const double left = std::chrono::duration<double>(deadline - Steady::now()).count();
        if (left <= 0) break;
        auto n = t->read_some(buf, sizeof buf, std::min(left, 0.02));
        if (!n) {
          lose_link(n.error());
          broken = true;
          break;
        }
        reader.append(buf, *n);
      }
      if (broken || stop.load()) continue;
      if (!got_reply && reader.buffered() > 0) {
        // An unfinished reply that will not finish: drop it and ask again (resynchronisation).
        reader.clear();
        std::lock_guard<std::mutex> lock(m);
        ++stats.truncated;
        stats.last_problem = name + ": incomplete reply dropped";
      }
      const double silent = std::chrono::duration<double>(Steady::now() - last_valid).count();
      if (silent > o.dead_link_s) {
        lose_link("no valid reply for " + seconds_text(o.dead_link_s) + " s");
        continue;
      }
      if (!got_new) sleep_unless_stopped(o.poll_interval_s);
    }
    if (t) t->close();
    std::lock_guard<std::mutex> lock(m);
    stats.connected = false;
  }
};

Sm130ForceSensor::Sm130ForceSensor(Sm130Options options, std::shared_ptr<const Clock> clock, TransportFactory transport)
    : impl_(std::make_unique<Impl>()) {
  impl_->o = std::move(options);
  impl_->clock = std::move(clock);
  impl_->factory = std::move(transport);
  impl_->name = "sm130://" + impl_->o.host + ":" + std::to_string(impl_->o.port);
  impl_->cal = impl_->o.calibration;
  impl_->reader = sm130::FrameReader(impl_->o.decode.max_payload_bytes);
}

Sm130ForceSensor::~Sm130ForceSensor() { close(); }

Status Sm130ForceSensor::open() {
  Impl& i = *impl_;
  if (is_open()) return Status::success();
  if (!i.clock) return Status::failure(i.name + ": no clock");
  if (i.o.port < 1 || i.o.port > 65535) return Status::failure(i.name + ": port must be 1-65535");
  if (Status s = i.connect_and_identify(); !s) return Status::failure(i.name + ": " + s.error());
  i.stop = false;
  i.have_last = false;
  i.catching_up = true;
  i.catch_up_until = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(kCatchUpS));
  i.unwrap.reset();
  i.clock_map.reset();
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
        i.lose_link(std::string("worker stopped: ") + e.what());
      } catch (...) {
        i.lose_link("worker stopped");
      }
    });
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(i.m);
    i.open = false;
    return Status::failure(i.name + ": cannot start the reader thread: " + e.what());
  }
  return Status::success();
}

Result<std::vector<ForceSample>> Sm130ForceSensor::read(double timeout_s) {
  using R = Result<std::vector<ForceSample>>;
  Impl& i = *impl_;
  std::unique_lock<std::mutex> lock(i.m);
  if (!i.open) return R::failure(i.name + ": force sensor not open");
  const double t = std::isfinite(timeout_s) ? std::clamp(timeout_s, 0.0, 3600.0) : 0.0;
  const auto deadline = Steady::now() + std::chrono::duration_cast<Steady::duration>(std::chrono::duration<double>(t));
  i.cv.wait_until(lock, deadline, [&] { return !i.queue.empty() || !i.open; });
  if (i.queue.empty()) {
    if (!i.stats.connected)
      return R::failure(i.stats.last_problem.empty() ? i.name + ": link down, reconnecting" : i.stats.last_problem);
    return R::failure(i.name + ": timeout after " + seconds_text(t) + " s waiting for force samples");
  }
  std::vector<ForceSample> out(std::make_move_iterator(i.queue.begin()), std::make_move_iterator(i.queue.end()));
  i.queue.clear();
  return out;
}

void Sm130ForceSensor::close() {
  Impl& i = *impl_;
  i.stop = true;
  if (i.worker.joinable()) i.worker.join();
  if (i.t) i.t->close();
  std::lock_guard<std::mutex> lock(i.m);
  i.open = false;
  i.stats.connected = false;
  i.cv.notify_all();
}

bool Sm130ForceSensor::is_open() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->open;
}

ForceSensorInfo Sm130ForceSensor::info() const {
  ForceSensorInfo info;
  info.name = impl_->name;
  info.rate_hz = impl_->o.nominal_rate_hz;
  return info;
}

Status Sm130ForceSensor::tare(int samples) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->tare.start(samples);
  return Status::success();
}

bool Sm130ForceSensor::tare_pending() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->tare.pending();
}

FbgCalibration Sm130ForceSensor::calibration() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->cal;
}

Sm130Stats Sm130ForceSensor::stats() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->stats;
}

std::string Sm130ForceSensor::identity() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  return impl_->identity;
}

}  // namespace palpation::hal
