// The V4L2 camera backend against the kernel-like emulator. Most tests run the emulator on a
// virtual clock (poll() moves it on instead of sleeping), so they take no real time.
#include <hal/v4l2_camera.h>
#include <hal/v4l2_emulator.h>

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <opencv2/imgproc.hpp>

#include <fcntl.h>
#include <poll.h>
#include <memory>
#include <set>
#include <string>

namespace palpation::hal {
namespace {

struct Bench {
  std::shared_ptr<ManualClock> clock = std::make_shared<ManualClock>(100.0);
  std::shared_ptr<V4l2Emulator> emu = std::make_shared<V4l2Emulator>(clock);

  std::unique_ptr<V4l2Camera> camera(V4l2Options o) { return std::make_unique<V4l2Camera>(std::move(o), emu, clock); }
  std::unique_ptr<V4l2Camera> camera_at(const std::string& path) {
    V4l2Options o;
    o.path = path;
    return camera(o);
  }
};

EmulatedGrabber grabber(std::vector<std::uint32_t> formats, std::string serial = "EMU0001") {
  EmulatedGrabber g;
  g.formats = std::move(formats);
  g.serial = std::move(serial);
  g.rates = {30};
  return g;
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

double mean_abs_diff(const cv::Mat& a, const cv::Mat& b, int first_row = 16) {
  cv::Mat d;
  cv::absdiff(a.rowRange(first_row, a.rows), b.rowRange(first_row, b.rows), d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2]) / 3.0;
}

TEST(V4l2Camera, NegotiatesBgrThenRgbThenYuyvThenMjpeg) {
  struct Case {
    std::vector<std::uint32_t> offered;
    std::string expect;
  };
  const Case cases[] = {
      {{V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_RGB24, V4L2_PIX_FMT_BGR24}, "BGR3 "},
      {{V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_RGB24}, "RGB3 "},
      {{V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV}, "YUYV "},
      {{V4L2_PIX_FMT_MJPEG}, "MJPG "},
  };
  for (const auto& c : cases) {
    Bench b;
    const std::string path = b.emu->add(grabber(c.offered));
    auto cam = b.camera_at(path);
    ASSERT_TRUE(cam->open()) << c.expect;
    EXPECT_EQ(cam->stats().format.rfind(c.expect, 0), 0u) << cam->stats().format;
    auto f = cam->grab(1.0);
    ASSERT_TRUE(f) << f.error();
    EXPECT_EQ(f->image.type(), CV_8UC3);
    EXPECT_EQ(f->image.size(), cv::Size(640, 480));
  }
}

TEST(V4l2Camera, UnsupportedFormatIsAOneLineError) {
  Bench b;
  const std::string path = b.emu->add(grabber({V4L2_PIX_FMT_NV12}));
  auto cam = b.camera_at(path);
  Status s = cam->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "no usable pixel format")) << s.error();
  EXPECT_TRUE(has(s.error(), "NV12")) << s.error();
  EXPECT_FALSE(cam->is_open());
}

TEST(V4l2Camera, PrefersTheAskedSizeAndRate) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.sizes = {{1280, 720}, {640, 480}, {800, 600}};
  g.rates = {30, 60};
  const std::string path = b.emu->add(g);
  V4l2Options o;
  o.path = path;
  o.width = 800;
  o.height = 600;
  o.fps = 60;
  auto cam = b.camera(o);
  ASSERT_TRUE(cam->open());
  EXPECT_EQ(cam->info().width, 800);
  EXPECT_EQ(cam->info().height, 600);
  EXPECT_DOUBLE_EQ(cam->info().fps, 60.0);
  // Without a wish: the largest size, the highest rate.
  cam->close();
  auto any = b.camera_at(path);
  ASSERT_TRUE(any->open());
  EXPECT_EQ(any->info().width, 1280);
  EXPECT_DOUBLE_EQ(any->info().fps, 60.0);
}

