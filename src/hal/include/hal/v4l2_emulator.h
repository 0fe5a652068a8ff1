#pragma once
// A kernel-like V4L2 emulator behind the system-call seam (hal/v4l2_syscalls.h): the real
// V4l2Camera runs unchanged against it in the tests, in the benchmark and behind the
// `v4l2-emulator:` device name (so the workstation and `palpation record` can be tried end to
// end without a grabber).
//
// What it models, like a UVC / Epiphan driver with videobuf2 (docs/acquisition.md "V4L2"):
//  - the nodes: /dev/videoN per grabber, /dev/v4l/by-id/usb-VENDOR_PRODUCT_SERIAL-video-index0
//    and /dev/v4l/by-path/pci-...-usb-0:PORT:1.0-video-index0 links; open() of a missing node
//    ENOENT;
//  - the ioctl state machine and its error codes: QUERYCAP, ENUM_FMT / ENUM_FRAMESIZES /
//    ENUM_FRAMEINTERVALS (EINVAL past the end or for what is not offered), G/S/TRY_FMT (the
//    driver adjusts to what it offers; EBUSY once buffers exist or another handle owns the
//    queue), G/S_PARM, REQBUFS (MMAP only; EBUSY while streaming or mapped), QUERYBUF, QBUF,
//    DQBUF (EAGAIN when nothing is done on a non-blocking handle, EINVAL when not streaming),
//    STREAMON / STREAMOFF, SUBSCRIBE_EVENT / DQEVENT (V4L2_EVENT_SOURCE_CHANGE), ENOTTY for the
//    rest, ENODEV for everything on a handle whose device was unplugged;
//  - the buffer queue: a frame that finds no queued buffer is lost, and the sequence number
//    still counts it (a gap); buffers stamped with the frame's time on CLOCK_MONOTONIC;
//  - pacing on a clock at the negotiated rate (30 or 60 Hz): the source runs on its own grid
//    from the first open, so two grabbers are not in phase;
//  - a source mode change (the event, then old_mode_frames frames of the old mode), no signal
//    (nothing delivered; with err_on_nosignal, as older Epiphan drivers, DQBUF fails with EIO
//    until the stream is restarted), unplug (ENODEV, POLLERR) and replug (under a new
//    /dev/videoN: reopening must go by serial or port), another program holding the device
//    (EBUSY), and USB bandwidth per bus (ENOSPC on STREAMON when the streams on one bus need
//    more than it carries).
// Frames are a moving test pattern (colour bars shifted 4 px per frame) with the source frame
// number and mode stamped in the top rows (read_test_pattern), so consumers can check content.
//
// Time: with no virtual clock the emulator runs on CLOCK_MONOTONIC and poll() sleeps until the
// next frame; with a ManualClock, poll() moves that clock on to the next event instead of
// sleeping (fast, deterministic single-threaded tests). Thread-safe.

#include <core/clock.h>
#include <core/result.h>
#include <hal/v4l2_camera.h>
#include <hal/v4l2_syscalls.h>

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace palpation::hal {

struct EmulatedGrabber {
  std::string card = "DVI2USB 3.0";
  std::string driver = "uvcvideo";
  std::string vendor_product = "Epiphan_Systems_Inc._DVI2USB_3.0";  // by-id: usb-<this>_<serial>-video-index0
  std::string serial = "EMU0001";
  std::string bus_info = "usb-0000:00:14.0-1";  // QUERYCAP bus_info: the USB port
  int usb_bus = 1;                              // streams on one bus share its bandwidth
  double bus_capacity_bytes_s = 400e6;          // what a USB 3.0 bus carries for video, roughly
  std::vector<std::uint32_t> formats;           // offered pixel formats; empty: YUYV, MJPG
  std::vector<cv::Size> sizes = {{640, 480}};   // offered sizes (every format); width even, >= 160; height >= 32
  std::vector<int> rates = {60, 30};            // offered rates, Hz
  // Script, in seconds after the grabber was first opened; negative: never.
  double unplug_at_s = -1.0;
  double replug_at_s = -1.0;
  double mode_change_at_s = -1.0;
  int old_mode_frames = 3;       // frames of the old mode after a mode change
  double no_signal_at_s = -1.0;  // from then on no frames (until signal_at_s)
  double signal_at_s = -1.0;
  bool err_on_nosignal = false;  // older Epiphan drivers (v4l2_err_on_nosignal=1): EIO without a signal
  bool busy = false;             // another program holds it: S_FMT and REQBUFS fail with EBUSY
  int eintr_polls = 0;           // the first N poll() calls fail with EINTR
  int eagain_dqbufs = 0;         // the first N DQBUFs with a buffer ready fail with EAGAIN anyway
};

struct EmulatorStats {
  std::int64_t frames_filled = 0;   // frames written into queued buffers
  std::int64_t frames_lost = 0;     // frames that found no queued buffer
  double fill_cpu_s = 0.0;          // CPU time spent rendering frames (on the callers' threads)
};

class V4l2Emulator final : public V4l2Syscalls {
 public:
  explicit V4l2Emulator(std::shared_ptr<ManualClock> virtual_clock = nullptr);
  ~V4l2Emulator() override;

  // Plugs a grabber in as the next /dev/videoN; returns that path.
  std::string add(EmulatedGrabber grabber);
  // Immediate script steps (the tests), by serial.
  void unplug(const std::string& serial);
  void replug(const std::string& serial);
  void change_mode(const std::string& serial);
  EmulatorStats stats(const std::string& serial) const;
  EmulatorStats total_stats() const;

  SysResult open(const std::string& path, int flags) override;
  SysResult close(int fd) override;
  SysResult ioctl(int fd, unsigned long request, void* arg) override;
  SysResult mmap(int fd, std::size_t length, std::int64_t offset, void** address) override;
  SysResult munmap(void* address, std::size_t length) override;
  SysResult poll(int fd, short events, int timeout_ms, short* revents) override;
  std::vector<std::string> list_dir(const std::string& dir) override;
  std::string resolve(const std::string& path) override;
  double monotonic_now_s() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The test pattern of source frame `frame` in mode `mode` (what the emulator sends, in BGR).
void render_test_pattern(cv::Mat& bgr, int width, int height, std::int64_t frame, int mode = 0);
struct PatternStamp {
  bool ok = false;         // the stamp reads cleanly
  std::uint32_t frame = 0;  // source frame number mod 65536
  int mode = 0;             // source mode mod 16
};
PatternStamp read_test_pattern(const cv::Mat& bgr);

// `v4l2-emulator:` with comma-separated options fps=30|60, format=YUYV|BGR3|RGB3|MJPG,
// size=WxH, unplug=S, replug=S, mode_change=S, busy, nosignal=S, signal=S, err_on_nosignal,
// bus=N (grabbers given the same N share one USB bus), serial=TEXT. `ordinal` (0 left, 1 right)
// gives the default serial and USB port. The camera options open it by serial, as in the field.
struct EmulatorDeviceName {
  EmulatedGrabber grabber;
  V4l2Options camera;
};
Result<EmulatorDeviceName> parse_v4l2_emulator_name(const std::string& name, int ordinal);
inline constexpr char kV4l2EmulatorPrefix[] = "v4l2-emulator:";

}  // namespace palpation::hal
