// ImonForceSensor against the byte-level I-MON emulator through the real FTDI port code: the
// init exchange, every spectrum kept once in order, misbehaviour refused and counted, an unplug
// reported once and recovered, permission and absent-device messages, tare and force.
// Short emulated runs (well under a second each).
#include <hal/imon_emulator.h>
#include <hal/imon_sensor.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

namespace palpation::hal {
namespace {

struct Rig {
  std::shared_ptr<ImonEmulator> emu;
  std::unique_ptr<ImonForceSensor> sensor;
};

Rig make_rig(ImonEmulatorOptions eo = {}, ImonOptions so = {}) {
  Rig r;
  r.emu = ImonEmulator::create(eo);
  FtdiPortOptions p;
  p.selector.vid = eo.vid;
  p.selector.pid = eo.pid;
  so.name = "imon-emulator:";
  so.dead_link_s = 0.3;
  r.sensor = std::make_unique<ImonForceSensor>(so, std::make_shared<MonotonicClock>(),
                                               std::make_unique<FtdiSerialPort>(r.emu, p));
  return r;
}

// Reads for `seconds`, every sample appended.
void collect(ImonForceSensor& s, double seconds, std::vector<ForceSample>& out) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    auto r = s.read(0.03);
    if (r) out.insert(out.end(), r->begin(), r->end());
  }
}

// Stops the emulator's measurements, then reads until nothing more comes: afterwards every
// spectrum the emulator delivered has had its chance to become a sample (no race with close()).
void drain(Rig& r, std::vector<ForceSample>& out) {
  r.emu->hold(true);
  for (int quiet = 0; quiet < 3;) {
    auto s = r.sensor->read(0.05);
    if (s) {
      out.insert(out.end(), s->begin(), s->end());
      quiet = 0;
    } else {
      ++quiet;
    }
  }
  r.sensor->close();
}

// Sample i must be the emulator's i-th delivered spectrum (none lost, none twice, in order)
// within the fit's accuracy at the emulator's noise (40 counts).
void expect_on_trajectory(const ImonEmulator& emu, const std::vector<ForceSample>& got, double tol_pm = 5.0) {
  double worst = 0.0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].serial, i);
    const auto truth = emu.true_wavelengths_nm(i);
    for (int k = 0; k < 4; ++k) worst = std::max(worst, std::abs(got[i].wavelength_nm[k] - truth[k]) * 1e3);
    if (i > 0) {
      ASSERT_GE(got[i].time_s, got[i - 1].time_s);
    }
  }
  EXPECT_LT(worst, tol_pm);
}

TEST(ImonSensor, InitExchangeReadsTheDevicesIdentity) {
  for (int pixels : {256, 512}) {
    ImonEmulatorOptions eo;
    eo.pixels = pixels;
    Rig r = make_rig(eo);
    ASSERT_TRUE(r.sensor->open());
    const ImonIdentity id = r.sensor->identity();
    EXPECT_EQ(id.pixels, pixels);
    EXPECT_EQ(id.serial, "IMON-EMU-0001");
    EXPECT_NE(id.idn.find("Ibsen Photonics,I-MON-" + std::to_string(pixels)), std::string::npos) << id.idn;
    EXPECT_NEAR(id.range_nm[0], 1510.0, 1e-3);
    for (int k = 0; k < 6; ++k) EXPECT_DOUBLE_EQ(id.polynomial.c[k], r.emu->polynomial().c[k]);
    EXPECT_TRUE(r.sensor->stats().connected);
  }
}

TEST(ImonSensor, StreamsEverySpectrumOnceOnItsTrajectory) {
  ImonEmulatorOptions eo;
  eo.rate_hz = 1000.0;
  Rig r = make_rig(eo);
  ASSERT_TRUE(r.sensor->open());
  std::vector<ForceSample> got;
  collect(*r.sensor, 0.5, got);
  drain(r, got);
  ASSERT_GT(got.size(), 150u);  // 1 kHz emulated; the 2-core CI machine under load does far fewer
  EXPECT_EQ(got.size(), r.emu->spectra_delivered());
  expect_on_trajectory(*r.emu, got);
  for (const auto& s : got) {
    EXPECT_FALSE(s.force_valid);  // no calibration: wavelengths only
    EXPECT_TRUE(std::isnan(s.f_n));
    EXPECT_FALSE(s.out_of_range);
  }
  const ImonStats st = r.sensor->stats();
  EXPECT_EQ(st.samples, got.size());
  EXPECT_EQ(st.naks + st.truncated + st.garbage + st.peak_refused, 0u);  // (drain() causes BELL timeouts: not counted here)
}

TEST(ImonSensor, NakGarbageAndTruncationAreRefusedCountedAndTheStreamGoesOn) {
  Rig r = make_rig();
  ASSERT_TRUE(r.sensor->open());
  std::vector<ForceSample> got;
  collect(*r.sensor, 0.05, got);
  r.emu->nak_next(3);
  r.emu->garbage_next(4);
  r.emu->truncate_next(2);
  collect(*r.sensor, 0.6, got);
  drain(r, got);
  const ImonStats st = r.sensor->stats();
  EXPECT_EQ(st.naks, 3u);
  EXPECT_GE(st.garbage, 4u);
  EXPECT_EQ(st.truncated, 2u);
  // The truncated spectra never became samples; every whole one did, once, in order.
  EXPECT_EQ(got.size(), r.emu->spectra_delivered());
  expect_on_trajectory(*r.emu, got);
  EXPECT_GT(got.size(), 100u);
}

