// V4L2 capture behind hal::CameraDevice (hal/v4l2_camera.h). Facts about the API: the kernel's
// V4L2 UAPI documentation (Documentation/userspace-api/media/v4l) and <linux/videodev2.h>.
#include <hal/v4l2_camera.h>

#include "v4l2_util.h"
#include "../device_time.h"

#include <core/numbers.h>

#include <fcntl.h>
#include <poll.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <ctime>
#include <mutex>

namespace palpation::hal {

using v4l2::errno_text;
using v4l2::xioctl;

namespace {

bool uncompressed(std::uint32_t f) {
  return f == V4L2_PIX_FMT_BGR24 || f == V4L2_PIX_FMT_RGB24 || f == V4L2_PIX_FMT_YUYV;
}

int bytes_per_pixel(std::uint32_t f) { return f == V4L2_PIX_FMT_YUYV ? 2 : 3; }

const std::uint32_t kPreferred[] = {V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG,
                                    V4L2_PIX_FMT_JPEG};

}  // namespace

struct V4l2Camera::Impl {
  enum class State { Closed, Streaming, Reconnecting };
  struct Mapped {
    void* address = nullptr;
    std::size_t length = 0;
  };

  V4l2Options o;
  std::shared_ptr<V4l2Syscalls> sys;
  std::shared_ptr<const Clock> clock;
  std::string name;

  std::atomic<State> state{State::Closed};
  int fd = -1;
  std::vector<Mapped> buffers;
  bool streaming = false;
  // Negotiated.
  std::uint32_t fourcc = 0;
  int width = 0, height = 0;
  std::uint32_t bytesperline = 0, sizeimage = 0;
  double fps = 0.0;
  V4l2DeviceInfo dev;
  // Frame numbering: index = sequence + index_offset; after a reopen or a stream restart the
  // driver counts from 0 again, so the offset is rebased to continue from the last index plus the
  // frames the gap in time stands for.
  bool have_seq = false;
  std::uint32_t last_seq = 0;
  std::int64_t index_offset = 0;
  std::int64_t last_index = -1;
  double last_frame_s = 0.0;  // session clock
  bool rebase = false;
  // After a source change: drop settle_left frames stamped at or after change_ts.
  int settle_left = 0;
  double change_ts = 0.0;
  bool restart_pending = false;  // the stream died without the device going (EIO): restart it
  // Reopen after an unplug.
  double next_reopen_s = 0.0;
  std::string unplug_message;

  mutable std::mutex stats_m;
  V4l2Stats stats;
  CameraInfo shown;  // size and rate for info(), under stats_m

  template <typename F>
  void with_stats(F f) {
    std::lock_guard<std::mutex> l(stats_m);
    f(stats);
  }
  std::int64_t retries_local = 0;
  void flush_retries() {
    if (retries_local == 0) return;
    with_stats([&](V4l2Stats& s) { s.retries += retries_local; });
    retries_local = 0;
  }

  Status fail(const std::string& what) {
    with_stats([&](V4l2Stats& s) { s.last_problem = name + ": " + what; });
    return Status::failure(name + ": " + what);
  }

  std::string errno_line(const std::string& call, int err) const {
    return call + ": " + errno_text(err) + " (" + std::strerror(err) + ")";
  }

  // ---- device selection -------------------------------------------------------------------

  std::string match_text() const {
    std::string t;
    auto add = [&](const char* k, const std::string& v) {
      if (v.empty()) return;
      if (!t.empty()) t += ", ";
      t += std::string(k) + " '" + v + "'";
    };
    add("card", o.match_card);
    add("bus", o.match_bus);
    add("serial", o.match_serial);
    return t;
  }

