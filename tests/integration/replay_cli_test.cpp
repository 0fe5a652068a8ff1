// `palpation replay`: a simulated session through the live pipeline, headless. Two replays
// with the same options write byte-identical files, every pair is processed, the track
// follows the rig's truth; a range replays only its pairs; bad input is one line, exit 2.
#include "cli/commands.h"
#include "file_text.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace palpation {
namespace {

namespace fs = std::filesystem;

using palpation::test::slurp;

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) v.push_back(l);
  return v;
}

std::vector<std::string> fields(const std::string& line) {
  std::vector<std::string> f;
  std::istringstream in(line);
  for (std::string c; std::getline(in, c, ',');) f.push_back(c);
  return f;
}

class ReplayCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("palpation_replay_cli_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    fs::create_directories(root_);
    std::ostringstream out, err;
    session_ = (root_ / "sim").string();
    ASSERT_EQ(cli::run_main({"simulate", "--scenario", "phantom", "--seed", "1", "--seconds", "4", "--out", session_}, out,
                            err),
              0)
        << err.str();
    // The click: the tool tip's truth on the first frame.
    const auto truth = lines(slurp(fs::path(session_) / "truth_tool.csv"));
    const auto header = fields(truth.at(0));
    const auto row = fields(truth.at(1));
    std::string x, y;
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == "xl_px") x = row[i];
      if (header[i] == "yl_px") y = row[i];
    }
    click_ = x + "," + y + "@0";
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }

  static fs::path root_;
  static std::string session_, click_;
};
fs::path ReplayCli::root_;
std::string ReplayCli::session_, ReplayCli::click_;

TEST_F(ReplayCli, TwoReplaysWriteByteIdenticalFilesAndTrackEveryPair) {
  std::string a = (root_ / "a").string(), b = (root_ / "b").string();
  for (const auto& out_dir : {a, b}) {
    std::ostringstream out, err;
    ASSERT_EQ(cli::run_main({"replay", session_, "--fast", "--quiet", "--click", click_, "--out", out_dir}, out, err), 0)
        << err.str();
    EXPECT_EQ(out.str().rfind("120 pairs (120 tracked ok, 0 skipped)", 0), 0u) << out.str();
  }
  for (const char* f : {"track.csv", "palpation_log.csv", "points.csv", "summary.json", "map.png"}) {
    const std::string fa = slurp(fs::path(a) / f);
    EXPECT_FALSE(fa.empty()) << f;
    EXPECT_EQ(fa, slurp(fs::path(b) / f)) << f << " differs between two replays";
  }
  // The track follows the rig's truth (the tracker's accuracy is pinned elsewhere; here:
  // the replay fed it the recorded frames in order).
  const auto track = lines(slurp(fs::path(a) / "track.csv"));
  const auto truth = lines(slurp(fs::path(session_) / "truth_tool.csv"));
  ASSERT_EQ(track.size(), truth.size());
  const auto th = fields(track[0]), uh = fields(truth[0]);  // track.csv: xl,yl; truth: xl_px,yl_px
  auto col = [](const std::vector<std::string>& h, const std::string& n) {
    return static_cast<std::size_t>(std::find(h.begin(), h.end(), n) - h.begin());
  };
  double worst = 0;
  for (std::size_t i = 1; i < track.size(); ++i) {
    const auto t = fields(track[i]), u = fields(truth[i]);
    worst = std::max(worst, std::hypot(std::stod(t[col(th, "xl")]) - std::stod(u[col(uh, "xl_px")]),
                                       std::stod(t[col(th, "yl")]) - std::stod(u[col(uh, "yl_px")])));
  }
  EXPECT_LT(worst, 1.0) << "px from the truth";
}

TEST_F(ReplayCli, ARangeReplaysOnlyItsPairs) {
  std::ostringstream out, err;
  const std::string o = (root_ / "range").string();
  ASSERT_EQ(cli::run_main({"replay", session_, "--fast", "--quiet", "--from", "1.0", "--to", "2.0", "--out", o}, out, err),
            0)
      << err.str();
  // Frames at 1.0 .. 2.0 s at 30 Hz: 30 and 60 included -> 31 pairs.
  EXPECT_EQ(out.str().rfind("31 pairs (", 0), 0u) << out.str();
}

TEST_F(ReplayCli, BadInputIsOneLineAndExit2) {
  const std::string o = (root_ / "bad").string();
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"replay", "--out", o}, "missing the session folder"},
      {{"replay", (root_ / "nothing").string(), "--out", o}, "nothing"},
      {{"replay", session_, "--fast", "--speed", "2", "--out", o}, "exclude each other"},
      {{"replay", session_, "--speed", "9", "--out", o}, "--speed"},
      {{"replay", session_, "--from", "3", "--to", "1", "--out", o}, "must be before"},
      {{"replay", session_, "--from", "100", "--out", o}, "lies in the range"},
      {{"replay", session_, "--click", "1;2", "--out", o}, "click"},
      {{"replay", session_}, "--out"},
  };
  for (const auto& c : cases) {
    std::ostringstream out, err;
    EXPECT_EQ(cli::run_main(c.args, out, err), 2) << c.says;
    const std::string e = err.str();
    EXPECT_NE(e.find(c.says), std::string::npos) << e;
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
}

}  // namespace
}  // namespace palpation
