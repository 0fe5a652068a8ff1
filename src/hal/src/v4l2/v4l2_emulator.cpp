// The kernel-like V4L2 emulator (hal/v4l2_emulator.h). Behaviour after the kernel's V4L2 UAPI
// documentation (ioctl error codes, buffer life cycle, events) and videobuf2's rules (a queue is
// owned by the handle that allocated it; formats cannot change while buffers exist).
#include <hal/v4l2_emulator.h>

#include "../device_time.h"

#include <core/numbers.h>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <deque>
#include <limits>
#include <locale>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

namespace palpation::hal {
namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();
constexpr int kStampRows = 16;
constexpr int kStampBlock = 8;
constexpr int kStampBits = 20;  // 16 bits frame number, 4 bits mode
constexpr int kShiftPerFrame = 4;

double real_monotonic_s() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

SysResult ok(long v = 0) { return SysResult{v, 0}; }
SysResult err(int e) { return SysResult{-1, e}; }

void copy_text(unsigned char* dst, std::size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::memcpy(dst, s.data(), std::min(n - 1, s.size()));
}

int bpp_of(std::uint32_t f) { return f == V4L2_PIX_FMT_YUYV ? 2 : 3; }
bool is_raw(std::uint32_t f) { return f == V4L2_PIX_FMT_BGR24 || f == V4L2_PIX_FMT_RGB24 || f == V4L2_PIX_FMT_YUYV; }

const char* describe(std::uint32_t f) {
  switch (f) {
    case V4L2_PIX_FMT_YUYV: return "YUYV 4:2:2";
    case V4L2_PIX_FMT_MJPEG: return "Motion-JPEG";
    case V4L2_PIX_FMT_BGR24: return "24-bit BGR 8-8-8";
    case V4L2_PIX_FMT_RGB24: return "24-bit RGB 8-8-8";
    case V4L2_PIX_FMT_NV12: return "Y/UV 4:2:0";
    default: return "unknown";
  }
}

// Colour bars (75 %): white, yellow, cyan, green, magenta, red, blue, black (BGR).
const cv::Vec3b kBars[8] = {{191, 191, 191}, {0, 191, 191}, {191, 191, 0}, {0, 191, 0},
                            {191, 0, 191},   {0, 0, 191},   {191, 0, 0},   {16, 16, 16}};

cv::Vec3b bar_colour(int x, int width, int mode) {
  const int bar = (x % width) * 8 / width;
  return kBars[(bar + mode) % 8];
}

bool stamp_bit(std::int64_t frame, int mode, int i) {
  const std::uint32_t f = static_cast<std::uint32_t>(frame) & 0xffffu;
  return i < 16 ? ((f >> i) & 1u) != 0 : ((static_cast<std::uint32_t>(mode) >> (i - 16)) & 1u) != 0;
}

// BT.601 limited range, the inverse of what OpenCV's YUV -> BGR conversions assume.
void bgr_to_yuv(const cv::Vec3b& p, double& y, double& u, double& v) {
  const double b = p[0], g = p[1], r = p[2];
  y = 16.0 + 0.257 * r + 0.504 * g + 0.098 * b;
  u = 128.0 - 0.148 * r - 0.291 * g + 0.439 * b;
  v = 128.0 + 0.439 * r - 0.368 * g - 0.071 * b;
}

std::uint8_t clamp8(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

}  // namespace

void render_test_pattern(cv::Mat& bgr, int width, int height, std::int64_t frame, int mode) {
  bgr.create(height, width, CV_8UC3);
  const int shift = static_cast<int>((frame * kShiftPerFrame) % width);
  for (int y = 0; y < height; ++y) {
    auto* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < width; ++x) {
      if (y < kStampRows) {
        const int i = x / kStampBlock;
        row[x] = i < kStampBits ? (stamp_bit(frame, mode, i) ? cv::Vec3b(235, 235, 235) : cv::Vec3b(16, 16, 16))
                                : cv::Vec3b(128, 128, 128);
      } else {
        row[x] = bar_colour(x + shift, width, mode);
      }
    }
  }
}

PatternStamp read_test_pattern(const cv::Mat& bgr) {
  PatternStamp s;
  if (bgr.empty() || bgr.type() != CV_8UC3 || bgr.cols < kStampBits * kStampBlock || bgr.rows < kStampRows) return s;
  std::uint32_t f = 0, m = 0;
  for (int i = 0; i < kStampBits; ++i) {
    const cv::Vec3b p = bgr.at<cv::Vec3b>(kStampRows / 2, i * kStampBlock + kStampBlock / 2);
    const int grey = (p[0] + p[1] + p[2]) / 3;
    if (grey > 80 && grey < 170) return s;  // not a clean bit
    const bool one = grey >= 170;
    if (i < 16) f |= (one ? 1u : 0u) << i;
    else m |= (one ? 1u : 0u) << (i - 16);
  }
  s.ok = true;
  s.frame = f;
  s.mode = static_cast<int>(m);
  return s;
}

// ---------------------------------------------------------------------------------------------

