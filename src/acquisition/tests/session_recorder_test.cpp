// SessionRecorder: what is submitted is on disk, pixel-exact, with its annotations and
// events; a slow encoder drops and counts instead of blocking; a full disk stops cleanly.
#include <acquisition/session_recorder.h>

#include "../../hal/tests/session_test_util.h"

#include <hal/session/session_reader.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <fstream>
#include <sstream>

namespace palpation::acquisition {
namespace {

namespace ht = hal::session::testing;

hal::session::SessionMetadata test_metadata() {
  hal::session::SessionMetadata m;
  m.fps = 30;
  m.force_rate_hz = 1000;
  m.left_camera = "test:left";
  m.right_camera = "test:right";
  m.force_sensor = "test";
  return m;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Feeds pairs 0..n-1 with their 1 kHz force, as a capture session would.
void feed(SessionRecorder& r, int n, std::uint64_t& serial) {
  for (int i = 0; i < n; ++i) {
    auto pair = ht::synthetic_pair(i);
    std::vector<hal::ForceSample> force;
    while (static_cast<double>(serial) / 1000.0 <= pair.right.time_s) force.push_back(ht::synthetic_force(serial++));
    pair.force = force.back();
    r.submit_force(force);
    r.submit_pair(pair);
    // The capture rounds come every ~30 ms; here a little slack lets the encoder keep up.
    for (int k = 0; k < 200 && r.stats().pending_pairs > 4; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

TEST(SessionRecorder, WritesEveryPairAndSamplePixelExactWithAnnotationsAndEvents) {
  const std::string dir = ht::scratch_dir("rec");
  SessionRecorderOptions o;
  auto r = SessionRecorder::start(dir, test_metadata(), "%YAML:1.0\n---\nimage_width: 96\n", o, nullptr);
  ASSERT_TRUE(r) << r.error();
  std::uint64_t serial = 0;
  feed(**r, 20, serial);
  (*r)->add_template(10 / 30.0 + 0.001, {0, "left", 40.5, 30.25, 64, 64, "tool tip"});
  feed(**r, 0, serial);
  (*r)->add_palpated_point(15 / 30.0 + 0.01, {0, 12, 13, "press 1: stiff"});
  (*r)->log_event("device", "right camera test: timeout");
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE((*r)->stop());
  const auto st = (*r)->stats();
  EXPECT_EQ(st.pairs_written, 20);
  EXPECT_EQ(st.pairs_dropped, 0);
  EXPECT_EQ(st.force_samples_written, static_cast<std::int64_t>(serial));
  EXPECT_FALSE(st.recording);
  EXPECT_GT(st.bytes_on_disk, 0u);

  auto s = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(s) << s.error();
  EXPECT_FALSE((*s)->truncated());
  EXPECT_EQ((*s)->metadata().video.codec, "HFYU");
  ASSERT_EQ((*s)->frames().size(), 20u);
  ASSERT_EQ((*s)->force_count(), static_cast<std::int64_t>(serial));
  hal::session::SessionVideoReader left(*s, hal::SourceId::Left), right(*s, hal::SourceId::Right);
  for (int i = 0; i < 20; ++i) {
    auto l = left.read(i);
    auto rr = right.read(i);
    ASSERT_TRUE(l && rr);
    EXPECT_TRUE(ht::same_pixels(*l, ht::synthetic_image(i, hal::SourceId::Left))) << i;
    EXPECT_TRUE(ht::same_pixels(*rr, ht::synthetic_image(i, hal::SourceId::Right))) << i;
  }
  ASSERT_EQ((*s)->metadata().templates.size(), 1u);
  EXPECT_EQ((*s)->metadata().templates[0].frame, 10);
  EXPECT_EQ((*s)->metadata().templates[0].label, "tool tip");
  ASSERT_EQ((*s)->metadata().palpated_points.size(), 1u);
  EXPECT_EQ((*s)->metadata().palpated_points[0].frame, 15);
  const std::string events = read_text(dir + "/events.csv");
  EXPECT_EQ(events.rfind("time_s,event,detail\n", 0), 0u) << events;
  EXPECT_NE(events.find(",start,"), std::string::npos) << events;
  EXPECT_NE(events.find(",device,right camera test: timeout"), std::string::npos) << events;
  EXPECT_NE(events.find(",closed,20 pairs"), std::string::npos) << events;
}

TEST(SessionRecorder, ABehindEncoderDropsAndCountsPairsInsteadOfBlocking) {
  const std::string dir = ht::scratch_dir("rec");
  SessionRecorderOptions o;
  o.max_pending_pairs = 1;
  o.codec = "FFV1";  // slower: the queue of one overflows
  auto r = SessionRecorder::start(dir, test_metadata(), "", o, nullptr);
  ASSERT_TRUE(r) << r.error();
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 60; ++i) (*r)->submit_pair(ht::synthetic_pair(i));
  const double submit_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(submit_s, 0.5) << "submitting must not wait for the encoder";
  ASSERT_TRUE((*r)->stop());
  const auto st = (*r)->stats();
  EXPECT_EQ(st.pairs_received, 60);
  EXPECT_GT(st.pairs_dropped, 0);
  EXPECT_EQ(st.pairs_written + st.pairs_dropped, 60);
  auto s = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(s) << s.error();
  EXPECT_EQ(static_cast<std::int64_t>((*s)->frames().size()), st.pairs_written);
  EXPECT_NE(read_text(dir + "/events.csv").find(",drop,"), std::string::npos);
}

TEST(SessionRecorder, StopsCleanlyWhenTheDiskIsAlmostFullAndKeepsWhatWasWritten) {
  const std::string dir = ht::scratch_dir("rec");
  SessionRecorderOptions o;
  o.disk_check_interval_s = 0.0;  // every round
  std::atomic<int> calls{0};
  o.free_bytes = [&calls](const std::string&) -> std::optional<std::uint64_t> {
    return ++calls > 12 ? (100ull << 20) : (10ull << 30);  // 10 GB, then 100 MB
  };
  auto r = SessionRecorder::start(dir, test_metadata(), "", o, nullptr);
  ASSERT_TRUE(r) << r.error();
  std::atomic<int> signalled{0};
  std::string reason;
  QObject::connect(r->get(), &SessionRecorder::stopped, r->get(), [&](const QString& why) {
    reason = why.toStdString();
    ++signalled;
  }, Qt::DirectConnection);
  std::uint64_t serial = 0;
  feed(**r, 30, serial);
  const Status stopped = (*r)->stop();
  EXPECT_FALSE(stopped);
  const auto st = (*r)->stats();
  EXPECT_EQ(signalled.load(), 1);
  EXPECT_NE(reason.find("disk almost full: 100 MB free"), std::string::npos) << reason;
  EXPECT_EQ(st.stop_reason, reason);
  EXPECT_GT(st.pairs_written, 0);
  EXPECT_LT(st.pairs_written, 30);
  auto s = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(s) << s.error();
  EXPECT_FALSE((*s)->truncated()) << "closed cleanly";
  EXPECT_EQ(static_cast<std::int64_t>((*s)->frames().size()), st.pairs_written);
  EXPECT_NE(read_text(dir + "/events.csv").find(",disk,"), std::string::npos);
}

TEST(SessionRecorder, TimesThatGoBackAreLeftOutSoTheSessionStillReads) {
  const std::string dir = ht::scratch_dir("rec");
  auto r = SessionRecorder::start(dir, test_metadata(), "", {}, nullptr);
  ASSERT_TRUE(r) << r.error();
  std::uint64_t serial = 0;
  feed(**r, 10, serial);
  auto back = ht::synthetic_pair(3);  // a capture restarted on an older clock
  back.index = 10;
  (*r)->submit_pair(back);
  (*r)->submit_force({ht::synthetic_force(5)});  // 5 ms: long before the last sample
  ASSERT_TRUE((*r)->stop());
  auto s = hal::session::SessionReader::open(dir);
  ASSERT_TRUE(s) << s.error();
  EXPECT_EQ((*s)->frames().size(), 10u);
  EXPECT_EQ((*s)->force_count(), static_cast<std::int64_t>(serial));
  EXPECT_NE(read_text(dir + "/events.csv").find("whose time went backwards"), std::string::npos)
      << read_text(dir + "/events.csv");
}

TEST(SessionRecorder, RefusesANonEmptyFolderAndALossyCodec) {
  const std::string dir = ht::scratch_dir("rec");
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/keep.txt") << "x";
  auto r = SessionRecorder::start(dir, test_metadata(), "", {}, nullptr);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().find("not empty"), std::string::npos) << r.error();
  SessionRecorderOptions o;
  o.codec = "MJPG";
  auto r2 = SessionRecorder::start(dir + "_2", test_metadata(), "", o, nullptr);
  ASSERT_FALSE(r2);
  EXPECT_NE(r2.error().find("HFYU or FFV1"), std::string::npos) << r2.error();
}

TEST(SessionRecorder, NoPairMeansNoSessionAndSaysSo) {
  const std::string dir = ht::scratch_dir("rec");
  auto r = SessionRecorder::start(dir, test_metadata(), "", {}, nullptr);
  ASSERT_TRUE(r) << r.error();
  (*r)->submit_force({ht::synthetic_force(1)});
  const Status s = (*r)->stop();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().find("no stereo pair arrived"), std::string::npos) << s.error();
}

}  // namespace
}  // namespace palpation::acquisition