TEST(V4l2Camera, YuyvConvertsToTheBgrPattern) {
  Bench b;
  const std::string path = b.emu->add(grabber({V4L2_PIX_FMT_YUYV}));
  auto cam = b.camera_at(path);
  ASSERT_TRUE(cam->open());
  std::set<std::uint32_t> seen;
  for (int i = 0; i < 5; ++i) {
    auto f = cam->grab(1.0);
    ASSERT_TRUE(f) << f.error();
    const PatternStamp st = read_test_pattern(f->image);
    ASSERT_TRUE(st.ok);
    seen.insert(st.frame);
    cv::Mat expect;
    render_test_pattern(expect, 640, 480, st.frame, st.mode);
    EXPECT_LT(mean_abs_diff(f->image, expect), 1.5);  // BT.601 round trip: rounding only
    cv::Mat d;
    cv::absdiff(f->image.rowRange(16, 480), expect.rowRange(16, 480), d);
    double max_diff = 0;
    cv::minMaxLoc(d.reshape(1), nullptr, &max_diff);
    EXPECT_LE(max_diff, 4.0);
  }
  EXPECT_EQ(seen.size(), 5u);  // moving: every frame is another one
}

TEST(V4l2Camera, BgrAndRgbArrivePixelExact) {
  for (std::uint32_t f : {V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_RGB24}) {
    Bench b;
    auto cam = b.camera_at(b.emu->add(grabber({f})));
    ASSERT_TRUE(cam->open());
    auto frame = cam->grab(1.0);
    ASSERT_TRUE(frame) << frame.error();
    const PatternStamp st = read_test_pattern(frame->image);
    ASSERT_TRUE(st.ok);
    cv::Mat expect;
    render_test_pattern(expect, 640, 480, st.frame, st.mode);
    EXPECT_EQ(cv::norm(frame->image, expect, cv::NORM_INF), 0.0);
  }
}

TEST(V4l2Camera, MjpegIsDecoded) {
  Bench b;
  auto cam = b.camera_at(b.emu->add(grabber({V4L2_PIX_FMT_MJPEG})));
  ASSERT_TRUE(cam->open());
  auto f = cam->grab(1.0);
  ASSERT_TRUE(f) << f.error();
  ASSERT_EQ(f->image.size(), cv::Size(640, 480));
  const PatternStamp st = read_test_pattern(f->image);
  ASSERT_TRUE(st.ok);
  cv::Mat expect;
  render_test_pattern(expect, 640, 480, st.frame, st.mode);
  EXPECT_LT(mean_abs_diff(f->image, expect), 4.0);
}

TEST(V4l2Camera, TimestampsAreTheBuffersOnTheSessionClock) {
  Bench b;
  auto cam = b.camera_at(b.emu->add(grabber({V4L2_PIX_FMT_YUYV})));
  ASSERT_TRUE(cam->open());
  const double t0 = b.clock->now_s();
  auto f1 = cam->grab(1.0);
  auto f2 = cam->grab(1.0);
  ASSERT_TRUE(f1 && f2);
  EXPECT_NEAR(f2->time_s - f1->time_s, 1.0 / 30.0, 2e-6);
  EXPECT_GT(f1->time_s, t0);
  EXPECT_LE(f2->time_s, b.clock->now_s());
  EXPECT_EQ(f2->index, f1->index + 1);
}

TEST(V4l2Camera, FramesLostWithoutAQueuedBufferShowAsSequenceGaps) {
  Bench b;
  auto cam = b.camera_at(b.emu->add(grabber({V4L2_PIX_FMT_YUYV})));
  ASSERT_TRUE(cam->open());
  auto f1 = cam->grab(1.0);
  ASSERT_TRUE(f1);
  // Nobody grabs for 10.5 frame periods: the 4 queued buffers take 4 frames, 6 find none.
  b.clock->advance_s(10.5 / 30.0);
  auto f2 = cam->grab(1.0);
  ASSERT_TRUE(f2);
  EXPECT_EQ(f2->index, f1->index + 4);  // the newest of the four that waited
  EXPECT_EQ(cam->stats().superseded, 3);
  auto f3 = cam->grab(1.0);
  ASSERT_TRUE(f3);
  EXPECT_EQ(f3->index, f1->index + 11);  // the six lost frames are a gap
  EXPECT_EQ(cam->stats().lost, 6);
  EXPECT_EQ(b.emu->stats("EMU0001").frames_lost, 6);
}

