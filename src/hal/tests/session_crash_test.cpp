// Crash safety and refusal: a recording SIGKILLed mid-write replays everything written up
// to about a second before; a newer format_version is refused; damaged files are reported.
#include "session_test_util.h"

#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace palpation;
using namespace palpation::hal;
using namespace palpation::hal::session;
using namespace palpation::hal::session::testing;

namespace {

constexpr double kFps = 30.0;

// Child: records in real time at 30 fps (1 kHz force in 33-sample chunks), reporting each
// written pair on `fd`, until it is killed.
[[noreturn]] void record_until_killed(const std::string& dir, int fd) {
  auto opt = small_options(96, 64, 15);  // 0.5 s segments
  opt.parallel_encode = false;
  auto w = SessionWriter::create(dir, opt);
  if (!w.ok()) _exit(3);
  std::uint64_t serial = 0;
  auto t0 = std::chrono::steady_clock::now();
  for (int k = 0;; ++k) {
    std::vector<ForceSample> chunk;
    while (static_cast<double>(serial) / 1000.0 < (k + 1) / kFps) chunk.push_back(synthetic_force(serial++));
    StereoPair p = synthetic_pair(k, kFps);
    p.force = nearest_force_sample(chunk, p.time_s());
    if (!(*w)->write_force(chunk).ok() || !(*w)->write_pair(p).ok()) _exit(4);
    std::int32_t written = k;
    if (::write(fd, &written, sizeof written) != sizeof written) _exit(5);
    std::this_thread::sleep_until(t0 + std::chrono::microseconds(static_cast<long>((k + 1) * 1e6 / kFps)));
  }
}

struct KillResult {
  int last_written = -1;
};

KillResult record_and_kill(const std::string& dir, int kill_after_frame, int extra_delay_ms) {
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    record_until_killed(dir, fds[1]);
  }
  ::close(fds[1]);
  KillResult kr;
  std::int32_t k = -1;
  while (kr.last_written < kill_after_frame && ::read(fds[0], &k, sizeof k) == sizeof k) kr.last_written = k;
  std::this_thread::sleep_for(std::chrono::milliseconds(extra_delay_ms));  // land inside some write
  ::kill(pid, SIGKILL);
  while (::read(fds[0], &k, sizeof k) == sizeof k) kr.last_written = k;  // pairs finished before the kill
  int status = 0;
  ::waitpid(pid, &status, 0);
  ::close(fds[0]);
  EXPECT_TRUE(WIFSIGNALED(status)) << "child exited with " << WEXITSTATUS(status) << " instead of being killed";
  return kr;
}

}  // namespace

class SessionCrash : public ::testing::TestWithParam<int> {};