struct V4l2Emulator::Impl {
  struct Buffer {
    std::shared_ptr<std::vector<std::uint8_t>> mem;
    std::uint32_t offset = 0;
    enum class St { Dequeued, Queued, Done } st = St::Dequeued;
    int mapped = 0;
    v4l2_buffer meta{};
  };
  struct Device {
    EmulatedGrabber g;
    int number = 0;
    int incarnation = 0;
    bool present = true;
    bool opened_once = false;
    double t0 = 0.0;  // first open: the script's origin and the source's frame grid
    // Script steps still to come (absolute times).
    double unplug_t = kNever, replug_t = kNever, mode_t = kNever, nosig_t = kNever, sig_t = kNever;
    bool no_signal = false;
    bool stream_error = false;
    // Format.
    std::uint32_t fourcc = 0;
    int w = 0, h = 0;
    int fps = 30;
    // Queue.
    int owner_fd = -1;
    std::vector<Buffer> bufs;
    std::deque<int> queued, done;
    bool streaming = false;
    std::int64_t next_k = 0;
    std::uint32_t seq = 0;
    int mode = 0;
    int old_left = 0;
    int eintr_left = 0, eagain_left = 0;
    EmulatorStats stats;
    // Pre-rendered pattern rows (2 x width, period width) in the format's bytes, per mode.
    std::map<std::pair<std::uint64_t, int>, std::vector<std::uint8_t>> strips;
  };
  struct Handle {
    Device* dev = nullptr;
    int incarnation = 0;
    bool nonblock = false;
    bool subscribed = false;
    std::deque<v4l2_event> events;
    std::uint32_t event_seq = 0;
  };
  struct Mapping {
    std::shared_ptr<std::vector<std::uint8_t>> mem;
    Device* dev = nullptr;
    int incarnation = 0;
    int index = 0;
  };

  std::shared_ptr<ManualClock> vclock;
  mutable std::mutex m;
  std::vector<std::unique_ptr<Device>> devices;
  std::map<int, Handle> handles;
  std::map<void*, Mapping> maps;
  int next_fd = 1000;
  int next_number = 0;

  double now() const { return vclock ? vclock->now_s() : real_monotonic_s(); }

  static std::string by_id_name(const Device& d) { return "usb-" + d.g.vendor_product + "_" + d.g.serial + "-video-index0"; }
  static std::string by_path_name(const Device& d) {
    // bus_info "usb-0000:00:14.0-3" -> "pci-0000:00:14.0-usb-0:3:1.0-video-index0"
    std::string b = d.g.bus_info.rfind("usb-", 0) == 0 ? d.g.bus_info.substr(4) : d.g.bus_info;
    const auto dash = b.rfind('-');
    const std::string pci = dash == std::string::npos ? b : b.substr(0, dash);
    const std::string port = dash == std::string::npos ? "1" : b.substr(dash + 1);
    return "pci-" + pci + "-usb-0:" + port + ":1.0-video-index0";
  }
  static std::string node(const Device& d) { return "/dev/video" + std::to_string(d.number); }

  Device* find_serial(const std::string& serial) {
    for (auto& d : devices)
      if (d->g.serial == serial) return d.get();
    return nullptr;
  }

  Device* find_path(const std::string& path) {
    for (auto& d : devices) {
      if (!d->present) continue;
      if (path == node(*d) || path == "/dev/v4l/by-id/" + by_id_name(*d) || path == "/dev/v4l/by-path/" + by_path_name(*d))
        return d.get();
    }
    return nullptr;
  }

  void reset_format(Device& d) {
    d.fourcc = d.g.formats.front();
    d.w = d.g.sizes.front().width;
    d.h = d.g.sizes.front().height;
    d.fps = d.g.rates.front();
  }

  std::uint32_t bytesperline(const Device& d) const { return is_raw(d.fourcc) ? static_cast<std::uint32_t>(d.w * bpp_of(d.fourcc)) : 0; }
  std::uint32_t sizeimage(const Device& d) const {
    return is_raw(d.fourcc) ? bytesperline(d) * static_cast<std::uint32_t>(d.h) : static_cast<std::uint32_t>(d.w * d.h * 2);
  }
  double need_bytes_s(const Device& d) const {
    const double per_frame = is_raw(d.fourcc) ? static_cast<double>(sizeimage(d)) : 0.5 * d.w * d.h;
    return per_frame * d.fps;
  }

  // ---- time ---------------------------------------------------------------------------------

  double frame_time(const Device& d, std::int64_t k) const { return d.t0 + static_cast<double>(k) / d.fps; }

  double next_script(const Device& d) const {
    return std::min({d.unplug_t, d.replug_t, d.mode_t, d.nosig_t, d.sig_t});
  }

  void kill_queue(Device& d) {
    d.streaming = false;
    d.queued.clear();
    d.done.clear();
    for (auto& b : d.bufs) b.st = Buffer::St::Dequeued;
  }

  void do_unplug(Device& d) {
    if (!d.present) return;
    d.present = false;
    kill_queue(d);
    d.bufs.clear();  // mapped memory lives on in the mappings until munmap
    d.owner_fd = -1;
  }

  void do_replug(Device& d) {
    if (d.present) return;
    d.present = true;
    ++d.incarnation;
    d.number = next_number++;  // a new node: the old one may still be held open
    reset_format(d);
    d.stream_error = false;
    d.streaming = false;
  }