TEST(V4l2Camera, MissingDeviceSaysSo) {
  Bench b;
  auto cam = b.camera_at("/dev/video7");
  Status s = cam->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "no such device")) << s.error();
  V4l2Options o;
  o.match_serial = "V2U999";
  auto by_serial = b.camera(o);
  s = by_serial->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "no video capture device with serial 'V2U999'")) << s.error();
  auto again = by_serial->grab(0.1);
  ASSERT_FALSE(again);
  EXPECT_TRUE(has(again.error(), "not open"));
}

TEST(V4l2Camera, BusyDeviceSaysEbusy) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.busy = true;
  Status s = b.camera_at(b.emu->add(g))->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "busy (EBUSY)")) << s.error();
  // Two cameras on one device: the second finds the queue owned by the first.
  Bench c;
  const std::string path = c.emu->add(grabber({V4L2_PIX_FMT_YUYV}));
  auto first = c.camera_at(path);
  ASSERT_TRUE(first->open());
  s = c.camera_at(path)->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "EBUSY")) << s.error();
  EXPECT_TRUE(first->grab(1.0));
}

TEST(V4l2Camera, EintrAndEagainAreRetried) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.eintr_polls = 3;
  g.eagain_dqbufs = 2;
  auto cam = b.camera_at(b.emu->add(g));
  ASSERT_TRUE(cam->open());
  auto f = cam->grab(1.0);
  ASSERT_TRUE(f) << f.error();
  EXPECT_GE(cam->stats().retries, 5);
}

TEST(V4l2Camera, NoFrameWithinTheTimeoutIsATimeout) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.no_signal_at_s = 0.0;  // no signal at the grabber's input: nothing comes
  auto cam = b.camera_at(b.emu->add(g));
  ASSERT_TRUE(cam->open());
  const double t0 = b.clock->now_s();
  auto f = cam->grab(0.25);
  ASSERT_FALSE(f);
  EXPECT_TRUE(has(f.error(), "timeout after 0.25 s")) << f.error();
  EXPECT_NEAR(b.clock->now_s() - t0, 0.25, 0.002);
  EXPECT_EQ(cam->stats().timeouts, 1);
  EXPECT_TRUE(cam->is_open());
}

TEST(V4l2Camera, OlderEpiphanDriversStopWithoutSignalAndTheStreamRestarts) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.no_signal_at_s = 0.2;
  g.signal_at_s = 0.5;
  g.err_on_nosignal = true;
  auto cam = b.camera_at(b.emu->add(g));
  ASSERT_TRUE(cam->open());
  std::string eio;
  int after = 0;
  for (int i = 0; i < 60 && after < 3; ++i) {
    auto f = cam->grab(0.1);
    if (!f && has(f.error(), "v4l2_err_on_nosignal=0")) eio = f.error();
    if (f && b.clock->now_s() - 100.0 > 0.5) ++after;
    if (!f) b.clock->advance_s(0.03);
  }
  EXPECT_FALSE(eio.empty());
  EXPECT_TRUE(has(eio, "EIO")) << eio;
  EXPECT_EQ(after, 3);  // streaming again once the signal is back
}