TEST(ImonSensor, UnplugIsReportedOnceAndTheDeviceIsTakenBackWhenItReturns) {
  ImonEmulatorOptions eo;
  eo.unplug_at_s = 0.15;
  eo.replug_at_s = 0.45;
  Rig r = make_rig(eo);
  ASSERT_TRUE(r.sensor->open());
  std::vector<ForceSample> got;
  std::vector<std::string> failures;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(900);
  while (std::chrono::steady_clock::now() < end) {
    auto s = r.sensor->read(0.03);
    if (s) got.insert(got.end(), s->begin(), s->end());
    else failures.push_back(s.error());
  }
  drain(r, got);
  const ImonStats st = r.sensor->stats();
  EXPECT_EQ(st.unplugs, 1u);
  EXPECT_GE(st.reopens, 1u);
  ASSERT_FALSE(failures.empty());
  const std::string unplugged = "imon-emulator:: device unplugged; waiting for it to return";
  EXPECT_NE(std::find(failures.begin(), failures.end(), unplugged), failures.end());
  for (const auto& f : failures)  // the same line while it is away, never one per retry ("not found")
    EXPECT_TRUE(f == unplugged || f.find("timeout after") != std::string::npos) << f;
  EXPECT_EQ(got.size(), r.emu->spectra_delivered());
  expect_on_trajectory(*r.emu, got);
  // Samples before and after the gap.
  ASSERT_GT(got.size(), 20u);
  double biggest_step = 0.0;
  for (std::size_t i = 1; i < got.size(); ++i) biggest_step = std::max(biggest_step, got[i].time_s - got[i - 1].time_s);
  EXPECT_GT(biggest_step, 0.2);  // the unplugged 0.3 s
}

TEST(ImonSensor, PermissionDeniedAndAbsentDeviceFailWithOneLine) {
  ImonEmulatorOptions eo;
  eo.permission_denied = true;
  Rig r = make_rig(eo);
  Status s = r.sensor->open();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("permission denied opening USB device 0403:6001"), std::string::npos) << s.error();
  EXPECT_NE(s.error().find("udev rule in docs/force.md"), std::string::npos) << s.error();
  EXPECT_EQ(r.sensor->stats().permission_errors, 1u);
  EXPECT_FALSE(r.sensor->is_open());

  ImonEmulatorOptions other;
  other.pid = 0x6014;
  auto emu = ImonEmulator::create(other);
  FtdiPortOptions p;
  p.selector.vid = 0x0403;
  p.selector.pid = 0x6001;
  ImonOptions so;
  so.name = "usb:0403:6001";
  ImonForceSensor absent(so, std::make_shared<MonotonicClock>(), std::make_unique<FtdiSerialPort>(emu, p));
  s = absent.open();
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error(), "usb:0403:6001: no USB device 0403:6001 found");
}

TEST(ImonSensor, ForceTareAndSafetyFlags) {
  // Peaks held still, shifted so that the calibration reads a steady force.
  ImonEmulatorOptions eo;
  eo.trajectory = [](std::uint64_t) { return std::array<double, 4>{1530.1, 1540.0, 1549.9, 1560.0}; };
  ImonOptions so;
  so.calibrated = true;
  so.calibration.rest_wavelength_nm = {1530.0, 1540.0, 1550.0, 1560.0};
  so.calibration.matrix_n_per_nm << 20, 0, -20, 0, 0, 20, 0, -20;
  so.safety_max_n = 3.0;
  so.max_force_n = 20.0;
  Rig r = make_rig(eo, so);
  ASSERT_TRUE(r.sensor->open());
  std::vector<ForceSample> before;
  collect(*r.sensor, 0.1, before);
  ASSERT_GT(before.size(), 10u);
  // shifts (0.1, 0, -0.1, 0) minus their mean 0: fx = 20 * 0.1 + 20 * 0.1 = 4 N
  EXPECT_NEAR(before.back().fx_n, 4.0, 0.05);
  EXPECT_TRUE(before.back().force_valid);
  EXPECT_GT(r.sensor->stats().over_safety_max, 0u);
  ASSERT_TRUE(r.sensor->tare(20));
  std::vector<ForceSample> after;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (r.sensor->tare_pending() && std::chrono::steady_clock::now() < end) collect(*r.sensor, 0.02, after);
  ASSERT_FALSE(r.sensor->tare_pending());
  after.clear();
  collect(*r.sensor, 0.05, after);
  ASSERT_FALSE(after.empty());
  EXPECT_NEAR(after.back().f_n, 0.0, 0.05);
  EXPECT_NEAR(r.sensor->calibration().rest_wavelength_nm[0], 1530.1, 2e-3);
}

}  // namespace
}  // namespace palpation::hal
