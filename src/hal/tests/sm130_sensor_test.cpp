// Sm130ForceSensor against the simulated sm130 server over a real 127.0.0.1 socket (ephemeral
// ports). Each test runs about a second of 1 kHz streaming.
#include <hal/sm130_sensor.h>
#include <hal/sm130_sim_server.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

using namespace palpation;
using namespace palpation::hal;

namespace {

// Rest peaks plus a slow differential pattern: serial -> wavelengths, exactly representable.
std::array<double, 4> pattern(std::uint64_t serial) {
  const double d = 0.001 * static_cast<double>(serial % 100);
  return {1535.0 + d, 1540.0 - d, 1545.0 + 0.5 * d, 1550.0};
}

struct Rig {
  std::unique_ptr<Sm130SimServer> server;
  std::shared_ptr<MonotonicClock> clock = std::make_shared<MonotonicClock>();
  std::unique_ptr<Sm130ForceSensor> sensor;

  explicit Rig(Sm130Options o = {}, Sm130SimServerOptions so = {}, FbgSampleSource src = pattern) {
    auto s = Sm130SimServer::start(so, std::move(src));
    EXPECT_TRUE(s) << s.error();
    server = std::move(*s);
    o.host = "127.0.0.1";
    o.port = server->port();
    sensor = std::make_unique<Sm130ForceSensor>(o, clock);
  }

  // Reads for `seconds`, calling `during(t)` once per read with the elapsed time.
  std::vector<ForceSample> stream(double seconds, const std::function<void(double)>& during = {}) {
    std::vector<ForceSample> all;
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (t > seconds) break;
      if (during) during(t);
      auto r = sensor->read(0.05);
      if (r) all.insert(all.end(), r->begin(), r->end());
      std::this_thread::sleep_for(std::chrono::milliseconds(10));  // a 30 ms capture round, shortened
    }
    return all;
  }
};

void expect_every_serial_once(const std::vector<ForceSample>& all, std::uint64_t allowed_gaps = 0) {
  ASSERT_FALSE(all.empty());
  std::uint64_t gaps = 0;
  for (std::size_t i = 1; i < all.size(); ++i) {
    ASSERT_GT(all[i].serial, all[i - 1].serial) << "repeat or reorder at " << i;
    gaps += all[i].serial - all[i - 1].serial - 1;
  }
  EXPECT_LE(gaps, allowed_gaps);
}

}  // namespace

TEST(Sm130Sensor, StreamsEverySampleOnceAt1kHz) {
  Sm130Options o;
  Rig rig(o);
  ASSERT_TRUE(rig.sensor->open());
  EXPECT_NE(rig.sensor->identity().find("sm130"), std::string::npos) << rig.sensor->identity();
  const auto all = rig.stream(1.0);
  rig.sensor->close();
  expect_every_serial_once(all);
  EXPECT_LT(all.front().serial, 100u);  // (what the server buffered before open() is skipped)
  // 1 kHz for ~1 s (the last few may still be in flight).
  EXPECT_GE(all.size(), 900u);
  EXPECT_LE(all.size(), 1100u);
  EXPECT_EQ(all.size(), all.back().serial - all.front().serial + 1);
  // Wavelengths arrive as sent; without a calibration there is no force.
  const auto want = pattern(all[123].serial);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(all[123].wavelength_nm[static_cast<std::size_t>(i)], want[static_cast<std::size_t>(i)], 1e-6);
  EXPECT_FALSE(all[123].force_valid);
  EXPECT_TRUE(std::isnan(all[123].f_n));
  // Times on our clock, 1 ms apart (the instrument's clock mapped), never after receipt.
  EXPECT_NEAR((all[850].time_s - all[50].time_s) / 800.0, 0.001, 2e-5);
  EXPECT_LE(all.back().time_s, rig.clock->now_s());
  const auto st = rig.sensor->stats();
  EXPECT_EQ(st.gaps, 0u);
  EXPECT_EQ(st.garbage + st.truncated + st.wrong_channel_count + st.bad_wavelength, 0u);
}

TEST(Sm130Sensor, SkipsTheBacklogBufferedBeforeOpen) {
  Rig rig;
  std::this_thread::sleep_for(std::chrono::milliseconds(400));  // the instrument buffers ~400 samples
  ASSERT_TRUE(rig.sensor->open());
  const double opened_s = rig.clock->now_s();
  const auto all = rig.stream(0.4);
  rig.sensor->close();
  ASSERT_GE(all.size(), 300u);
  EXPECT_GE(all.front().serial, 390u);
  EXPECT_GE(rig.sensor->stats().stale_skipped, 350u);
  EXPECT_EQ(all.size(), all.back().serial - all.front().serial + 1);
  // Times as acquired (1 ms apart), not as a burst of receipts, and not before open().
  EXPECT_NEAR((all[250].time_s - all[50].time_s) / 200.0, 0.001, 5e-5);
  EXPECT_GE(all.front().time_s, opened_s - 0.005);
}

TEST(Sm130Sensor, ReconnectsAfterADroppedLinkWithoutLosingSamples) {
  Sm130Options o;
  o.backoff_initial_s = 0.02;
  Rig rig(o);
  ASSERT_TRUE(rig.sensor->open());
  bool dropped = false;
  const auto all = rig.stream(1.0, [&](double t) {
    if (!dropped && t > 0.3) {
      rig.server->drop_connection();
      dropped = true;
    }
  });
  const auto st = rig.sensor->stats();
  rig.sensor->close();
  EXPECT_GE(st.link_losses, 1u);
  EXPECT_GE(st.connects, 2u);
  EXPECT_GE(rig.server->connections(), 2u);
  expect_every_serial_once(all);  // the instrument buffered while we were away
  EXPECT_GE(all.size(), 850u);
}