  Result<std::string> find_path() {
    if (!o.path.empty()) return o.path;
    if (o.match_card.empty() && o.match_bus.empty() && o.match_serial.empty())
      return Error{"no device given (a path, or card / bus / serial to match)"};
    const V4l2Listing l = list_v4l2_devices(*sys);
    std::vector<const V4l2DeviceInfo*> hits;
    for (const auto& d : l.devices) {
      if (!o.match_card.empty() && d.card.find(o.match_card) == std::string::npos) continue;
      if (!o.match_bus.empty() && d.bus != o.match_bus) continue;
      if (!o.match_serial.empty() && d.serial != o.match_serial) continue;
      hits.push_back(&d);
    }
    if (hits.empty())
      return Error{"no video capture device with " + match_text() + " (" + std::to_string(l.devices.size()) +
                   " found; palpation devices lists them)"};
    if (hits.size() > 1) {
      std::string paths;
      for (const auto* d : hits) paths += (paths.empty() ? "" : ", ") + d->path;
      return Error{std::to_string(hits.size()) + " devices match " + match_text() + " (" + paths +
                   "): add serial= or bus= to tell them apart"};
    }
    return hits.front()->path;
  }

  // ---- setup and teardown -------------------------------------------------------------------

  void unmap_and_free() {
    if (fd >= 0 && streaming) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      xioctl(*sys, fd, VIDIOC_STREAMOFF, &type);
    }
    streaming = false;
    for (auto& b : buffers)
      if (b.address) sys->munmap(b.address, b.length);
    buffers.clear();
    if (fd >= 0) {
      v4l2_requestbuffers rb{};
      rb.count = 0;
      rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      rb.memory = V4L2_MEMORY_MMAP;
      xioctl(*sys, fd, VIDIOC_REQBUFS, &rb);
    }
  }

  void teardown() {
    unmap_and_free();
    if (fd >= 0) sys->close(fd);
    fd = -1;
    have_seq = false;
    settle_left = 0;
    restart_pending = false;
  }

  // "PATH: " unless the camera is named by that path already (its name starts every message).
  std::string at(const std::string& path) const { return path == name ? std::string() : path + ": "; }

  std::string busy_text(const std::string& path) const {
    return "busy (EBUSY): another program is capturing from it; close it first (fuser -v " + path + " shows which)";
  }