TEST(V4l2Camera, UnplugIsReportedOnceAndTheSameGrabberIsReopenedWhenItReturns) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV}, "V2U424242");
  g.unplug_at_s = 0.5;
  g.replug_at_s = 1.0;
  const std::string path = b.emu->add(g);
  V4l2Options o;
  o.match_serial = "V2U424242";
  auto cam = b.camera(o);
  ASSERT_TRUE(cam->open());
  EXPECT_EQ(cam->device().path, path);
  std::set<std::string> errors;
  std::int64_t last_index = -1, jump = 0;
  int frames_after = 0;
  for (int i = 0; i < 200 && frames_after < 5; ++i) {
    auto f = cam->grab(0.25);
    if (!f) {
      errors.insert(f.error());
      EXPECT_TRUE(cam->is_open());  // the capture thread goes on
      b.clock->advance_s(0.03);     // the next capture round
      continue;
    }
    if (last_index >= 0) jump = std::max(jump, f->index - last_index);
    last_index = f->index;
    if (b.clock->now_s() - 100.0 > 1.0) ++frames_after;
  }
  ASSERT_EQ(errors.size(), 1u);  // one message, repeated unchanged while it is away
  EXPECT_TRUE(has(*errors.begin(), "unplugged (ENODEV")) << *errors.begin();
  EXPECT_TRUE(has(*errors.begin(), "serial V2U424242")) << *errors.begin();
  EXPECT_EQ(frames_after, 5);
  EXPECT_NE(cam->device().path, path);  // it came back as another /dev/videoN, found by its serial
  EXPECT_EQ(cam->stats().unplugs, 1);
  EXPECT_EQ(cam->stats().reconnects, 1);
  EXPECT_GE(jump, 14);  // the ~0.5 s away shows as ~15 dropped frames
  EXPECT_LE(jump, 40);
}

TEST(V4l2Camera, OldModeFramesAfterASourceChangeAreDropped) {
  Bench b;
  EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
  g.mode_change_at_s = 0.3;
  g.old_mode_frames = 3;
  auto cam = b.camera_at(b.emu->add(g));
  ASSERT_TRUE(cam->open());
  int new_mode = 0;
  for (int i = 0; i < 30; ++i) {
    auto f = cam->grab(1.0);
    ASSERT_TRUE(f) << f.error();
    const PatternStamp st = read_test_pattern(f->image);
    ASSERT_TRUE(st.ok);
    if (f->time_s >= 100.3) {
      EXPECT_EQ(st.mode, 1) << "an old-mode frame after the change at " << f->time_s;
    }
    if (st.mode == 1) ++new_mode;
  }
  EXPECT_GT(new_mode, 10);
  EXPECT_EQ(cam->stats().mode_changes, 1);
  EXPECT_EQ(cam->stats().settle_dropped, 3);
}

TEST(V4l2Camera, TwoGrabbersOnOneBusLackBandwidth) {
  Bench b;
  for (const char* serial : {"A1", "B2"}) {
    EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV}, serial);
    g.sizes = {{1920, 1080}};
    g.rates = {60};
    g.usb_bus = 2;
    b.emu->add(g);
  }
  auto left = b.camera_at("/dev/video0");
  ASSERT_TRUE(left->open());
  auto right = b.camera_at("/dev/video1");
  Status s = right->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "not enough USB bandwidth")) << s.error();
  EXPECT_TRUE(has(s.error(), "ENOSPC")) << s.error();
}