  void do_mode_change(Device& d, double t) {
    ++d.mode;
    d.old_left = std::max(0, d.g.old_mode_frames);
    for (auto& [fd, h] : handles) {
      if (h.dev != &d || h.incarnation != d.incarnation || !h.subscribed) continue;
      v4l2_event ev{};
      ev.type = V4L2_EVENT_SOURCE_CHANGE;
      ev.u.src_change.changes = V4L2_EVENT_SRC_CH_RESOLUTION;
      ev.sequence = h.event_seq++;
      ev.timestamp.tv_sec = static_cast<time_t>(std::floor(t));
      ev.timestamp.tv_nsec = static_cast<long>((t - std::floor(t)) * 1e9);
      if (h.events.size() < 32) h.events.push_back(ev);
    }
  }

  void fill(Device& d, int index, std::int64_t k, int mode) {
    const double cpu0 = thread_cpu_s();
    Buffer& b = d.bufs[static_cast<std::size_t>(index)];
    auto& mem = *b.mem;
    std::uint32_t used = 0;
    if (is_raw(d.fourcc)) {
      const int bpp = bpp_of(d.fourcc);
      const std::uint64_t key = (static_cast<std::uint64_t>(d.fourcc) << 32) ^ (static_cast<std::uint64_t>(d.w) << 16) ^
                                static_cast<std::uint64_t>(d.h);
      auto& strip = d.strips[{key, mode}];
      const std::size_t strip_row = static_cast<std::size_t>(2 * d.w * bpp);
      if (strip.empty()) {
        strip.resize(strip_row);
        for (int x = 0; x < 2 * d.w; x += 2) {
          const cv::Vec3b p0 = bar_colour(x, d.w, mode), p1 = bar_colour(x + 1, d.w, mode);
          std::uint8_t* o = strip.data() + static_cast<std::size_t>(x * bpp);
          if (d.fourcc == V4L2_PIX_FMT_YUYV) {
            double y0, u0, v0, y1, u1, v1;
            bgr_to_yuv(p0, y0, u0, v0);
            bgr_to_yuv(p1, y1, u1, v1);
            o[0] = clamp8(y0);
            o[1] = clamp8(0.5 * (u0 + u1));
            o[2] = clamp8(y1);
            o[3] = clamp8(0.5 * (v0 + v1));
          } else {
            const bool rgb = d.fourcc == V4L2_PIX_FMT_RGB24;
            for (int j = 0; j < 2; ++j) {
              const cv::Vec3b p = j ? p1 : p0;
              o[3 * j + 0] = rgb ? p[2] : p[0];
              o[3 * j + 1] = p[1];
              o[3 * j + 2] = rgb ? p[0] : p[2];
            }
          }
        }
      }
      const int shift = static_cast<int>((k * kShiftPerFrame) % d.w);  // even: YUYV pairs stay whole
      const std::size_t row = static_cast<std::size_t>(d.w * bpp);
      for (int y = kStampRows; y < d.h; ++y)
        std::memcpy(mem.data() + static_cast<std::size_t>(y) * row, strip.data() + static_cast<std::size_t>(shift * bpp), row);
      for (int y = 0; y < kStampRows; ++y) {
        std::uint8_t* r = mem.data() + static_cast<std::size_t>(y) * row;
        for (int x = 0; x < d.w; x += 2) {
          const int i = x / kStampBlock;
          const std::uint8_t level = i < kStampBits ? (stamp_bit(k, mode, i) ? 235 : 16) : 128;
          if (d.fourcc == V4L2_PIX_FMT_YUYV) {
            // Grey levels as Y (limited range: 16..235 is black..white), no chroma.
            const std::uint8_t yv = clamp8(16.0 + 0.859 * level);  // Y of the grey BGR level
            r[2 * x + 0] = yv;
            r[2 * x + 1] = 128;
            r[2 * x + 2] = yv;
            r[2 * x + 3] = 128;
          } else {
            std::memset(r + 3 * x, level, 6);
          }
        }
      }
      used = sizeimage(d);
    } else {
      cv::Mat bgr;
      render_test_pattern(bgr, d.w, d.h, k, mode);
      std::vector<std::uint8_t> jpg;
      cv::imencode(".jpg", bgr, jpg, {cv::IMWRITE_JPEG_QUALITY, 90});
      used = static_cast<std::uint32_t>(std::min(jpg.size(), mem.size()));
      std::memcpy(mem.data(), jpg.data(), used);
    }
    b.meta.bytesused = used;
    d.stats.fill_cpu_s += thread_cpu_s() - cpu0;
  }

  void produce(Device& d, double t) {
    const std::int64_t k = d.next_k++;
    if (d.no_signal) {
      if (d.g.err_on_nosignal) d.stream_error = true;
      return;  // no frame, no sequence number
    }
    if (d.stream_error) return;
    const std::uint32_t seq = d.seq++;
    if (d.queued.empty()) {
      ++d.stats.frames_lost;
      return;
    }
    const int i = d.queued.front();
    d.queued.pop_front();
    int mode = d.mode;
    if (d.old_left > 0) {
      --d.old_left;
      mode = std::max(0, d.mode - 1);  // the old mode's frame
    }
    fill(d, i, k, mode);
    Buffer& b = d.bufs[static_cast<std::size_t>(i)];
    b.st = Buffer::St::Done;
    b.meta.sequence = seq;
    b.meta.timestamp.tv_sec = static_cast<time_t>(std::floor(t));
    b.meta.timestamp.tv_usec = static_cast<suseconds_t>(std::lround((t - std::floor(t)) * 1e6));
    if (b.meta.timestamp.tv_usec >= 1000000) {
      b.meta.timestamp.tv_sec += 1;
      b.meta.timestamp.tv_usec -= 1000000;
    }
    b.meta.flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
    b.meta.field = V4L2_FIELD_NONE;
    d.done.push_back(i);
    ++d.stats.frames_filled;
  }