TEST(Sm130Sensor, DetectsAStalledLinkAndRecovers) {
  Sm130Options o;
  o.dead_link_s = 0.2;
  o.backoff_initial_s = 0.02;
  Rig rig(o);
  ASSERT_TRUE(rig.sensor->open());
  bool stalled = false;
  bool saw_link_down = false;
  std::vector<ForceSample> all;
  const auto t0 = std::chrono::steady_clock::now();
  for (;;) {
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (t > 1.3) break;
    if (!stalled && t > 0.2) {
      rig.server->stall(0.5);
      stalled = true;
    }
    const auto before = std::chrono::steady_clock::now();
    auto r = rig.sensor->read(0.05);
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - before).count();
    EXPECT_LT(waited, 0.045 + 0.05);  // never blocks (much) beyond the timeout
    if (r) all.insert(all.end(), r->begin(), r->end());
    else saw_link_down = saw_link_down || r.error().find("link") != std::string::npos;
  }
  const auto st = rig.sensor->stats();
  rig.sensor->close();
  EXPECT_TRUE(saw_link_down);
  EXPECT_GE(st.link_losses, 1u);
  EXPECT_GE(st.connects, 2u);
  expect_every_serial_once(all);
  EXPECT_GE(all.size(), 1100u);
}

TEST(Sm130Sensor, RefusesAndCountsBadFramesAndKeepsStreaming) {
  Sm130Options o;
  Rig rig(o);
  ASSERT_TRUE(rig.sensor->open());
  bool done = false;
  const auto all = rig.stream(0.8, [&](double t) {
    if (!done && t > 0.2) {
      rig.server->send_truncated(3);
      rig.server->send_garbage(4);
      rig.server->send_wrong_channels(2);
      rig.server->send_bad_wavelength(2);
      done = true;
    }
  });
  const auto st = rig.sensor->stats();
  rig.sensor->close();
  EXPECT_GE(st.truncated, 3u);
  EXPECT_GE(st.garbage, 4u);
  EXPECT_EQ(st.wrong_channel_count, 2u);
  EXPECT_EQ(st.bad_wavelength, 2u);
  // A refused reply's sample is lost (a gap) unless the instrument sends it again as its newest
  // (it had nothing newer when asked next); garbage before a reply loses nothing.
  EXPECT_LE(st.gaps, 7u);
  EXPECT_EQ(all.size() + st.gaps, all.back().serial - all.front().serial + 1);
  expect_every_serial_once(all, 7);
  EXPECT_GE(all.size(), 650u);
}

TEST(Sm130Sensor, ForceFromTheModelTareAndFlags) {
  // A steady load: differential shifts of +-0.1 nm on gratings 1 and 3.
  const auto loaded = [](std::uint64_t) { return std::array<double, 4>{1535.1, 1540.0, 1544.9, 1550.0}; };
  Sm130Options o;
  o.calibrated = true;
  o.calibration.rest_wavelength_nm = {1535.0, 1540.0, 1545.0, 1550.0};
  o.calibration.matrix_n_per_nm << 50, 0, -50, 0, 0, 50, 0, -50;
  o.safety_max_n = 5.0;
  o.max_force_n = 8.0;
  Rig rig(o, {}, loaded);
  ASSERT_TRUE(rig.sensor->open());
  auto first = rig.stream(0.15);
  ASSERT_FALSE(first.empty());
  const ForceSample& s = first.back();
  ASSERT_TRUE(s.force_valid);
  EXPECT_NEAR(s.fx_n, 10.0, 1e-6);  // 50 N/nm * (0.1 - (-0.1))
  EXPECT_NEAR(s.fy_n, 0.0, 1e-6);
  EXPECT_TRUE(s.out_of_range);      // 10 N beyond the 8 N range
  EXPECT_GT(rig.sensor->stats().over_safety_max, 0u);

  rig.sensor->tare(50);
  EXPECT_TRUE(rig.sensor->tare_pending());
  (void)rig.stream(0.2);
  EXPECT_FALSE(rig.sensor->tare_pending());
  EXPECT_NEAR(rig.sensor->calibration().rest_wavelength_nm[0], 1535.1, 1e-6);
  const auto after = rig.stream(0.1);
  ASSERT_FALSE(after.empty());
  EXPECT_NEAR(after.back().f_n, 0.0, 1e-6);
  EXPECT_FALSE(after.back().out_of_range);
  rig.sensor->close();
}

TEST(Sm130Sensor, OpenFailsWithAReasonWhenNobodyListens) {
  auto probe = Sm130SimServer::start({}, pattern);
  ASSERT_TRUE(probe);
  const int port = (*probe)->port();
  (*probe)->stop();
  probe->reset();  // the port is closed now
  Sm130Options o;
  o.port = port;
  o.connect_timeout_s = 0.3;
  Sm130ForceSensor sensor(o, std::make_shared<MonotonicClock>());
  const auto t0 = std::chrono::steady_clock::now();
  const Status st = sensor.open();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().find("sm130://127.0.0.1:" + std::to_string(port)), std::string::npos) << st.error();
  EXPECT_FALSE(sensor.is_open());
  EXPECT_FALSE(sensor.read(0.01));
}

TEST(Sm130Sensor, ClockMapperFollowsTheFastestDelivery) {
  DeviceClockMapper m(0.0);
  EXPECT_DOUBLE_EQ(m.map(100.0, 10.003), 10.003);  // offset -89.997
  EXPECT_DOUBLE_EQ(m.map(100.001, 10.0045), 10.004);  // faster delivery than the first: never late
  EXPECT_NEAR(m.map(100.002, 10.0048), 10.0048, 1e-9);    // faster still: the offset follows it down
}