TEST_P(SessionCrash, KilledRecordingReplaysAllButTheLastSecond) {
  const std::string dir = scratch_dir("kill");
  const int kill_after = GetParam();  // around and between segment boundaries (15 frames)
  KillResult kr = record_and_kill(dir, kill_after, 7 * (kill_after % 4));
  ASSERT_GE(kr.last_written, kill_after);

  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  const SessionReader& s = **r;
  EXPECT_TRUE(s.truncated());
  EXPECT_FALSE(s.metadata().complete);
  const auto frames = static_cast<int>(s.frames().size());
  const std::vector<ForceSample> force = s.load_force().value();
  std::printf("killed after pair %d: %d pairs and %zu force samples replayable\n", kr.last_written, frames,
              force.size());
  // Everything up to about a second before the kill is there ...
  EXPECT_GE(frames, kr.last_written + 1 - static_cast<int>(kFps)) << "last written " << kr.last_written;
  EXPECT_LE(frames, kr.last_written + 1);
  // ... pixel-exact and in order.
  SessionVideoReader left(*r, SourceId::Left), right(*r, SourceId::Right);
  for (int k = 0; k < frames; ++k) {
    EXPECT_EQ(s.frames()[static_cast<std::size_t>(k)].frame, k);
    auto l = left.read(k);
    auto rr = right.read(k);
    ASSERT_TRUE(l.ok() && rr.ok()) << "frame " << k;
    EXPECT_EQ(cv::norm(*l, synthetic_image(k, SourceId::Left), cv::NORM_INF), 0.0) << k;
    EXPECT_EQ(cv::norm(*rr, synthetic_image(k, SourceId::Right), cv::NORM_INF), 0.0) << k;
  }
  // Force rows up to about a second before the kill, in serial order, none invented.
  const double t_kill = (kr.last_written + 1) / kFps;
  if (t_kill > 1.0) {
    ASSERT_FALSE(force.empty());
    EXPECT_GE(force.back().time_s, t_kill - 1.0);
  }
  for (std::size_t i = 0; i < force.size(); ++i) ASSERT_EQ(force[i].serial, i);
  EXPECT_FALSE(fs::exists(fs::path(dir) / "session.json.tmp") &&
               !json::parse(slurp(fs::path(dir) / "session.json")).ok());
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(KillPoints, SessionCrash, ::testing::Values(14, 31, 41));

TEST(SessionTruncation, PartialLastCsvLineIsDropped) {
  const std::string dir = scratch_dir("partial");
  {
    auto w = SessionWriter::create(dir, small_options());
    ASSERT_TRUE(w.ok()) << w.error();
    for (int k = 0; k < 6; ++k) ASSERT_TRUE((*w)->write_pair(synthetic_pair(k)).ok());
    ASSERT_TRUE((*w)->write_force({synthetic_force(0), synthetic_force(1)}).ok());
    ASSERT_TRUE((*w)->close().ok());
  }
  { std::ofstream(fs::path(dir) / "force.csv", std::ios::app) << "0.002,2,1535.0"; }  // cut mid-row
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->force_count(), 2);
  EXPECT_TRUE((*r)->truncated());

  // Damage in the middle of a file is an error naming the file and line, not silently skipped.
  {
    std::string text = slurp(fs::path(dir) / "frames.csv");
    text.replace(text.find("\n2,"), 3, "\nX,");
    std::ofstream(fs::path(dir) / "frames.csv", std::ios::trunc) << text;
  }
  auto bad = SessionReader::open(dir);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("frames.csv"), std::string::npos) << bad.error();
  EXPECT_NE(bad.error().find("line 4"), std::string::npos) << bad.error();
  fs::remove_all(dir);
}

TEST(SessionTruncation, MissingVideoSegmentTrimsFrames) {
  const std::string dir = scratch_dir("noseg");
  {
    auto w = SessionWriter::create(dir, small_options(96, 64, 10));
    ASSERT_TRUE(w.ok()) << w.error();
    for (int k = 0; k < 25; ++k) ASSERT_TRUE((*w)->write_pair(synthetic_pair(k)).ok());
    ASSERT_TRUE((*w)->close().ok());
  }
  fs::remove(fs::path(dir) / "right_00002.mkv");
  auto r = SessionReader::open(dir);
  ASSERT_TRUE(r.ok()) << r.error();
  EXPECT_EQ((*r)->frames().size(), 20u);
  EXPECT_TRUE((*r)->truncated());
  fs::remove_all(dir);
}

TEST(SessionVersion, NewerFormatIsRefusedWithClearMessage) {
  const std::string dir = scratch_dir("newer");
  {
    auto w = SessionWriter::create(dir, small_options());
    ASSERT_TRUE(w.ok()) << w.error();
    ASSERT_TRUE((*w)->close().ok());
  }
  auto doc = json::parse(slurp(fs::path(dir) / "session.json"));
  ASSERT_TRUE(doc.ok());
  (*doc)["format_version"] = kFormatVersion + 1;
  { std::ofstream(fs::path(dir) / "session.json", std::ios::trunc) << doc->dump(2); }
  auto r = SessionReader::open(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("format_version " + std::to_string(kFormatVersion + 1)), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("newer"), std::string::npos) << r.error();
  EXPECT_EQ(r.error().find('\n'), std::string::npos);
  fs::remove_all(dir);
}

TEST(SessionVersion, NotASessionFolder) {
  auto r = SessionReader::open("/nonexistent/palpation/session");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("not a session folder"), std::string::npos) << r.error();
  const std::string dir = scratch_dir("garbage");
  fs::create_directories(dir);
  { std::ofstream(fs::path(dir) / "session.json") << "{\"format_version\": "; }
  auto g = SessionReader::open(dir);
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.error().find("session.json"), std::string::npos) << g.error();
  fs::remove_all(dir);
}