  // Runs the script and the frames of `d` up to `now`.
  void advance(Device& d, double t_now) {
    if (!d.opened_once) return;
    t_now += 1e-9;  // a ManualClock counts whole nanoseconds: a frame due at t is due at round(t)
    for (int guard = 0; guard < 100000; ++guard) {
      const double ts = next_script(d);
      const double tf = d.streaming && d.present ? frame_time(d, d.next_k) : kNever;
      const double t = std::min(ts, tf);
      if (!(t <= t_now)) break;
      if (ts <= tf) {
        if (ts == d.unplug_t) {
          d.unplug_t = kNever;
          do_unplug(d);
        } else if (ts == d.replug_t) {
          d.replug_t = kNever;
          do_replug(d);
        } else if (ts == d.mode_t) {
          d.mode_t = kNever;
          if (d.present) do_mode_change(d, ts);
        } else if (ts == d.nosig_t) {
          d.nosig_t = kNever;
          d.no_signal = true;
        } else {
          d.sig_t = kNever;
          d.no_signal = false;
        }
      } else {
        produce(d, tf);
      }
    }
  }

  void advance_all(double t_now) {
    for (auto& d : devices) advance(*d, t_now);
  }

  // The handle's device if it is still the one it opened; else ENODEV / EBADF.
  SysResult check(int fd, Handle*& h, Device*& d) {
    auto it = handles.find(fd);
    if (it == handles.end()) return err(EBADF);
    h = &it->second;
    d = h->dev;
    advance(*d, now());
    if (!d->present || h->incarnation != d->incarnation) return err(ENODEV);
    return ok();
  }

  bool owner_ok(const Device& d, int fd) const { return d.owner_fd == -1 || d.owner_fd == fd; }

  short revents(int fd, const Handle& h, const Device& d) const {
    if (!d.present || h.incarnation != d.incarnation) return POLLERR | POLLHUP;
    short r = 0;
    if (!h.events.empty()) r |= POLLPRI;
    if (d.owner_fd == fd) {
      if (!d.streaming || d.stream_error) r |= POLLERR;
      else if (!d.done.empty()) r |= POLLIN | POLLRDNORM;
    } else if (d.owner_fd != -1) {
      r |= POLLERR;  // vb2: not the queue's owner
    } else {
      r |= POLLERR;  // not streaming
    }
    return r;
  }

  double next_event_time(const Handle& h, const Device& d) const {
    double t = next_script(d);
    if (d.present && h.incarnation == d.incarnation && d.streaming) t = std::min(t, frame_time(d, d.next_k));
    return t;
  }

  SysResult ioctl_locked(int fd, unsigned long request, void* arg);
};

V4l2Emulator::V4l2Emulator(std::shared_ptr<ManualClock> virtual_clock) : impl_(std::make_unique<Impl>()) {
  impl_->vclock = std::move(virtual_clock);
}

V4l2Emulator::~V4l2Emulator() = default;

std::string V4l2Emulator::add(EmulatedGrabber g) {
  std::lock_guard<std::mutex> l(impl_->m);
  if (g.formats.empty()) g.formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
  if (g.sizes.empty()) g.sizes = {{640, 480}};
  if (g.rates.empty()) g.rates = {30};
  auto d = std::make_unique<Impl::Device>();
  d->g = std::move(g);
  d->number = impl_->next_number++;
  d->eintr_left = d->g.eintr_polls;
  d->eagain_left = d->g.eagain_dqbufs;
  impl_->reset_format(*d);
  const std::string path = Impl::node(*d);
  impl_->devices.push_back(std::move(d));
  return path;
}

void V4l2Emulator::unplug(const std::string& serial) {
  std::lock_guard<std::mutex> l(impl_->m);
  if (auto* d = impl_->find_serial(serial)) {
    impl_->advance(*d, impl_->now());
    impl_->do_unplug(*d);
  }
}

void V4l2Emulator::replug(const std::string& serial) {
  std::lock_guard<std::mutex> l(impl_->m);
  if (auto* d = impl_->find_serial(serial)) impl_->do_replug(*d);
}

void V4l2Emulator::change_mode(const std::string& serial) {
  std::lock_guard<std::mutex> l(impl_->m);
  if (auto* d = impl_->find_serial(serial)) {
    impl_->advance(*d, impl_->now());
    impl_->do_mode_change(*d, impl_->now());
  }
}

EmulatorStats V4l2Emulator::stats(const std::string& serial) const {
  std::lock_guard<std::mutex> l(impl_->m);
  for (const auto& d : impl_->devices)
    if (d->g.serial == serial) return d->stats;
  return {};
}

EmulatorStats V4l2Emulator::total_stats() const {
  std::lock_guard<std::mutex> l(impl_->m);
  EmulatorStats t;
  for (const auto& d : impl_->devices) {
    t.frames_filled += d->stats.frames_filled;
    t.frames_lost += d->stats.frames_lost;
    t.fill_cpu_s += d->stats.fill_cpu_s;
  }
  return t;
}

