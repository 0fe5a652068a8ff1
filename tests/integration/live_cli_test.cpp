// `palpation live` on the simulated rig, in real time, against (a) the offline tools on the same
// scripted run (`palpation simulate` + `track` + `analyze --session`), (b) the offline analysis
// of the very rows the online analysis read (`analyze --log palpation_log.csv`) and (c) the
// rig's truth: the live loop's targets of the issue that built it (docs/live.md).
#include "cli/commands.h"

#include <hal/sim/sim_rig.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <unistd.h>

namespace palpation {
namespace {

namespace fs = std::filesystem;

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int col(const std::string& n) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == n) return static_cast<int>(i);
    return -1;
  }
  double num(std::size_t r, const std::string& n) const {
    const int c = col(n);
    if (c < 0 || static_cast<std::size_t>(c) >= rows[r].size() || rows[r][static_cast<std::size_t>(c)].empty())
      return std::nan("");
    return std::stod(rows[r][static_cast<std::size_t>(c)]);
  }
  std::string str(std::size_t r, const std::string& n) const {
    const int c = col(n);
    return c < 0 || static_cast<std::size_t>(c) >= rows[r].size() ? "" : rows[r][static_cast<std::size_t>(c)];
  }
};

std::vector<std::string> split(const std::string& l) {
  std::vector<std::string> f;
  std::string cell;
  std::istringstream ss(l);
  while (std::getline(ss, cell, ',')) f.push_back(cell);
  if (!l.empty() && l.back() == ',') f.emplace_back();
  return f;
}

Table read_csv(const fs::path& p) {
  Table t;
  std::ifstream in(p);
  std::string line;
  if (std::getline(in, line)) t.header = split(line);
  while (std::getline(in, line))
    if (!line.empty()) t.rows.push_back(split(line));
  return t;
}

class LiveCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("palpation_live_cli_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(LiveCli, AgreesWithTheOfflineToolsAndTheRigTruth) {
  constexpr double kSeconds = 14.0;
  std::ostringstream out, err;
  // Offline: the same scripted run (the script depends on seed and length, not on the frame rate).
  const std::string sess = (dir_ / "sim").string();
  ASSERT_EQ(cli::run_simulate({"--scenario", "phantom", "--seed", "1", "--seconds", "14", "--out", sess}, out, err), 0)
      << err.str();
  const Table truth = read_csv(fs::path(sess) / "truth_tool.csv");
  ASSERT_FALSE(truth.rows.empty());
  const std::string click = truth.str(0, "xl_px") + "," + truth.str(0, "yl_px");
  ASSERT_EQ(cli::run_track({"--session", sess, "--click", click, "--out", sess + "/track.csv"}, out, err), 0) << err.str();
  const std::string offline = (dir_ / "offline").string();
  ASSERT_EQ(cli::run_analyze({"--session", sess, "--out", offline}, out, err), 0) << err.str();

  // Live, in real time on the workstation's simulated rig (33.3 Hz cameras on the 30 ms round).
  const std::string live = (dir_ / "live").string();
  std::ostringstream lout, lerr;
  ASSERT_EQ(cli::run_live({"--seed", "1", "--sim-seconds", "14", "--click", click + "@0", "--seconds", "14", "--out", live,
                           "--print-stats"},
                          lout, lerr),
            0)
      << lerr.str();
  std::printf("%s", lout.str().substr(0, lout.str().find('\n') + 1).c_str());
  for (const char* f : {"track.csv", "points.csv", "summary.json", "palpation_log.csv", "map.png"})
    EXPECT_TRUE(fs::exists(fs::path(live) / f)) << f;

  // (a) live vs the offline tools: same presses, same groups, depths within 0.05 mm.
  const Table lp = read_csv(fs::path(live) / "points.csv"), op = read_csv(fs::path(offline) / "points.csv");
  ASSERT_EQ(lp.header, op.header);
  ASSERT_GE(op.rows.size(), 4u);
  ASSERT_EQ(lp.rows.size(), op.rows.size());
  double worst_depth = 0, worst_dmax = 0;
  for (std::size_t i = 0; i < op.rows.size(); ++i) {
    EXPECT_NEAR(lp.num(i, "t_contact_s"), op.num(i, "t_contact_s"), 0.05) << "press " << i + 1;
    EXPECT_EQ(lp.str(i, "group"), op.str(i, "group")) << "press " << i + 1;
    EXPECT_EQ(lp.str(i, "flag"), op.str(i, "flag")) << "press " << i + 1;
    const double dd = std::abs(lp.num(i, "depth_at_target_mm") - op.num(i, "depth_at_target_mm"));
    const double dm = std::abs(lp.num(i, "d_max_mm") - op.num(i, "d_max_mm"));
    EXPECT_LE(dd, 0.05) << "press " << i + 1;
    EXPECT_LE(dm, 0.05) << "press " << i + 1;
    worst_depth = std::max(worst_depth, dd);
    worst_dmax = std::max(worst_dmax, dm);
  }
  std::printf("live vs offline tools: %zu presses, largest |depth at 8 N| difference %.4f mm, |d_max| %.4f mm\n",
              op.rows.size(), worst_depth, worst_dmax);

  // (b) the online analysis equals the offline analysis of the rows it read.
  const std::string relog = (dir_ / "relog").string();
  ASSERT_EQ(cli::run_analyze({"--log", live + "/palpation_log.csv", "--out", relog}, out, err), 0) << err.str();
  const Table rp = read_csv(fs::path(relog) / "points.csv");
  ASSERT_EQ(rp.rows.size(), lp.rows.size());
  for (std::size_t i = 0; i < rp.rows.size(); ++i) {
    EXPECT_EQ(lp.str(i, "group"), rp.str(i, "group"));
    EXPECT_NEAR(lp.num(i, "depth_at_target_mm"), rp.num(i, "depth_at_target_mm"), 1e-6);
    EXPECT_NEAR(lp.num(i, "d_max_mm"), rp.num(i, "d_max_mm"), 1e-6);
    EXPECT_NEAR(lp.num(i, "t_contact_s"), rp.num(i, "t_contact_s"), 1e-6);
  }

  // (c) the live track against the rig's truth at each pair's time.
  hal::sim::SimRigOptions ro;
  ro.seed = 1;
  ro.seconds = kSeconds;
  ro.fps = 1.0 / 0.030;  // as the workstation's simulated cameras
  auto rig = hal::sim::SimRig::create(ro);
  ASSERT_TRUE(rig.ok()) << rig.error();
  const Table lt = read_csv(fs::path(live) / "track.csv");
  int ok = 0, rows = 0;
  double e2 = 0, ez = 0;
  for (std::size_t r = 0; r < lt.rows.size(); ++r) {
    const double t = lt.num(r, "time_s");
    if (t >= kSeconds) continue;  // the run loops after 14 s
    ++rows;
    if (lt.str(r, "status") != "ok") continue;
    const auto tt = (*rig)->tool_truth(t);
    if (!tt.visible) continue;
    ++ok;
    e2 += std::pow(lt.num(r, "xl") - tt.left_px.x, 2) + std::pow(lt.num(r, "yl") - tt.left_px.y, 2);
    ez += std::pow(lt.num(r, "Z") - tt.tip_mm.z, 2);
  }
  const double rms2d = std::sqrt(e2 / (2.0 * std::max(ok, 1))), rmsz = std::sqrt(ez / std::max(ok, 1));
  std::printf("live track vs truth: %d of %d pairs ok, RMS 2-D %.3f px, depth %.3f mm\n", ok, rows, rms2d, rmsz);
  EXPECT_GE(ok, rows - 2);  // every pair tracked (a loaded CI machine may delay the first)
  EXPECT_LE(rms2d, 0.1);
  EXPECT_LE(rmsz, 0.1);
}

TEST_F(LiveCli, BadInputIsAOneLineErrorWithExitCode2) {
  std::ostringstream out, err;
  const std::string o = (dir_ / "x").string();
  EXPECT_EQ(cli::run_live({"--click", "1;2", "--seconds", "1", "--out", o}, out, err), 2);
  EXPECT_NE(err.str().find("is not X,Y"), std::string::npos) << err.str();
  err.str("");
  EXPECT_EQ(cli::run_live({"--click", "1,2", "--out", o}, out, err), 2);
  EXPECT_NE(err.str().find("--seconds"), std::string::npos) << err.str();
  err.str("");
  EXPECT_EQ(cli::run_live({"--click", "1,2", "--seconds", "1", "--out", o, "--calib", "/no/such.yaml"}, out, err), 2);
  EXPECT_NE(err.str().find("--calib /no/such.yaml"), std::string::npos) << err.str();
  err.str("");
  // A V4L2 camera that is not there: a runtime failure (exit 1) that says why.
  EXPECT_EQ(cli::run_live({"--click", "1,2", "--seconds", "1", "--out", o, "--left", "/dev/nonexistent9"}, out, err), 1);
  EXPECT_NE(err.str().find("no such device"), std::string::npos) << err.str();
  // A click outside the picture is refused as soon as the first pair arrives.
  err.str("");
  EXPECT_EQ(cli::run_live({"--click", "700,100@0", "--seconds", "5", "--out", o}, out, err), 2);
  EXPECT_NE(err.str().find("outside the 640x480 image"), std::string::npos) << err.str();
  const std::string e = err.str();
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
}

}  // namespace
}  // namespace palpation
