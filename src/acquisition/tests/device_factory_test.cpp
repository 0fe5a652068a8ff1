#include <acquisition/device_factory.h>
#include <hal/force_calibration.h>
#include <hal/sm130_sim_server.h>

#include <gtest/gtest.h>

#include <QDir>
#include <QThread>
#include <QTemporaryDir>

namespace palpation::acquisition {
namespace {

TEST(DeviceNames, CamerasParse) {
  EXPECT_EQ(parse_camera_name("sim")->kind, DeviceKind::Sim);
  auto v4l2 = parse_camera_name("/dev/video3");
  ASSERT_TRUE(v4l2);
  EXPECT_EQ(v4l2->kind, DeviceKind::V4l2);
  EXPECT_EQ(v4l2->path, "/dev/video3");
  QTemporaryDir dir;
  auto session = parse_camera_name(dir.path().toStdString());
  ASSERT_TRUE(session);
  EXPECT_EQ(session->kind, DeviceKind::Session);
  auto bad = parse_camera_name("webcam");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("camera 'webcam': unknown device"), std::string::npos) << bad.error();
}

TEST(DeviceNames, ForceSensorsParse) {
  auto sm = parse_force_name("sm130://10.0.0.5");
  ASSERT_TRUE(sm);
  EXPECT_EQ(sm->kind, DeviceKind::Sm130);
  EXPECT_EQ(sm->host, "10.0.0.5");
  EXPECT_EQ(sm->port, 1852);  // sm130 default
  sm = parse_force_name("sm130://interrogator.local:5001");
  ASSERT_TRUE(sm);
  EXPECT_EQ(sm->host, "interrogator.local");
  EXPECT_EQ(sm->port, 5001);
  auto usb = parse_force_name("usb:1a2B:00ff");
  ASSERT_TRUE(usb);
  EXPECT_EQ(usb->kind, DeviceKind::Usb);
  EXPECT_EQ(usb->vid, 0x1a2b);
  EXPECT_EQ(usb->pid, 0x00ff);

  for (const char* bad : {"sm130://", "sm130://host:0", "sm130://host:99999", "sm130://host:12x", "usb:12345:1",
                          "usb:zz:01", "usb:1234", "ati-gamma"}) {
    auto r = parse_force_name(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_NE(r.error().find(std::string("'") + bad + "'"), std::string::npos) << r.error();
  }
}

TEST(DeviceNames, V4l2NamesParse) {
  auto emu = parse_camera_name("v4l2-emulator:fps=60,format=YUYV,unplug=2,replug=3", 1);
  ASSERT_TRUE(emu) << emu.error();
  EXPECT_EQ(emu->kind, DeviceKind::V4l2Emulator);
  EXPECT_EQ(emu->v4l2.match_serial, "EMU0002");
  EXPECT_DOUBLE_EQ(emu->emulated.unplug_at_s, 2.0);
  auto bad = parse_camera_name("v4l2-emulator:fps=50");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("fps=50: use 30 or 60"), std::string::npos) << bad.error();
  auto match = parse_camera_name("v4l2:serial=V2U123,size=1920x1080,fps=60,format=YUYV");
  ASSERT_TRUE(match) << match.error();
  EXPECT_EQ(match->kind, DeviceKind::V4l2);
  EXPECT_EQ(match->v4l2.match_serial, "V2U123");
  EXPECT_EQ(match->v4l2.width, 1920);
  EXPECT_DOUBLE_EQ(match->v4l2.fps, 60.0);
  for (const char* b : {"v4l2:", "v4l2:colour=red", "v4l2:serial", "v4l2:size=big", "v4l2:fps=0,serial=1"}) {
    auto r = parse_camera_name(b);
    ASSERT_FALSE(r) << b;
    EXPECT_NE(r.error().find(std::string("camera '") + b + "'"), std::string::npos) << r.error();
  }
}

TEST(DeviceFactory, V4l2DevicesAreBuiltAndAMissingOneFailsAtOpen) {
  auto clock = std::make_shared<MonotonicClock>();
  DeviceSelection sel;
  sel.camera_left = "/dev/video-palpation-test-missing";
  sel.force = "none";
  auto r = make_rig_devices(sel, clock);
  ASSERT_TRUE(r) << r.error();
  EXPECT_FALSE(r->cameras_simulated);
  Status s = r->devices.left->open();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("no such device"), std::string::npos) << s.error();
}