double V4l2Emulator::monotonic_now_s() { return impl_->now(); }

SysResult V4l2Emulator::open(const std::string& path, int flags) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  i.advance_all(i.now());
  Impl::Device* d = i.find_path(path);
  if (!d) return err(ENOENT);
  if (!d->opened_once) {
    d->opened_once = true;
    d->t0 = i.now();
    auto at = [&](double s) { return s >= 0 ? d->t0 + s : kNever; };
    d->unplug_t = at(d->g.unplug_at_s);
    d->replug_t = at(d->g.replug_at_s);
    d->mode_t = at(d->g.mode_change_at_s);
    d->nosig_t = at(d->g.no_signal_at_s);
    d->sig_t = at(d->g.signal_at_s);
  }
  Impl::Handle h;
  h.dev = d;
  h.incarnation = d->incarnation;
  h.nonblock = (flags & O_NONBLOCK) != 0;
  const int fd = i.next_fd++;
  i.handles[fd] = h;
  return ok(fd);
}

SysResult V4l2Emulator::close(int fd) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  auto it = i.handles.find(fd);
  if (it == i.handles.end()) return err(EBADF);
  Impl::Device* d = it->second.dev;
  if (it->second.incarnation == d->incarnation && d->owner_fd == fd) {
    i.kill_queue(*d);
    d->bufs.clear();
    d->owner_fd = -1;
  }
  i.handles.erase(it);
  return ok();
}

SysResult V4l2Emulator::mmap(int fd, std::size_t length, std::int64_t offset, void** address) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  *address = nullptr;
  Impl::Handle* h = nullptr;
  Impl::Device* d = nullptr;
  if (SysResult r = i.check(fd, h, d); !r.ok()) return r;
  if (d->owner_fd != fd) return err(EINVAL);
  for (std::size_t k = 0; k < d->bufs.size(); ++k) {
    auto& b = d->bufs[k];
    if (static_cast<std::int64_t>(b.offset) != offset) continue;
    if (length == 0 || length > b.mem->size()) return err(EINVAL);
    ++b.mapped;
    *address = b.mem->data();
    i.maps[*address] = Impl::Mapping{b.mem, d, d->incarnation, static_cast<int>(k)};
    return ok();
  }
  return err(EINVAL);
}

SysResult V4l2Emulator::munmap(void* address, std::size_t) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  auto it = i.maps.find(address);
  if (it == i.maps.end()) return err(EINVAL);
  Impl::Device* d = it->second.dev;
  if (it->second.incarnation == d->incarnation && it->second.index < static_cast<int>(d->bufs.size()) &&
      d->bufs[static_cast<std::size_t>(it->second.index)].mem == it->second.mem)
    --d->bufs[static_cast<std::size_t>(it->second.index)].mapped;
  i.maps.erase(it);
  return ok();
}

SysResult V4l2Emulator::poll(int fd, short events, int timeout_ms, short* out) {
  Impl& i = *impl_;
  *out = 0;
  const double deadline = i.now() + std::max(0, timeout_ms) * 1e-3;
  for (;;) {
    double wake = deadline;
    {
      std::lock_guard<std::mutex> l(i.m);
      auto it = i.handles.find(fd);
      if (it == i.handles.end()) {
        *out = POLLNVAL;
        return ok(1);
      }
      Impl::Handle& h = it->second;
      Impl::Device& d = *h.dev;
      if (d.eintr_left > 0) {
        --d.eintr_left;
        return err(EINTR);
      }
      const double t = i.now();
      i.advance(d, t);
      const short r = static_cast<short>(i.revents(fd, h, d) & (events | POLLERR | POLLHUP | POLLNVAL));
      if (r) {
        *out = r;
        return ok(1);
      }
      if (t + 1e-9 >= deadline) return ok(0);
      wake = std::min(deadline, i.next_event_time(h, d));
    }
    if (i.vclock) {
      if (wake > i.vclock->now_s()) i.vclock->set_s(wake);
    } else {
      const double dt = std::min(wake - i.now(), 0.005);  // re-check at least every 5 ms
      if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
    }
  }
}

std::vector<std::string> V4l2Emulator::list_dir(const std::string& dir) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  i.advance_all(i.now());
  std::vector<std::string> out;
  for (const auto& d : i.devices) {
    if (!d->present) continue;
    if (dir == "/dev") out.push_back("video" + std::to_string(d->number));
    else if (dir == "/dev/v4l/by-id") out.push_back(Impl::by_id_name(*d));
    else if (dir == "/dev/v4l/by-path") out.push_back(Impl::by_path_name(*d));
  }
  return out;
}

std::string V4l2Emulator::resolve(const std::string& path) {
  std::lock_guard<std::mutex> l(impl_->m);
  Impl& i = *impl_;
  i.advance_all(i.now());
  Impl::Device* d = i.find_path(path);
  return d ? Impl::node(*d) : std::string();
}

SysResult V4l2Emulator::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard<std::mutex> l(impl_->m);
  return impl_->ioctl_locked(fd, request, arg);
}

