#pragma once
// CameraDevice for a V4L2 video capture device: the Epiphan DVI2USB grabbers that bring the
// stereo endoscope's two DVI outputs into the workstation (thesis 2.2), or any UVC/V4L2 camera.
// All kernel access goes through hal::V4l2Syscalls, so the same code runs against the kernel and
// against the emulator (hal/v4l2_emulator.h). docs/acquisition.md "V4L2" has the whole story.
//
// open(): finds the device (a path, a /dev/v4l/by-id link, or the card name / bus info / serial),
// VIDIOC_QUERYCAP (video capture + streaming I/O), ENUM_FMT / ENUM_FRAMESIZES / ENUM_FRAMEINTERVALS,
// S_FMT preferring BGR24, RGB24, then YUYV (converted to BGR), then MJPEG (decoded), S_PARM for the
// rate, REQBUFS with an mmap ring of >= 4 buffers, QBUF all, STREAMON.
//
// grab(timeout): poll() up to the timeout, DQBUF every buffer that is ready, keep the newest (the
// older ones are superseded: the 30 ms capture round takes one frame), convert it to BGR, QBUF
// the buffer back. Frame::time_s is the buffer's CLOCK_MONOTONIC timestamp mapped onto the session
// clock; Frame::index comes from the buffer's sequence number, so frames the consumer never saw
// show as index gaps. EINTR and EAGAIN are retried. Faults are one-line errors: no such device,
// busy (EBUSY: another program holds it), no usable format, timeout, not enough USB bandwidth
// (ENOSPC on STREAMON). An unplug mid-stream (ENODEV, or EIO on a node that is gone) is reported
// with one message, repeated unchanged while the device is away; the camera stays open
// (is_open() true) and looks for the same device (same serial or same USB port) at most every
// reopen_interval_s, so the capture thread goes on once it is back and its next grab succeeds.
// After a source mode change (V4L2_EVENT_SOURCE_CHANGE) the next settle_frames frames are dropped
// (the Epiphan grabbers deliver a few frames of the old mode).
//
// Used by one thread at a time (the grabber thread); stats() and info() may be read from any
// thread, device() only from the grabbing one.

#include <core/clock.h>
#include <core/result.h>
#include <hal/devices.h>
#include <hal/v4l2_syscalls.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace palpation::hal {

struct V4l2Options {
  // Which device: a path ("/dev/video0", "/dev/v4l/by-id/usb-...-video-index0"), or empty and
  // one or more of the matches below (the only device whose fields contain them).
  std::string path;
  std::string match_card;    // VIDIOC_QUERYCAP card, e.g. "DVI2USB 3.0"
  std::string match_bus;     // VIDIOC_QUERYCAP bus_info, e.g. "usb-0000:00:14.0-2" (the USB port)
  std::string match_serial;  // the serial in the /dev/v4l/by-id link (usb-VENDOR_PRODUCT_SERIAL-video-index0)
  int width = 0;             // preferred size; 0: the largest the format offers
  int height = 0;
  double fps = 0.0;          // preferred rate; 0: the highest offered at that size
  std::uint32_t fourcc = 0;  // force one pixel format (V4L2_PIX_FMT_*); 0: BGR24, RGB24, YUYV, MJPEG in that order
  int buffers = 4;           // mmap ring size (at least 4)
  double reopen_interval_s = 0.5;  // after an unplug: look for the device again at most this often
  int settle_frames = 3;     // frames dropped after a source mode change
  std::string name;          // for info() and messages; default: the path or the matches
};

struct V4l2Stats {
  std::int64_t frames = 0;          // frames delivered by grab()
  std::int64_t lost = 0;            // sequence gaps: frames the driver had no queued buffer for
  std::int64_t superseded = 0;      // dequeued but replaced by a newer one in the same grab()
  std::int64_t corrupt = 0;         // V4L2_BUF_FLAG_ERROR, short buffers, undecodable JPEG
  std::int64_t settle_dropped = 0;  // old-mode frames dropped after a source change
  std::int64_t mode_changes = 0;
  std::int64_t timeouts = 0;
  std::int64_t retries = 0;         // EINTR / EAGAIN retried
  std::int64_t unplugs = 0;
  std::int64_t reconnects = 0;
  double cpu_s = 0.0;               // CPU time of the calling thread inside grab() (CLOCK_THREAD_CPUTIME_ID)
  std::string format;               // what was negotiated, e.g. "YUYV 640x480 @ 60 Hz, 4 buffers"
  std::string last_problem;
};

// One format of a device with its sizes and, per size, its frame rates.
struct V4l2FrameSize {
  int width = 0;
  int height = 0;
  std::vector<double> fps;  // discrete rates, highest first (empty: not enumerated)
};
struct V4l2Format {
  std::uint32_t fourcc = 0;
  std::string description;
  bool compressed = false;
  std::vector<V4l2FrameSize> sizes;
};
struct V4l2DeviceInfo {
  std::string path;     // /dev/videoN
  std::string by_id;    // /dev/v4l/by-id/... link to it, empty if none
  std::string by_path;  // /dev/v4l/by-path/... link to it, empty if none
  std::string serial;   // from the by-id link, empty if none
  std::string card;
  std::string bus;
  std::string driver;
  std::vector<V4l2Format> formats;
};
struct V4l2Listing {
  std::vector<V4l2DeviceInfo> devices;            // video capture devices with streaming I/O
  std::vector<std::pair<std::string, std::string>> skipped;  // other /dev/video* nodes: path, why
};

// Every /dev/video* node through the seam: capture devices with their formats, the rest skipped
// with a reason (metadata nodes of UVC cameras, output devices, permission denied, ...).
V4l2Listing list_v4l2_devices(V4l2Syscalls& sys);
// "YUYV", "MJPG", "BGR3" (printable fourcc).
std::string fourcc_text(std::uint32_t fourcc);
// The serial in a by-id link name ("usb-Epiphan_Systems_Inc._DVI2USB_3.0_V2U12345-video-index0" -> "V2U12345").
std::string serial_from_by_id(const std::string& link);

class V4l2Camera final : public CameraDevice {
 public:
  V4l2Camera(V4l2Options options, std::shared_ptr<V4l2Syscalls> sys, std::shared_ptr<const Clock> clock);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  Status open() override;
  Result<Frame> grab(double timeout_s) override;
  void close() override;
  bool is_open() const override;
  CameraInfo info() const override;

  V4l2Stats stats() const;
  // The device it opened (path, card, bus, serial); empty before open().
  V4l2DeviceInfo device() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::hal