TEST(DeviceFactory, EmulatedGrabbersStreamTheTestPattern) {
  auto clock = std::make_shared<MonotonicClock>();
  DeviceSelection sel;
  sel.camera_left = "v4l2-emulator:fps=60";
  sel.camera_right = "v4l2-emulator:fps=60,format=MJPG,size=320x240";
  sel.force = "none";
  auto r = make_rig_devices(sel, clock);
  ASSERT_TRUE(r) << r.error();
  EXPECT_FALSE(r->sim_rig);  // nothing simulated: no rig built
  EXPECT_NE(r->description.find("emulated grabber"), std::string::npos) << r->description;
  EXPECT_DOUBLE_EQ(r->devices.left->info().fps, 60.0);
  for (auto* cam : {r->devices.left.get(), r->devices.right.get()}) {
    ASSERT_TRUE(cam->open());
    auto f = cam->grab(0.5);
    ASSERT_TRUE(f) << f.error();
    EXPECT_TRUE(palpation::hal::read_test_pattern(f->image).ok);
    // The buffer's CLOCK_MONOTONIC time on the session clock: not after now, and not another
    // time base (those differ by hours or decades). Not tighter: under a sanitizer the first
    // MJPEG frame takes a few tenths of a second from its timestamp to grab().
    EXPECT_LE(f->time_s, clock->now_s());
    EXPECT_NEAR(f->time_s, clock->now_s(), 1.0);
    cam->close();
  }
  EXPECT_EQ(r->devices.right->info().width, 320);
}

TEST(DeviceFactory, SessionFolderMustNotBeMixedWithLiveDevices) {
  QTemporaryDir dir;
  DeviceSelection sel;
  sel.force = dir.path().toStdString();  // cameras stay sim
  auto r = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("same folder"), std::string::npos) << r.error();
}

TEST(DeviceFactory, EmptyFolderIsNotASession) {
  QTemporaryDir dir;
  DeviceSelection sel;
  sel.camera_left = sel.camera_right = sel.force = dir.path().toStdString();
  auto r = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_FALSE(r);  // either "not supported yet" or the session reader's own message
  EXPECT_FALSE(r.error().empty());
}

TEST(DeviceFactory, SimDevicesShareOneRig) {
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  auto clock = std::make_shared<ManualClock>(0.5);
  auto r = make_rig_devices(sel, clock);
  ASSERT_TRUE(r) << r.error();
  ASSERT_TRUE(r->sim_rig);
  ASSERT_TRUE(r->devices.left && r->devices.right && r->devices.force);
  EXPECT_NE(r->description.find("phantom"), std::string::npos);
  ASSERT_TRUE(r->devices.left->open());
  auto f = r->devices.left->grab(0.1);
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->image.cols, r->sim_rig->model().width);
  EXPECT_EQ(f->image.rows, r->sim_rig->model().height);
  sel.force = "none";
  r = make_rig_devices(sel, clock);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->devices.force);
}

// sm130://: the TCP interrogator backend against the simulated sm130 server on 127.0.0.1.
TEST(DeviceFactory, Sm130StreamsFromTheSimulatedInterrogator) {
  auto server = palpation::hal::Sm130SimServer::start({}, [](std::uint64_t s) {
    return std::array<double, 4>{1535.0 + 1e-4 * static_cast<double>(s % 10), 1540.0, 1545.0, 1550.0};
  });
  ASSERT_TRUE(server) << server.error();
  QTemporaryDir dir;
  const std::string calib = dir.path().toStdString() + "/force_calib.yaml";
  palpation::hal::FbgCalibration cal;
  cal.matrix_n_per_nm << 10, 0, -10, 0, 0, 10, 0, -10;
  ASSERT_TRUE(palpation::hal::save_fbg_calibration(calib, cal));
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  sel.force = "sm130://127.0.0.1:" + std::to_string((*server)->port());
  sel.force_calib = calib;
  auto r = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(r) << r.error();
  ASSERT_TRUE(r->devices.force);
  EXPECT_EQ(r->devices.force->info().name, sel.force);
  EXPECT_NE(r->description.find("sm130"), std::string::npos) << r->description;
  ASSERT_TRUE(r->devices.force->open());
  std::vector<palpation::hal::ForceSample> all;
  for (int i = 0; i < 200 && all.size() < 100; ++i) {  // ~0.1 s at 1 kHz
    auto s = r->devices.force->read(0.1);
    if (s) all.insert(all.end(), s->begin(), s->end());
    QThread::msleep(10);
  }
  r->devices.force->close();
  ASSERT_GE(all.size(), 100u);
  EXPECT_TRUE(all.back().force_valid);  // the calibration file was applied
  for (std::size_t i = 1; i < all.size(); ++i) EXPECT_EQ(all[i].serial, all[i - 1].serial + 1);

  // A broken calibration file, or one for a device that has its own force, is refused.
  sel.force_calib = dir.path().toStdString() + "/missing.yaml";
  auto bad = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("--force-calib"), std::string::npos) << bad.error();
  sel.force = "sim";
  sel.force_calib = calib;
  bad = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("applies to an interrogator"), std::string::npos) << bad.error();
}