SysResult V4l2Emulator::Impl::ioctl_locked(int fd, unsigned long request, void* arg) {
  Handle* h = nullptr;
  Device* dp = nullptr;
  if (SysResult r = check(fd, h, dp); !r.ok()) return r;
  Device& d = *dp;
  if (!arg) return err(EFAULT);
  const auto offered_fmt = [&](std::uint32_t f) { return std::find(d.g.formats.begin(), d.g.formats.end(), f) != d.g.formats.end(); };
  const auto offered_size = [&](std::uint32_t w, std::uint32_t hh) {
    return std::any_of(d.g.sizes.begin(), d.g.sizes.end(),
                       [&](const cv::Size& s) { return s.width == static_cast<int>(w) && s.height == static_cast<int>(hh); });
  };
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      std::memset(c, 0, sizeof *c);
      copy_text(c->driver, sizeof c->driver, d.g.driver);
      copy_text(c->card, sizeof c->card, d.g.card);
      copy_text(c->bus_info, sizeof c->bus_info, d.g.bus_info);
      c->version = (6u << 16) | (1u << 8);
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return ok();
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index >= d.g.formats.size()) return err(EINVAL);
      const std::uint32_t pf = d.g.formats[f->index];
      const std::uint32_t index = f->index, type = f->type;
      std::memset(f, 0, sizeof *f);
      f->index = index;
      f->type = type;
      f->pixelformat = pf;
      f->flags = is_raw(pf) ? 0 : V4L2_FMT_FLAG_COMPRESSED;
      copy_text(f->description, sizeof f->description, describe(pf));
      return ok();
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* s = static_cast<v4l2_frmsizeenum*>(arg);
      if (!offered_fmt(s->pixel_format) || s->index >= d.g.sizes.size()) return err(EINVAL);
      s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      s->discrete.width = static_cast<std::uint32_t>(d.g.sizes[s->index].width);
      s->discrete.height = static_cast<std::uint32_t>(d.g.sizes[s->index].height);
      return ok();
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* iv = static_cast<v4l2_frmivalenum*>(arg);
      if (!offered_fmt(iv->pixel_format) || !offered_size(iv->width, iv->height) || iv->index >= d.g.rates.size())
        return err(EINVAL);
      iv->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      iv->discrete.numerator = 1;
      iv->discrete.denominator = static_cast<std::uint32_t>(d.g.rates[iv->index]);
      return ok();
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return err(EINVAL);
      if (request == VIDIOC_S_FMT) {
        if (d.g.busy || !owner_ok(d, fd)) return err(EBUSY);
        if (!d.bufs.empty()) return err(EBUSY);  // vb2_is_busy
      }
      if (request != VIDIOC_G_FMT) {
        // The driver adjusts: an unknown pixel format becomes its default, a size the nearest offered.
        std::uint32_t pf = offered_fmt(f->fmt.pix.pixelformat) ? f->fmt.pix.pixelformat : d.g.formats.front();
        cv::Size best = d.g.sizes.front();
        long bd = std::numeric_limits<long>::max();
        for (const auto& s : d.g.sizes) {
          const long dd = std::labs(static_cast<long>(s.width) - static_cast<long>(f->fmt.pix.width)) +
                          std::labs(static_cast<long>(s.height) - static_cast<long>(f->fmt.pix.height));
          if (dd < bd) {
            bd = dd;
            best = s;
          }
        }
        if (request == VIDIOC_S_FMT) {
          d.fourcc = pf;
          d.w = best.width;
          d.h = best.height;
        } else {
          Device tmp;
          tmp.fourcc = pf;
          tmp.w = best.width;
          tmp.h = best.height;
          std::memset(&f->fmt, 0, sizeof f->fmt);
          f->fmt.pix.width = static_cast<std::uint32_t>(tmp.w);
          f->fmt.pix.height = static_cast<std::uint32_t>(tmp.h);
          f->fmt.pix.pixelformat = pf;
          f->fmt.pix.field = V4L2_FIELD_NONE;
          f->fmt.pix.bytesperline = bytesperline(tmp);
          f->fmt.pix.sizeimage = sizeimage(tmp);
          f->fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
          return ok();
        }
      }
      std::memset(&f->fmt, 0, sizeof f->fmt);
      f->fmt.pix.width = static_cast<std::uint32_t>(d.w);
      f->fmt.pix.height = static_cast<std::uint32_t>(d.h);
      f->fmt.pix.pixelformat = d.fourcc;
      f->fmt.pix.field = V4L2_FIELD_NONE;
      f->fmt.pix.bytesperline = bytesperline(d);
      f->fmt.pix.sizeimage = sizeimage(d);
      f->fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;
      return ok();
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return err(EINVAL);
      if (request == VIDIOC_S_PARM) {
        if (d.streaming) return err(EBUSY);
        const auto& tpf = p->parm.capture.timeperframe;
        if (tpf.numerator > 0 && tpf.denominator > 0) {
          const double want = static_cast<double>(tpf.denominator) / tpf.numerator;
          int best = d.g.rates.front();
          for (int r : d.g.rates)
            if (std::abs(r - want) < std::abs(best - want)) best = r;
          d.fps = best;
        }
      }
      std::memset(&p->parm, 0, sizeof p->parm);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      p->parm.capture.timeperframe.numerator = 1;
      p->parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(d.fps);
      p->parm.capture.readbuffers = 0;
      return ok();
    }
    case VIDIOC_REQBUFS: {
      auto* rb = static_cast<v4l2_requestbuffers*>(arg);
      if (rb->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || rb->memory != V4L2_MEMORY_MMAP) return err(EINVAL);
      if (d.g.busy || !owner_ok(d, fd)) return err(EBUSY);
      if (d.streaming) return err(EBUSY);
      for (const auto& b : d.bufs)
        if (b.mapped > 0) return err(EBUSY);  // memory in use, cannot free
      d.bufs.clear();
      d.queued.clear();
      d.done.clear();
      if (rb->count == 0) {
        d.owner_fd = -1;
        return ok();
      }
      const std::uint32_t n = std::clamp<std::uint32_t>(rb->count, 2, 32);
      const std::uint32_t len = (sizeimage(d) + 4095u) & ~4095u;
      d.bufs.resize(n);
      for (std::uint32_t k = 0; k < n; ++k) {
        d.bufs[k].mem = std::make_shared<std::vector<std::uint8_t>>(len, 0);
        d.bufs[k].offset = k * len;
        d.bufs[k].meta = v4l2_buffer{};
      }
      rb->count = n;
      rb->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      d.owner_fd = fd;
      return ok();
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF:
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) return err(EINVAL);
      if (!owner_ok(d, fd)) return err(EBUSY);
      if (request == VIDIOC_DQBUF) {
        if (!d.streaming) return err(EINVAL);
        if (d.stream_error) return err(EIO);
        if (d.done.empty()) return err(EAGAIN);  // the camera's handles are non-blocking
        if (d.eagain_left > 0) {
          --d.eagain_left;
          return err(EAGAIN);
        }
        const int i = d.done.front();
        d.done.pop_front();
        Buffer& buf = d.bufs[static_cast<std::size_t>(i)];
        buf.st = Buffer::St::Dequeued;
        *b = buf.meta;
        b->index = static_cast<std::uint32_t>(i);
        b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b->memory = V4L2_MEMORY_MMAP;
        b->length = static_cast<std::uint32_t>(buf.mem->size());
        b->m.offset = buf.offset;
        if (buf.mapped) b->flags |= V4L2_BUF_FLAG_MAPPED;
        return ok();
      }
      if (b->index >= d.bufs.size()) return err(EINVAL);
      Buffer& buf = d.bufs[b->index];
      if (request == VIDIOC_QBUF) {
        if (buf.st != Buffer::St::Dequeued) return err(EINVAL);
        buf.st = Buffer::St::Queued;
        d.queued.push_back(static_cast<int>(b->index));
        b->flags = V4L2_BUF_FLAG_QUEUED | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        return ok();
      }
      const std::uint32_t index = b->index;
      *b = buf.meta;
      b->index = index;
      b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b->memory = V4L2_MEMORY_MMAP;
      b->length = static_cast<std::uint32_t>(buf.mem->size());
      b->m.offset = buf.offset;
      b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | (buf.mapped ? V4L2_BUF_FLAG_MAPPED : 0) |
                 (buf.st == Buffer::St::Queued ? V4L2_BUF_FLAG_QUEUED : 0) | (buf.st == Buffer::St::Done ? V4L2_BUF_FLAG_DONE : 0);
      return ok();
    }
    case VIDIOC_STREAMON: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return err(EINVAL);
      if (!owner_ok(d, fd)) return err(EBUSY);
      if (d.bufs.empty()) return err(EINVAL);
      if (d.streaming) return ok();
      double used = need_bytes_s(d);
      for (const auto& o : devices)
        if (o.get() != &d && o->present && o->streaming && o->g.usb_bus == d.g.usb_bus) used += need_bytes_s(*o);
      if (used > d.g.bus_capacity_bytes_s) return err(ENOSPC);
      d.streaming = true;
      d.stream_error = false;
      d.seq = 0;
      const double t = now();
      d.next_k = static_cast<std::int64_t>(std::floor((t - d.t0) * d.fps)) + 1;  // the next frame of the source's grid
      return ok();
    }
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE) return err(EINVAL);
      if (!owner_ok(d, fd)) return err(EBUSY);
      kill_queue(d);
      d.stream_error = false;
      return ok();
    }
    case VIDIOC_SUBSCRIBE_EVENT:
    case VIDIOC_UNSUBSCRIBE_EVENT: {
      auto* s = static_cast<v4l2_event_subscription*>(arg);
      if (s->type != V4L2_EVENT_SOURCE_CHANGE && s->type != V4L2_EVENT_ALL) return err(EINVAL);
      h->subscribed = request == VIDIOC_SUBSCRIBE_EVENT;
      if (!h->subscribed) h->events.clear();
      return ok();
    }
    case VIDIOC_DQEVENT: {
      auto* ev = static_cast<v4l2_event*>(arg);
      if (h->events.empty()) return err(ENOENT);
      *ev = h->events.front();
      h->events.pop_front();
      ev->pending = static_cast<std::uint32_t>(h->events.size());
      return ok();
    }
    default:
      return err(ENOTTY);
  }
}