TEST(V4l2Discovery, ListsNodesLinksAndFormats) {
  Bench b;
  EmulatedGrabber g1 = grabber({V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG}, "V2U100001");
  g1.sizes = {{640, 480}, {1920, 1080}};
  g1.rates = {60, 30};
  EmulatedGrabber g2 = grabber({V4L2_PIX_FMT_YUYV}, "V2U100002");
  g2.bus_info = "usb-0000:00:14.0-2";
  b.emu->add(g1);
  b.emu->add(g2);
  const V4l2Listing l = list_v4l2_devices(*b.emu);
  ASSERT_EQ(l.devices.size(), 2u);
  const V4l2DeviceInfo& d = l.devices[0];
  EXPECT_EQ(d.path, "/dev/video0");
  EXPECT_EQ(d.by_id, "/dev/v4l/by-id/usb-Epiphan_Systems_Inc._DVI2USB_3.0_V2U100001-video-index0");
  EXPECT_EQ(d.by_path, "/dev/v4l/by-path/pci-0000:00:14.0-usb-0:1:1.0-video-index0");
  EXPECT_EQ(d.serial, "V2U100001");
  EXPECT_EQ(d.card, "DVI2USB 3.0");
  EXPECT_EQ(d.bus, "usb-0000:00:14.0-1");
  EXPECT_EQ(d.driver, "uvcvideo");
  ASSERT_EQ(d.formats.size(), 2u);
  EXPECT_EQ(fourcc_text(d.formats[0].fourcc), "YUYV");
  EXPECT_TRUE(d.formats[1].compressed);
  ASSERT_EQ(d.formats[0].sizes.size(), 2u);
  EXPECT_EQ(d.formats[0].sizes[1].width, 1920);
  EXPECT_EQ(d.formats[0].sizes[1].fps, (std::vector<double>{60.0, 30.0}));
  EXPECT_EQ(l.devices[1].serial, "V2U100002");
  EXPECT_EQ(serial_from_by_id("usb-Epiphan_Systems_Inc._DVI2USB_3.0_V2U100001-video-index0"), "V2U100001");
  EXPECT_EQ(serial_from_by_id("/dev/video0"), "");
}

TEST(V4l2Discovery, OpensByLinkCardAndPortAndRefusesAmbiguity) {
  Bench b;
  b.emu->add(grabber({V4L2_PIX_FMT_YUYV}, "V2U1"));
  EmulatedGrabber g2 = grabber({V4L2_PIX_FMT_YUYV}, "V2U2");
  g2.bus_info = "usb-0000:00:14.0-2";
  b.emu->add(g2);
  auto by_id = b.camera_at("/dev/v4l/by-id/usb-Epiphan_Systems_Inc._DVI2USB_3.0_V2U2-video-index0");
  ASSERT_TRUE(by_id->open());
  EXPECT_EQ(by_id->device().path, "/dev/video1");
  by_id->close();
  V4l2Options port;
  port.match_bus = "usb-0000:00:14.0-2";
  auto by_port = b.camera(port);
  ASSERT_TRUE(by_port->open());
  EXPECT_EQ(by_port->device().serial, "V2U2");
  by_port->close();
  V4l2Options card;
  card.match_card = "DVI2USB";
  Status s = b.camera(card)->open();
  ASSERT_FALSE(s);
  EXPECT_TRUE(has(s.error(), "2 devices match card 'DVI2USB'")) << s.error();
}

TEST(V4l2Emulator, KernelErrorCodes) {
  Bench b;
  const std::string path = b.emu->add(grabber({V4L2_PIX_FMT_YUYV}));
  EXPECT_EQ(b.emu->open("/dev/video9", O_RDWR).err, ENOENT);
  const SysResult fd = b.emu->open(path, O_RDWR | O_NONBLOCK);
  ASSERT_TRUE(fd.ok());
  const int f = static_cast<int>(fd.value);
  v4l2_fmtdesc d{};
  d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  d.index = 1;
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_ENUM_FMT, &d).err, EINVAL);  // past the end
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_DQBUF, &buf).err, EINVAL);  // not streaming
  v4l2_requestbuffers rb{};
  rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  rb.memory = V4L2_MEMORY_USERPTR;
  rb.count = 4;
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_REQBUFS, &rb).err, EINVAL);  // MMAP only
  rb.memory = V4L2_MEMORY_MMAP;
  ASSERT_TRUE(b.emu->ioctl(f, VIDIOC_REQBUFS, &rb).ok());
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_S_FMT, &fmt).err, EBUSY);  // buffers exist
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  ASSERT_TRUE(b.emu->ioctl(f, VIDIOC_STREAMON, &type).ok());
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_DQBUF, &buf).err, EAGAIN);  // nothing queued, nothing done
  EXPECT_EQ(b.emu->ioctl(f, 0x12345678ul, &buf).err, ENOTTY);
  b.emu->unplug("EMU0001");
  v4l2_capability cap{};
  EXPECT_EQ(b.emu->ioctl(f, VIDIOC_QUERYCAP, &cap).err, ENODEV);
  short rev = 0;
  ASSERT_TRUE(b.emu->poll(f, POLLIN, 0, &rev).ok());
  EXPECT_TRUE(rev & POLLERR);
  EXPECT_TRUE(b.emu->close(f).ok());
  EXPECT_TRUE(b.emu->list_dir("/dev").empty());
}