  // Opens `path` and streams; the wanted format (fourcc/size/fps) as in the options unless
  // `keep` (reopen after an unplug, restart after a mode change: the format negotiated before).
  Status open_path(const std::string& path, bool keep) {
    const SysResult r = sys->open(path, O_RDWR | O_NONBLOCK);
    if (!r.ok()) {
      if (r.err == ENOENT || r.err == ENODEV || r.err == ENXIO)
        return fail(at(path) + "no such device (" + errno_text(r.err) +
                    "; is the grabber plugged in? palpation devices lists the capture devices)");
      if (r.err == EACCES || r.err == EPERM)
        return fail(at(path) + "permission denied (" + errno_text(r.err) + "; add the user to the 'video' group)");
      if (r.err == EBUSY) return fail(busy_text(path));
      return fail(at(path) + "" + errno_line("open", r.err));
    }
    fd = static_cast<int>(r.value);
    v4l2_capability cap{};
    if (SysResult q = xioctl(*sys, fd, VIDIOC_QUERYCAP, &cap, &retries_local); !q.ok()) {
      teardown();
      return fail(at(path) + "not a V4L2 device (" + errno_line("VIDIOC_QUERYCAP", q.err) + ")");
    }
    const std::uint32_t caps = v4l2::device_caps(cap);
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
      teardown();
      return fail(at(path) + "not a video capture device" +
                  std::string((caps & V4L2_CAP_META_CAPTURE) ? " (a metadata node: use the other /dev/video of this camera)" : ""));
    }
    if (!(caps & V4L2_CAP_STREAMING)) {
      teardown();
      return fail(at(path) + "the driver has no streaming I/O (V4L2_CAP_STREAMING)");
    }
    V4l2DeviceInfo d;
    d.path = sys->resolve(path);
    if (d.path.empty()) d.path = path;
    d.card = v4l2::text_of(cap.card, sizeof cap.card);
    d.bus = v4l2::text_of(cap.bus_info, sizeof cap.bus_info);
    d.driver = v4l2::text_of(cap.driver, sizeof cap.driver);
    v4l2::find_links(*sys, d.path, d);
    d.formats = v4l2::enumerate_formats(*sys, fd);
    if (Status s = configure(d, keep); !s) {
      teardown();
      return s;
    }
    dev = std::move(d);
    return Status::success();
  }

  Status configure(const V4l2DeviceInfo& d, bool keep) {
    const std::string& path = d.path;
    // Pixel format: forced, kept, or the first of the preferred ones the device offers.
    const std::uint32_t want = keep ? fourcc : o.fourcc;
    const V4l2Format* chosen = nullptr;
    if (want) {
      for (const auto& f : d.formats)
        if (f.fourcc == want) chosen = &f;
    } else {
      for (std::uint32_t p : kPreferred) {
        for (const auto& f : d.formats)
          if (f.fourcc == p && !chosen) chosen = &f;
      }
    }
    if (!chosen) {
      std::string offered;
      for (const auto& f : d.formats) offered += (offered.empty() ? "" : ", ") + fourcc_text(f.fourcc);
      if (offered.empty()) offered = "none";
      return fail(at(path) + "no usable pixel format: the device offers " + offered + (want ? "; asked for " + fourcc_text(want) : "") +
                  " (palpation reads BGR3, RGB3, YUYV, MJPG)");
    }
    // Size: the wanted one if offered, else the nearest; without a wish the largest.
    const int want_w = keep ? width : o.width, want_h = keep ? height : o.height;
    int w = want_w, h = want_h;
    const V4l2FrameSize* size = nullptr;
    for (const auto& s : chosen->sizes) {
      if (!size) {
        size = &s;
        continue;
      }
      if (want_w > 0 && want_h > 0) {
        const long ds = std::labs(static_cast<long>(s.width) - want_w) + std::labs(static_cast<long>(s.height) - want_h);
        const long db = std::labs(static_cast<long>(size->width) - want_w) + std::labs(static_cast<long>(size->height) - want_h);
        if (ds < db) size = &s;
      } else if (static_cast<long>(s.width) * s.height > static_cast<long>(size->width) * size->height) {
        size = &s;
      }
    }
    if (size) {
      w = size->width;
      h = size->height;
    }
    // Rate: the wanted one if offered (within 0.5 Hz), else the highest.
    const double want_fps = keep ? fps : o.fps;
    double rate = want_fps;
    if (size && !size->fps.empty()) {
      rate = size->fps.front();
      for (double r : size->fps)
        if (want_fps > 0 && std::abs(r - want_fps) < 0.5) rate = r;
    }

    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = static_cast<std::uint32_t>(std::max(0, w));
    f.fmt.pix.height = static_cast<std::uint32_t>(std::max(0, h));
    f.fmt.pix.pixelformat = chosen->fourcc;
    f.fmt.pix.field = V4L2_FIELD_ANY;
    if (SysResult r = xioctl(*sys, fd, VIDIOC_S_FMT, &f, &retries_local); !r.ok()) {
      if (r.err == EBUSY) return fail(busy_text(path));
      return fail(at(path) + "" + errno_line("VIDIOC_S_FMT " + fourcc_text(chosen->fourcc), r.err));
    }
    if (f.fmt.pix.pixelformat != chosen->fourcc)
      return fail(at(path) + "the driver gave " + fourcc_text(f.fmt.pix.pixelformat) + " when asked for " +
                  fourcc_text(chosen->fourcc));
    if (f.fmt.pix.width == 0 || f.fmt.pix.height == 0 || f.fmt.pix.width > 16384 || f.fmt.pix.height > 16384)
      return fail(at(path) + "the driver gave a frame size of " + std::to_string(f.fmt.pix.width) + "x" +
                  std::to_string(f.fmt.pix.height));
    fourcc = f.fmt.pix.pixelformat;
    width = static_cast<int>(f.fmt.pix.width);
    height = static_cast<int>(f.fmt.pix.height);
    bytesperline = f.fmt.pix.bytesperline;
    if (uncompressed(fourcc) && bytesperline < static_cast<std::uint32_t>(width * bytes_per_pixel(fourcc)))
      bytesperline = static_cast<std::uint32_t>(width * bytes_per_pixel(fourcc));
    sizeimage = f.fmt.pix.sizeimage;
    if (uncompressed(fourcc)) sizeimage = std::max<std::uint32_t>(sizeimage, bytesperline * static_cast<std::uint32_t>(height));

    fps = rate;
    if (rate > 0) {
      v4l2_streamparm p{};
      p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      p.parm.capture.timeperframe.numerator = 1000;
      p.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(rate * 1000.0));
      if (xioctl(*sys, fd, VIDIOC_S_PARM, &p, &retries_local).ok() && p.parm.capture.timeperframe.numerator > 0 &&
          p.parm.capture.timeperframe.denominator > 0)
        fps = static_cast<double>(p.parm.capture.timeperframe.denominator) / p.parm.capture.timeperframe.numerator;
    }
    // Source changes (a new mode at the DVI input) come as events; a driver without them is fine.
    v4l2_event_subscription sub{};
    sub.type = V4L2_EVENT_SOURCE_CHANGE;
    xioctl(*sys, fd, VIDIOC_SUBSCRIBE_EVENT, &sub, &retries_local);

    v4l2_requestbuffers rb{};
    rb.count = static_cast<std::uint32_t>(std::clamp(o.buffers, 4, 32));
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (SysResult r = xioctl(*sys, fd, VIDIOC_REQBUFS, &rb, &retries_local); !r.ok()) {
      if (r.err == EBUSY) return fail(busy_text(path));
      return fail(at(path) + "" + errno_line("VIDIOC_REQBUFS", r.err));
    }
    if (rb.count < 2) return fail(at(path) + "the driver gave only " + std::to_string(rb.count) + " buffer(s)");
    buffers.assign(rb.count, Mapped{});
    for (std::uint32_t i = 0; i < rb.count; ++i) {
      v4l2_buffer b{};
      b.index = i;
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      if (SysResult r = xioctl(*sys, fd, VIDIOC_QUERYBUF, &b, &retries_local); !r.ok())
        return fail(at(path) + "" + errno_line("VIDIOC_QUERYBUF", r.err));
      void* a = nullptr;
      if (SysResult r = sys->mmap(fd, b.length, b.m.offset, &a); !r.ok())
        return fail(at(path) + "" + errno_line("mmap", r.err));
      buffers[i] = Mapped{a, b.length};
      if (uncompressed(fourcc) && b.length < sizeimage)
        return fail(at(path) + "buffer " + std::to_string(i) + " holds " + std::to_string(b.length) + " bytes, a frame needs " +
                    std::to_string(sizeimage));
    }
    for (std::uint32_t i = 0; i < rb.count; ++i)
      if (Status s = queue(i, path); !s) return s;
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (SysResult r = xioctl(*sys, fd, VIDIOC_STREAMON, &type, &retries_local); !r.ok()) {
      if (r.err == ENOSPC)
        return fail(at(path) + "not enough USB bandwidth to stream " + fourcc_text(fourcc) + " " + std::to_string(width) + "x" +
                    std::to_string(height) + " @ " + numbers::format_general(fps) +
                    " Hz (ENOSPC on VIDIOC_STREAMON): two grabbers on one USB bus? Plug them into ports of different "
                    "host controllers (lsusb -t shows the buses) or lower the size or rate");
      if (r.err == EBUSY) return fail(busy_text(path));
      return fail(at(path) + "" + errno_line("VIDIOC_STREAMON", r.err));
    }
    streaming = true;
    have_seq = false;
    rebase = last_index >= 0;
    const std::string fmt = fourcc_text(fourcc) + " " + std::to_string(width) + "x" + std::to_string(height) + " @ " + numbers::format_general(fps) +
                            " Hz, " + std::to_string(rb.count) + " buffers";
    with_stats([&](V4l2Stats& s) { s.format = fmt; });
    {
      std::lock_guard<std::mutex> l(stats_m);  // info() may be asked from another thread
      shown.width = width;
      shown.height = height;
      shown.fps = fps;
    }
    return Status::success();
  }

  // QBUF; 0 or the errno.
  int requeue(std::uint32_t index) {
    v4l2_buffer b{};
    b.index = index;
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    return xioctl(*sys, fd, VIDIOC_QBUF, &b, &retries_local).err;
  }

  Status queue(std::uint32_t index, const std::string& path) {
    if (int e = requeue(index); e != 0) return Status::failure(path + ": " + errno_line("VIDIOC_QBUF", e));
    return Status::success();
  }

  // ---- unplug, reopen ----------------------------------------------------------------------

  std::string identity_text() const {
    if (!dev.serial.empty()) return "serial " + dev.serial;
    return "port " + dev.bus;
  }

  Result<Frame> unplugged(int err, const std::string& call) {
    teardown();
    state = State::Reconnecting;
    next_reopen_s = sys->monotonic_now_s() + o.reopen_interval_s;
    unplug_message = name + ": device unplugged (" + errno_text(err) + " on " + call + "); reopening it when it comes back (" +
                     identity_text() + ")";
    with_stats([&](V4l2Stats& s) {
      ++s.unplugs;
      s.last_problem = unplug_message;
    });
    return Result<Frame>::failure(unplug_message);
  }

  bool try_reopen() {
    const V4l2Listing l = list_v4l2_devices(*sys);
    for (const auto& d : l.devices) {
      const bool same = !dev.serial.empty() ? d.serial == dev.serial : (d.bus == dev.bus && d.card == dev.card);
      if (!same) continue;
      const V4l2DeviceInfo before = dev;
      if (open_path(d.path, /*keep=*/true)) {
        with_stats([](V4l2Stats& s) { ++s.reconnects; });
        return true;
      }
      dev = before;  // keep looking for the same identity
    }
    return false;
  }

  // A device error on `call`: unplug (ENODEV, or EIO on a node that is gone) or a dead stream.
  Result<Frame> device_error(int err, const std::string& call) {
    if (err == ENODEV || err == ENXIO) return unplugged(err, call);
    if (err == EIO || err == EPIPE) {
      v4l2_capability cap{};
      const SysResult q = xioctl(*sys, fd, VIDIOC_QUERYCAP, &cap);
      if (!q.ok() && (q.err == ENODEV || q.err == ENXIO)) return unplugged(err, call);
      restart_pending = true;
      const std::string m = name + ": " + errno_line(call, err) +
                            ": the stream stopped (no signal at the grabber's input? older Epiphan drivers stop streaming "
                            "without a signal unless loaded with v4l2_err_on_nosignal=0); restarting it";
      with_stats([&](V4l2Stats& s) { s.last_problem = m; });
      return Result<Frame>::failure(m);
    }
    const std::string m = name + ": " + errno_line(call, err);
    with_stats([&](V4l2Stats& s) { s.last_problem = m; });
    return Result<Frame>::failure(m);
  }

  Status restart_stream() {
    const std::string path = dev.path;
    unmap_and_free();
    settle_left = 0;
    if (Status s = configure(dev, /*keep=*/true); !s) return s;
    return Status::success();
  }

  // ---- events ------------------------------------------------------------------------------

  void handle_events() {
    for (int i = 0; i < 64; ++i) {
      v4l2_event ev{};
      const SysResult r = xioctl(*sys, fd, VIDIOC_DQEVENT, &ev, &retries_local);
      if (!r.ok()) break;  // ENOENT: no more
      if (ev.type != V4L2_EVENT_SOURCE_CHANGE) continue;
      // The Epiphan grabbers deliver a few frames of the old mode after the source changed:
      // drop frames stamped from the change on until settle_frames have gone.
      settle_left = std::max(0, o.settle_frames);
      change_ts = static_cast<double>(ev.timestamp.tv_sec) + 1e-9 * static_cast<double>(ev.timestamp.tv_nsec);
      with_stats([](V4l2Stats& s) { ++s.mode_changes; });
      // The negotiated format must still hold; if the driver changed it, negotiate it again.
      v4l2_format f{};
      f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (xioctl(*sys, fd, VIDIOC_G_FMT, &f, &retries_local).ok() &&
          (f.fmt.pix.pixelformat != fourcc || static_cast<int>(f.fmt.pix.width) != width ||
           static_cast<int>(f.fmt.pix.height) != height)) {
        const int keep_settle = settle_left;
        const double keep_ts = change_ts;
        if (restart_stream()) {
          settle_left = keep_settle;
          change_ts = keep_ts;
        } else {
          restart_pending = true;
        }
      }
    }
  }

  // ---- frames ------------------------------------------------------------------------------

  bool to_bgr(const v4l2_buffer& b, cv::Mat& out) {
    auto* data = static_cast<std::uint8_t*>(buffers[b.index].address);
    const std::size_t n = std::min<std::size_t>(b.bytesused, buffers[b.index].length);
    switch (fourcc) {
      case V4L2_PIX_FMT_BGR24:
        cv::Mat(height, width, CV_8UC3, data, bytesperline).copyTo(out);
        return true;
      case V4L2_PIX_FMT_RGB24:
        cv::cvtColor(cv::Mat(height, width, CV_8UC3, data, bytesperline), out, cv::COLOR_RGB2BGR);
        return true;
      case V4L2_PIX_FMT_YUYV:
        cv::cvtColor(cv::Mat(height, width, CV_8UC2, data, bytesperline), out, cv::COLOR_YUV2BGR_YUYV);
        return true;
      case V4L2_PIX_FMT_MJPEG:
      case V4L2_PIX_FMT_JPEG: {
        try {
          out = cv::imdecode(cv::Mat(1, static_cast<int>(n), CV_8UC1, data), cv::IMREAD_COLOR);
        } catch (const cv::Exception&) {
          out.release();
        }
        return !out.empty() && out.cols == width && out.rows == height;
      }
      default:
        return false;
    }
  }

  double map_time(const v4l2_buffer& b) {
    const double m0 = sys->monotonic_now_s();
    const double s = clock->now_s();
    const double m1 = sys->monotonic_now_s();
    const double mono_now = 0.5 * (m0 + m1);
    double ts = static_cast<double>(b.timestamp.tv_sec) + 1e-6 * static_cast<double>(b.timestamp.tv_usec);
    // A driver whose timestamps are not CLOCK_MONOTONIC: the dequeue time is the best we have.
    if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) != V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC || ts <= 0.0 || ts > mono_now + 1.0)
      ts = mono_now;
    return std::min(s, ts - mono_now + s);
  }

  Result<Frame> grab(double timeout_s) {
    using R = Result<Frame>;
    if (state == State::Closed) return R::failure(name + ": not open");
    if (state == State::Reconnecting) {
      const double now = sys->monotonic_now_s();
      if (now < next_reopen_s) return R::failure(unplug_message);
      next_reopen_s = now + o.reopen_interval_s;
      if (!try_reopen()) {
        with_stats([&](V4l2Stats& s) { s.last_problem = unplug_message; });
        return R::failure(unplug_message);
      }
      state = State::Streaming;
    }
    if (restart_pending) {
      if (Status s = restart_stream(); !s) return R::failure(s.error());
      restart_pending = false;
    }
    const double t = std::isfinite(timeout_s) ? std::clamp(timeout_s, 0.0, 3600.0) : 0.0;
    const double deadline = sys->monotonic_now_s() + t;
    for (;;) {
      const double left = deadline - sys->monotonic_now_s();
      short rev = 0;
      const int ms = left > 0 ? static_cast<int>(std::ceil(left * 1000.0)) : 0;
      const SysResult p = sys->poll(fd, POLLIN | POLLPRI, ms, &rev);
      if (p.err == EINTR || p.err == EAGAIN) {
        ++retries_local;
        if (left > 0) continue;
      } else if (!p.ok()) {
        return device_error(p.err, "poll");
      }
      if (p.ok() && p.value > 0) {
        if (rev & POLLPRI) handle_events();
        if (restart_pending) {
          if (Status s = restart_stream(); !s) return R::failure(s.error());
          restart_pending = false;
          continue;
        }
        if (rev & (POLLIN | POLLERR | POLLHUP)) {
          auto f = take_newest(rev);
          if (!f) return R::failure(f.error());
          if (!f->empty()) return std::move(*f);
        }
      }
      if (sys->monotonic_now_s() >= deadline - 1e-7) {
        with_stats([](V4l2Stats& s) { ++s.timeouts; });
        return R::failure(name + ": timeout after " + numbers::format_general(t) + " s waiting for a frame (" + fourcc_text(fourcc) + " " +
                          std::to_string(width) + "x" + std::to_string(height) + " @ " + numbers::format_general(fps) + " Hz)");
      }
    }
  }

  // DQBUF everything that is ready; the newest good buffer becomes the frame (empty frame: none).
  Result<Frame> take_newest(short revents) {
    bool have = false, got_any = false;
    v4l2_buffer best{};
    for (std::size_t guard = 0; guard < buffers.size() + 8; ++guard) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      const SysResult r = xioctl(*sys, fd, VIDIOC_DQBUF, &b, &retries_local);
      if (r.err == EAGAIN) break;
      if (!r.ok()) return device_error(r.err, "VIDIOC_DQBUF");
      got_any = true;
      if (b.index >= buffers.size()) continue;
      if (have_seq && b.sequence > last_seq + 1) {
        const std::int64_t gap = static_cast<std::int64_t>(b.sequence - last_seq - 1);
        with_stats([&](V4l2Stats& s) { s.lost += gap; });
      }
      if (!have_seq || b.sequence > last_seq) last_seq = b.sequence;
      have_seq = true;
      const double ts = static_cast<double>(b.timestamp.tv_sec) + 1e-6 * static_cast<double>(b.timestamp.tv_usec);
      bool drop = false;
      if ((b.flags & V4L2_BUF_FLAG_ERROR) || b.bytesused == 0 || (uncompressed(fourcc) && b.bytesused < sizeimage)) {
        with_stats([](V4l2Stats& s) { ++s.corrupt; });
        drop = true;
      } else if (settle_left > 0 && ts + 1e-6 >= change_ts) {
        --settle_left;
        with_stats([](V4l2Stats& s) { ++s.settle_dropped; });
        drop = true;
      }
      if (drop) {
        if (int qe = requeue(b.index); qe != 0) return device_error(qe, "VIDIOC_QBUF");
        continue;
      }
      if (have) {
        if (int qe = requeue(best.index); qe != 0) return device_error(qe, "VIDIOC_QBUF");
        with_stats([](V4l2Stats& s) { ++s.superseded; });
      }
      best = b;
      have = true;
    }
    if (!got_any) {
      if (revents & (POLLERR | POLLHUP)) {
        // poll says error but DQBUF had nothing to say: ask the device whether it is still there.
        v4l2_capability cap{};
        const SysResult q = xioctl(*sys, fd, VIDIOC_QUERYCAP, &cap);
        if (!q.ok()) return device_error(q.err, "poll");
        return device_error(EIO, "poll");
      }
      ++retries_local;  // woken with nothing to dequeue: poll again
    }
    if (!have) return Frame{};
    Frame f;
    const bool converted = to_bgr(best, f.image);
    const double time_s = map_time(best);
    const std::uint32_t seq = best.sequence;
    if (int qe = requeue(best.index); qe != 0) return device_error(qe, "VIDIOC_QBUF");
    if (!converted) {
      with_stats([](V4l2Stats& s) { ++s.corrupt; });
      return Frame{};
    }
    if (rebase) {
      // The driver counts from 0 again (reopened, restarted): continue the index from the last
      // one plus the frames the time between them stands for, so the gap shows as dropped frames.
      const std::int64_t missed = fps > 0 ? std::max<std::int64_t>(1, std::llround((time_s - last_frame_s) * fps)) : 1;
      index_offset = last_index + missed - static_cast<std::int64_t>(seq);
      rebase = false;
    }
    f.index = static_cast<std::int64_t>(seq) + index_offset;
    if (f.index <= last_index) {  // never backwards
      index_offset += last_index + 1 - f.index;
      f.index = last_index + 1;
    }
    f.time_s = time_s;
    last_index = f.index;
    last_frame_s = time_s;
    with_stats([](V4l2Stats& s) { ++s.frames; });
    return f;
  }
};

