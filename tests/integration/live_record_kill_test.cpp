// Crash safety of a live recording, end to end: `palpation record` runs as a child process
// on the simulated rig and is SIGKILLed after a few seconds; `palpation info --json` must
// report the session as truncated with at least every pair and force sample that the
// recorder had a second before the kill, and `palpation replay` must run the result.
// (integration_live_tests: run alone, so the 30 Hz recording is not starved by other tests.)
#include "cli/commands.h"

#include <gtest/gtest.h>

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace palpation {
namespace {

namespace fs = std::filesystem;

struct Progress {
  double t_s = 0;
  long long pairs = 0;  // received by the recorder
  long long force = 0;  // handed to the session writer
};

// "t_s=1.25 pairs=37 written=36 dropped=0 force=1250 bytes=..." -> Progress.
bool parse_progress(const std::string& line, Progress& p) {
  auto value = [&](const std::string& key, double& v) {
    const auto at = line.find(key + "=");
    if (at == std::string::npos) return false;
    v = std::stod(line.substr(at + key.size() + 1));
    return true;
  };
  double t = 0, pairs = 0, force = 0;
  if (!value("t_s", t) || !value("pairs", pairs) || !value("force", force)) return false;
  p = {t, static_cast<long long>(pairs), static_cast<long long>(force)};
  return true;
}

long long json_int(const std::string& json, const std::string& key) {
  const auto at = json.find("\"" + key + "\":");
  if (at == std::string::npos) return -1;
  return std::stoll(json.substr(at + key.size() + 3));
}

TEST(RecordKill, AKilledRecordingKeepsAllButTheLastSecondAndReplays) {
  const fs::path root = fs::temp_directory_path() / ("palpation_record_kill_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root);
  const std::string dir = (root / "session").string();

  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::dup2(fds[1], STDOUT_FILENO);
    ::close(fds[0]);
    ::close(fds[1]);
    ::execl(PALPATION_CLI, PALPATION_CLI, "record", "--seconds", "60", "--progress", "--out", dir.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(fds[1]);

  // Read progress until the recording has run 3 s (or 60 s passed).
  std::vector<Progress> seen;
  std::string buffer;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline && (seen.empty() || seen.back().t_s < 3.0)) {
    pollfd pfd{fds[0], POLLIN, 0};
    if (::poll(&pfd, 1, 200) <= 0) continue;
    char chunk[512];
    const ssize_t n = ::read(fds[0], chunk, sizeof chunk);
    if (n <= 0) break;
    buffer.append(chunk, static_cast<std::size_t>(n));
    for (auto nl = buffer.find('\n'); nl != std::string::npos; nl = buffer.find('\n')) {
      Progress p;
      if (parse_progress(buffer.substr(0, nl), p)) seen.push_back(p);
      buffer.erase(0, nl + 1);
    }
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ::close(fds[0]);
  ASSERT_FALSE(seen.empty()) << "no progress from " << PALPATION_CLI;
  ASSERT_GE(seen.back().t_s, 3.0) << "the recording did not reach 3 s";
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);

  // What the recorder had one second before the kill.
  const double kill_t = seen.back().t_s;
  Progress second_before;
  for (const auto& p : seen)
    if (p.t_s <= kill_t - 1.0) second_before = p;
  ASSERT_GT(second_before.pairs, 0);

  std::ostringstream out, err;
  ASSERT_EQ(cli::run_main({"info", dir, "--json"}, out, err), 0) << err.str();
  const std::string json = out.str();
  EXPECT_NE(json.find("\"truncated\": true"), std::string::npos) << json;
  const long long frames = json_int(json, "frames");
  const long long force = json_int(json, "force_samples");
  EXPECT_GE(frames, second_before.pairs) << "pairs received by " << second_before.t_s << " s, killed at " << kill_t << " s";
  EXPECT_GE(force, second_before.force) << "force samples by " << second_before.t_s << " s";
  // Nothing invented: at most what was received by the last progress line, plus the pair or
  // two that can arrive between that line and the kill.
  EXPECT_LE(frames, seen.back().pairs + 2);

  // The result replays through the pipeline, every pair.
  std::ostringstream rout, rerr;
  ASSERT_EQ(cli::run_main({"replay", dir, "--fast", "--quiet", "--out", (root / "replay").string()}, rout, rerr), 0)
      << rerr.str();
  EXPECT_EQ(rout.str().rfind(std::to_string(frames) + " pairs (", 0), 0u) << rout.str();
  fs::remove_all(root);
}

}  // namespace
}  // namespace palpation