TEST(V4l2Emulator, PacesAt30And60HzOnItsClock) {
  for (int fps : {30, 60}) {
    Bench b;
    EmulatedGrabber g = grabber({V4L2_PIX_FMT_YUYV});
    g.rates = {fps};
    auto cam = b.camera_at(b.emu->add(g));
    ASSERT_TRUE(cam->open());
    const double t0 = b.clock->now_s();
    int n = 0;
    while (b.clock->now_s() - t0 < 1.0 - 1e-9) {
      ASSERT_TRUE(cam->grab(1.0));
      ++n;
    }
    EXPECT_NEAR(n, fps, 1);
    EXPECT_EQ(cam->stats().lost, 0);
  }
}

TEST(V4l2EmulatorName, ParsesTheOptions) {
  auto n = parse_v4l2_emulator_name("v4l2-emulator:fps=60,format=MJPG,size=800x600,unplug=2,replug=3,mode_change=1.5,busy", 1);
  ASSERT_TRUE(n) << n.error();
  EXPECT_EQ(n->grabber.rates, std::vector<int>{60});
  EXPECT_EQ(n->grabber.formats, std::vector<std::uint32_t>{V4L2_PIX_FMT_MJPEG});
  EXPECT_EQ(n->grabber.sizes.front(), cv::Size(800, 600));
  EXPECT_DOUBLE_EQ(n->grabber.unplug_at_s, 2.0);
  EXPECT_DOUBLE_EQ(n->grabber.replug_at_s, 3.0);
  EXPECT_DOUBLE_EQ(n->grabber.mode_change_at_s, 1.5);
  EXPECT_TRUE(n->grabber.busy);
  EXPECT_EQ(n->grabber.serial, "EMU0002");
  EXPECT_EQ(n->camera.match_serial, "EMU0002");
  EXPECT_EQ(n->camera.width, 800);
  auto plain = parse_v4l2_emulator_name("v4l2-emulator:", 0);
  ASSERT_TRUE(plain) << plain.error();
  EXPECT_EQ(plain->grabber.formats, std::vector<std::uint32_t>{V4L2_PIX_FMT_YUYV});
}

TEST(V4l2EmulatorName, BadOptionsGiveOneClearLine) {
  const std::pair<const char*, const char*> cases[] = {
      {"v4l2-emulator:fps=45", "fps=45: use 30 or 60"},
      {"v4l2-emulator:format=NV12", "format=NV12"},
      {"v4l2-emulator:size=640", "size=640"},
      {"v4l2-emulator:size=641x480", "even W"},
      {"v4l2-emulator:unplug=soon", "unplug=soon"},
      {"v4l2-emulator:replug=3", "without unplug"},
      {"v4l2-emulator:unplug=3,replug=2", "replug must come after unplug"},
      {"v4l2-emulator:speed=fast", "unknown option 'speed'"},
      {"v4l2-emulator:busy=1", "'busy' takes no value"},
      {"v4l2-emulator:fps", "'fps' needs a value"},
      {"v4l2-emulator:fps=30,fps=60", "given twice"},
  };
  for (const auto& [name, part] : cases) {
    auto r = parse_v4l2_emulator_name(name, 0);
    ASSERT_FALSE(r) << name;
    EXPECT_TRUE(has(r.error(), part)) << r.error();
    EXPECT_TRUE(has(r.error(), std::string("camera '") + name + "'")) << r.error();
    EXPECT_EQ(r.error().find('\n'), std::string::npos);
  }
}

}  // namespace
}  // namespace palpation::hal
