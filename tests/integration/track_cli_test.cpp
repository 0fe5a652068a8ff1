// `palpation track` end to end: a simulated stage sequence written as PNG files (unpadded
// numbers, so natural ordering matters), the rig's rectified calibration, track.csv checked
// against the ground truth; and the one-line errors of bad input.
#include "cli/commands.h"

#include <hal/sim/sim_rig.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace palpation {
namespace {

namespace fs = std::filesystem;
using hal::sim::Scenario;
using hal::sim::SimRig;
using hal::sim::SimRigOptions;

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(line);
  while (std::getline(is, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// truth_tool.csv of a simulated session: its rows and a column lookup by name.
struct ToolTruthTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  size_t col(const std::string& name) const {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  }
  const std::string& at(size_t row, const std::string& name) const { return rows[row][col(name)]; }
};

ToolTruthTable read_tool_truth(const std::string& session) {
  ToolTruthTable t;
  std::ifstream in(session + "/truth_tool.csv");
  std::string line;
  if (std::getline(in, line)) t.header = split(line);
  while (std::getline(in, line)) t.rows.push_back(split(line));
  return t;
}

class TrackCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("palpation_track_cli_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(TrackCli, StageSequenceFromImageGlobsMatchesTruth) {
  SimRigOptions o;
  o.scenario = Scenario::Stage;
  o.seconds = 2.0;
  auto rig = SimRig::create(o);
  ASSERT_TRUE(rig.ok()) << rig.error();
  const int frames = 40;
  cv::Mat l, r;
  for (int k = 0; k < frames; ++k) {
    (*rig)->render(k, l, r);
    cv::imwrite((dir_ / ("left_" + std::to_string(k) + ".png")).string(), l);
    cv::imwrite((dir_ / ("right_" + std::to_string(k) + ".png")).string(), r);
  }
  const std::string calib = (dir_ / "rig.yaml").string();
  {
    cv::FileStorage fsw(calib, cv::FileStorage::WRITE);
    fsw << "image_width" << (*rig)->model().width << "image_height" << (*rig)->model().height;
    fsw << "P1" << (*rig)->model().P1() << "P2" << (*rig)->model().P2() << "Q" << (*rig)->model().Q();
  }
  const auto t0 = (*rig)->tool_truth(0.0);
  char click[64];
  std::snprintf(click, sizeof click, "%.4f,%.4f", t0.left_px.x, t0.left_px.y);
  const std::string csv = (dir_ / "track.csv").string();
  std::ostringstream out, err;
  const int rc = cli::run_track({"--left", (dir_ / "left_*.png").string(), "--right", (dir_ / "right_*.png").string(),
                                 "--calib", calib, "--rectified", "--click", click, "--out", csv},
                                out, err);
  ASSERT_EQ(rc, 0) << err.str();
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status");
  int rows = 0, ok = 0;
  double ez = 0;
  while (std::getline(in, line)) {
    const auto c = split(line);
    ASSERT_EQ(c.size(), 14u) << line;
    EXPECT_EQ(std::stoi(c[0]), rows);  // natural order: frame 2 before frame 10
    EXPECT_NEAR(std::stod(c[1]), rows / 30.0, 1e-6);
    if (c[13] == "ok") {
      ++ok;
      const auto truth = (*rig)->tool_truth(rows / o.fps);
      ez += std::pow(std::stod(c[9]) - truth.tip_mm.z, 2);
      EXPECT_NEAR(std::stod(c[2]), truth.left_px.x, 0.3);
    } else {
      for (int i = 2; i < 13; ++i) EXPECT_TRUE(c[i].empty()) << line;
    }
    ++rows;
  }
  EXPECT_EQ(rows, frames);
  EXPECT_EQ(ok, frames);
  EXPECT_LT(std::sqrt(ez / std::max(1, ok)), 0.1);
}

// A recorded (simulated) session: `palpation simulate` writes it, `palpation track --session`
// reads its FFV1 videos, calibration and frame times; depth against truth_tool.csv.
TEST_F(TrackCli, SimulatedStageSessionMeetsDepthTarget) {
  const std::string sess = (dir_ / "stage").string();
  std::ostringstream out, err;
  ASSERT_EQ(cli::run_simulate({"--scenario", "stage", "--seconds", "2", "--out", sess}, out, err), 0) << err.str();
  const ToolTruthTable truth = read_tool_truth(sess);
  const auto& truth_rows = truth.rows;
  ASSERT_FALSE(truth_rows.empty()) << "no truth_tool.csv rows";
  const std::string click = truth.at(0, "xl_px") + "," + truth.at(0, "yl_px");
  const std::string csv = (dir_ / "stage.csv").string();
  ASSERT_EQ(cli::run_track({"--session", sess, "--click", click, "--out", csv}, out, err), 0) << err.str();
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  size_t k = 0;
  int ok = 0;
  double ez = 0;
  while (std::getline(in, line) && k < truth_rows.size()) {
    const auto c = split(line);
    if (c[13] == "ok") {
      ez += std::pow(std::stod(c[9]) - std::stod(truth.at(k, "z_mm")), 2);
      ++ok;
    }
    ++k;
  }
  EXPECT_EQ(k, truth_rows.size());
  EXPECT_EQ(ok, static_cast<int>(truth_rows.size()));
  const double rmsz = std::sqrt(ez / std::max(1, ok));
  std::printf("track --session (stage, %d frames): depth RMS %.4f mm\n", ok, rmsz);
  EXPECT_LT(rmsz, 0.1);
}

// `palpation track` on a recorded phantom session (lossless colour video, as the GUI would
// record it) against the simulator's truth: the accuracy targets.
TEST_F(TrackCli, SimulatedPhantomSessionMeetsAccuracyTargets) {
  const std::string sess = (dir_ / "phantom").string();
  std::ostringstream out, err;
  ASSERT_EQ(cli::run_simulate({"--scenario", "phantom", "--seconds", "10", "--out", sess}, out, err), 0) << err.str();
  const ToolTruthTable truth = read_tool_truth(sess);
  const auto& t = truth.rows;
  ASSERT_FALSE(t.empty()) << "no truth_tool.csv rows";
  const std::string csv = (dir_ / "phantom.csv").string();
  ASSERT_EQ(cli::run_track({"--session", sess, "--click", truth.at(0, "xl_px") + "," + truth.at(0, "yl_px"), "--out", csv},
                           out, err),
            0)
      << err.str();
  std::ifstream in(csv);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  size_t k = 0;
  int ok = 0, false_ok = 0;
  double e2 = 0, ed = 0, ez = 0, es = 0, er = 0;
  const auto num = [](const std::string& v) { return std::stod(v); };
  while (std::getline(in, line) && k < t.size()) {
    const auto c = split(line);  // frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status
    const size_t row = k++;
    const auto w = [&](const char* name) { return num(truth.at(row, name)); };
    if (c[13] != "ok") continue;
    if (truth.at(row, "visible") != "1") {
      ++false_ok;
      continue;
    }
    ++ok;
    e2 += std::pow(num(c[2]) - w("xl_px"), 2) + std::pow(num(c[3]) - w("yl_px"), 2) +
          std::pow(num(c[4]) - w("xr_px"), 2) + std::pow(num(c[5]) - w("yr_px"), 2);
    ed += std::pow(num(c[6]) - w("disparity_px"), 2);
    ez += std::pow(num(c[9]) - w("z_mm"), 2);
    es += std::pow(num(c[10]) / w("scale") - 1.0, 2);
    er += std::pow(num(c[11]) - w("rotation_deg"), 2);
  }
  EXPECT_EQ(k, t.size());
  const double n = std::max(1, ok);
  const double rms2d = std::sqrt(e2 / (2 * n)), rmsd = std::sqrt(ed / n), rmsz = std::sqrt(ez / n);
  const double rmss = std::sqrt(es / n), rmsr = std::sqrt(er / n);
  std::printf("track --session (phantom, %zu frames): %d ok | RMS 2-D %.3f px, disparity %.3f px, depth %.3f mm, scale %.2f %%, "
              "rotation %.2f deg\n",
              k, ok, rms2d, rmsd, rmsz, 100 * rmss, rmsr);
  EXPECT_GT(ok, 0.95 * static_cast<double>(t.size()));
  EXPECT_EQ(false_ok, 0);
  EXPECT_LE(rms2d, 0.1);
  EXPECT_LE(rmsd, 0.1);
  EXPECT_LE(rmsz, 0.1);
  EXPECT_LE(rmss, 0.01);
  EXPECT_LE(rmsr, 0.5);
}

TEST_F(TrackCli, BadInputIsAOneLineErrorWithExitCode2) {
  std::ostringstream out, err;
  EXPECT_EQ(cli::run_track({"--click", "1,2", "--out", (dir_ / "t.csv").string()}, out, err), 2);
  EXPECT_NE(err.str().find("--session"), std::string::npos);
  err.str("");
  EXPECT_EQ(cli::run_track({"--left", "nope.mkv", "--right", "nope.mkv", "--calib", "x.yaml", "--click", "1,2", "--out",
                            (dir_ / "t.csv").string()},
                           out, err),
            2);
  const std::string message = err.str();
  EXPECT_NE(message.find("nope.mkv"), std::string::npos);
  EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1);
  err.str("");
  EXPECT_EQ(cli::run_track({"--session", (dir_ / "none").string(), "--click", "1;2", "--out", "t.csv"}, out, err), 2);
  EXPECT_NE(err.str().find("--click"), std::string::npos);
}

}  // namespace
}  // namespace palpation