V4l2Camera::V4l2Camera(V4l2Options options, std::shared_ptr<V4l2Syscalls> sys, std::shared_ptr<const Clock> clock)
    : impl_(std::make_unique<Impl>()) {
  impl_->o = std::move(options);
  impl_->sys = std::move(sys);
  impl_->clock = std::move(clock);
  impl_->name = impl_->o.name;
  if (impl_->name.empty()) {
    impl_->name = impl_->o.path;
    if (impl_->name.empty()) impl_->name = "v4l2:" + impl_->match_text();
  }
}

V4l2Camera::~V4l2Camera() { close(); }

Status V4l2Camera::open() {
  Impl& i = *impl_;
  if (i.state != Impl::State::Closed) return Status::success();
  if (!i.sys) return Status::failure(i.name + ": no system call interface");
  if (!i.clock) return Status::failure(i.name + ": no clock");
  auto path = i.find_path();
  if (!path) return i.fail(path.error());
  i.last_index = -1;
  i.index_offset = 0;
  i.rebase = false;
  if (Status s = i.open_path(*path, /*keep=*/false); !s) {
    i.flush_retries();
    return s;
  }
  i.flush_retries();
  i.state = Impl::State::Streaming;
  return Status::success();
}

Result<Frame> V4l2Camera::grab(double timeout_s) {
  const double cpu0 = thread_cpu_s();
  Result<Frame> r = impl_->grab(timeout_s);
  impl_->flush_retries();
  const double cpu = thread_cpu_s() - cpu0;
  impl_->with_stats([&](V4l2Stats& s) { s.cpu_s += cpu; });
  return r;
}

void V4l2Camera::close() {
  impl_->teardown();
  impl_->state = Impl::State::Closed;
}

bool V4l2Camera::is_open() const { return impl_->state != Impl::State::Closed; }

CameraInfo V4l2Camera::info() const {
  std::lock_guard<std::mutex> l(impl_->stats_m);
  CameraInfo c = impl_->shown;
  c.name = impl_->name;
  if (c.width <= 0) c.width = impl_->o.width;
  if (c.height <= 0) c.height = impl_->o.height;
  if (!(c.fps > 0)) c.fps = impl_->o.fps;
  return c;
}

V4l2Stats V4l2Camera::stats() const {
  std::lock_guard<std::mutex> l(impl_->stats_m);
  return impl_->stats;
}

V4l2DeviceInfo V4l2Camera::device() const { return impl_->dev; }

}  // namespace palpation::hal