// ---------------------------------------------------------------------------------------------

Result<EmulatorDeviceName> parse_v4l2_emulator_name(const std::string& name, int ordinal) {
  using R = Result<EmulatorDeviceName>;
  const std::string prefix = kV4l2EmulatorPrefix;
  const std::string usage =
      " (options: fps=30|60, format=YUYV|BGR3|RGB3|MJPG, size=WxH, unplug=S, replug=S, mode_change=S, busy, nosignal=S, "
      "signal=S, err_on_nosignal, bus=N, serial=TEXT)";
  if (name.rfind(prefix, 0) != 0) return R::failure("camera '" + name + "': not a " + prefix + " name");
  EmulatorDeviceName out;
  EmulatedGrabber& g = out.grabber;
  const int n = std::max(0, ordinal);
  g.serial = "EMU000" + std::to_string(n + 1);
  g.bus_info = "usb-0000:00:14.0-" + std::to_string(n + 1);
  g.usb_bus = 100 + n;  // each on its own bus unless bus= says otherwise
  int fps = 30;
  cv::Size size(640, 480);
  std::uint32_t format = V4L2_PIX_FMT_YUYV;
  const auto bad = [&](const std::string& what) { return R::failure("camera '" + name + "': " + what + usage); };
  const auto seconds = [&](const std::string& key, const std::string& v, double& out_s) -> bool {
    std::istringstream is(v);
    is.imbue(std::locale::classic());
    double s = 0;
    if (!(is >> s) || !is.eof() || !(s >= 0) || s > 86400) return false;
    out_s = s;
    (void)key;
    return true;
  };
  std::string rest = name.substr(prefix.size());
  std::set<std::string> seen;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string item = rest.substr(0, comma);
    rest = comma == std::string::npos ? std::string() : rest.substr(comma + 1);
    if (item.empty()) {
      if (comma != std::string::npos || !rest.empty()) return bad("empty option");
      continue;
    }
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const std::string value = eq == std::string::npos ? std::string() : item.substr(eq + 1);
    if (!seen.insert(key).second) return bad("option '" + key + "' given twice");
    const bool flag = key == "busy" || key == "err_on_nosignal";
    if (flag && eq != std::string::npos) return bad("'" + key + "' takes no value");
    if (!flag && (eq == std::string::npos || value.empty())) return bad("'" + key + "' needs a value (" + key + "=...)");
    if (key == "fps") {
      if (value == "30") fps = 30;
      else if (value == "60") fps = 60;
      else return bad("fps=" + value + ": use 30 or 60");
    } else if (key == "format") {
      if (value == "YUYV") format = V4L2_PIX_FMT_YUYV;
      else if (value == "BGR3") format = V4L2_PIX_FMT_BGR24;
      else if (value == "RGB3") format = V4L2_PIX_FMT_RGB24;
      else if (value == "MJPG") format = V4L2_PIX_FMT_MJPEG;
      else return bad("format=" + value + ": use YUYV, BGR3, RGB3 or MJPG");
    } else if (key == "size") {
      const auto x = value.find('x');
      int w = 0, h = 0;
      bool good = x != std::string::npos && x > 0 && x + 1 < value.size() && x <= 5 && value.size() - x - 1 <= 5;
      if (good) {
        for (std::size_t i = 0; i < value.size(); ++i)
          if (i != x && !std::isdigit(static_cast<unsigned char>(value[i]))) good = false;
      }
      if (good) {
        w = std::stoi(value.substr(0, x));
        h = std::stoi(value.substr(x + 1));
      }
      if (!good || w < 160 || h < 32 || w > 4096 || h > 4096 || w % 2 != 0)
        return bad("size=" + value + ": expected WxH with an even W of 160-4096 and H of 32-4096");
      size = cv::Size(w, h);
    } else if (key == "unplug" || key == "replug" || key == "mode_change" || key == "nosignal" || key == "signal") {
      double s = 0;
      if (!seconds(key, value, s)) return bad(key + "=" + value + ": expected seconds (0-86400)");
      if (key == "unplug") g.unplug_at_s = s;
      else if (key == "replug") g.replug_at_s = s;
      else if (key == "mode_change") g.mode_change_at_s = s;
      else if (key == "nosignal") g.no_signal_at_s = s;
      else g.signal_at_s = s;
    } else if (key == "busy") {
      g.busy = true;
    } else if (key == "err_on_nosignal") {
      g.err_on_nosignal = true;
    } else if (key == "bus") {
      if (value.size() > 3 || !std::all_of(value.begin(), value.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
        return bad("bus=" + value + ": expected a bus number (0-999)");
      g.usb_bus = std::stoi(value);
      g.bus_info = "usb-0000:00:" + std::to_string(g.usb_bus) + ".0-" + std::to_string(n + 1);
    } else if (key == "serial") {
      if (value.size() > 32 || !std::all_of(value.begin(), value.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)); }))
        return bad("serial=" + value + ": letters and digits only (at most 32)");
      g.serial = value;
    } else {
      return bad("unknown option '" + key + "'");
    }
  }
  if (g.replug_at_s >= 0 && g.unplug_at_s < 0) return bad("replug=" + numbers::format_general(g.replug_at_s) + " without unplug=S");
  if (g.replug_at_s >= 0 && g.replug_at_s <= g.unplug_at_s) return bad("replug must come after unplug");
  if (g.signal_at_s >= 0 && (g.no_signal_at_s < 0 || g.signal_at_s <= g.no_signal_at_s))
    return bad("signal=S must come after nosignal=S");
  g.formats = {format};
  g.sizes = {size};
  g.rates = {fps};
  V4l2Options& c = out.camera;
  c.match_serial = g.serial;
  c.width = size.width;
  c.height = size.height;
  c.fps = fps;
  c.name = name;
  return out;
}

}  // namespace palpation::hal