TEST(DeviceNames, UsbOptionsAndTheImonEmulatorParse) {
  auto usb = parse_force_name("usb:0403:6001,bus=3,address=17,serial=FT9X");
  ASSERT_TRUE(usb) << usb.error();
  EXPECT_EQ(usb->kind, DeviceKind::Usb);
  EXPECT_EQ(usb->vid, 0x0403);
  EXPECT_EQ(usb->usb_bus, 3);
  EXPECT_EQ(usb->usb_address, 17);
  EXPECT_EQ(usb->usb_serial, "FT9X");
  auto emu = parse_force_name("imon-emulator:");
  ASSERT_TRUE(emu) << emu.error();
  EXPECT_EQ(emu->kind, DeviceKind::ImonEmulator);
  emu = parse_force_name("imon-emulator:pixels=256,rate=500,unplug=1.5,replug=2.5");
  ASSERT_TRUE(emu) << emu.error();
  EXPECT_EQ(emu->options, "pixels=256,rate=500,unplug=1.5,replug=2.5");
  for (const char* bad : {"usb:0403:6001,bus=1", "usb:0403:6001,speed=2", "usb:0403:6001,bus=x,address=1",
                          "imon-emulator:pixels=300", "imon-emulator:rate", "imon-emulator:unplug=2,replug=1",
                          "imon-emulator:colour=red"}) {
    auto r = parse_force_name(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_NE(r.error().find(std::string("'") + bad + "'"), std::string::npos) << r.error();
  }
}

// usb:VID:PID is the real libusb backend: here there is no such device, and opening says so in one line.
TEST(DeviceFactory, UsbWithoutTheDeviceFailsWithOneLine) {
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  sel.force = "usb:1234:5678";
  auto r = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(r) << r.error();
  ASSERT_TRUE(r->devices.force);
  EXPECT_EQ(r->devices.force->info().name, "usb:1234:5678");
  EXPECT_NE(r->description.find("I-MON USB spectrometer 1234:5678"), std::string::npos) << r->description;
  const Status s = r->devices.force->open();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("no USB device 1234:5678 found"), std::string::npos) << s.error();
  EXPECT_EQ(s.error().find('\n'), std::string::npos);
  EXPECT_FALSE(r->devices.force->is_open());
}

// imon-emulator: the byte-level I-MON emulator behind the real backend, with --force-calib.
TEST(DeviceFactory, ImonEmulatorStreamsForceThroughTheUsbBackend) {
  QTemporaryDir dir;
  const std::string calib = dir.path().toStdString() + "/force_calib.yaml";
  palpation::hal::FbgCalibration cal;
  cal.rest_wavelength_nm = {1530.0, 1540.0, 1550.0, 1560.0};
  cal.matrix_n_per_nm << 10, 0, -10, 0, 0, 10, 0, -10;
  ASSERT_TRUE(palpation::hal::save_fbg_calibration(calib, cal));
  DeviceSelection sel;
  sel.sim.seconds = 2.0;
  sel.force = "imon-emulator:pixels=256";
  sel.force_calib = calib;
  auto r = make_rig_devices(sel, std::make_shared<MonotonicClock>());
  ASSERT_TRUE(r) << r.error();
  EXPECT_NE(r->description.find("I-MON emulator (calibration"), std::string::npos) << r->description;
  ASSERT_TRUE(r->devices.force->supports_tare());
  ASSERT_TRUE(r->devices.force->open());
  std::vector<palpation::hal::ForceSample> all;
  for (int i = 0; i < 100 && all.size() < 50; ++i) {
    auto s = r->devices.force->read(0.05);
    if (s) all.insert(all.end(), s->begin(), s->end());
  }
  r->devices.force->close();
  ASSERT_GE(all.size(), 50u);
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(all[i].serial, i);
    EXPECT_TRUE(all[i].force_valid);
    EXPECT_NEAR(all[i].wavelength_nm[0], 1530.0, 0.16);  // the default trajectory: +/- 150 pm
  }
}

}  // namespace
}  // namespace palpation::acquisition
