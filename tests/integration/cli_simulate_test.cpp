// `palpation simulate` and `palpation info`, run in-process: the session they write is
// read back against the rig's own truth; bad input fails with one line and leaves nothing.
#include "cli/commands.h"
#include "file_text.h"

#include <hal/replay.h>
#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <hal/sim/sim_rig.h>
#include <tracking/calibration_io.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace palpation;

namespace {

struct CliRun {
  int code = -1;
  std::string out;
  std::string err;
};

CliRun run(int (*cmd)(const cli::CommandArgs&, std::ostream&, std::ostream&), const cli::CommandArgs& args) {
  std::ostringstream out, err;
  CliRun r;
  r.code = cmd(args, out, err);
  r.out = out.str();
  r.err = err.str();
  return r;
}

using palpation::test::slurp;

fs::path scratch(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("palpation_cli_" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}

// No DIR, and no DIR.partial-* beside it.
void expect_nothing_written(const fs::path& out) {
  EXPECT_FALSE(fs::exists(out) && !fs::is_empty(out)) << out;
  if (!fs::exists(out.parent_path())) return;
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().rfind(out.filename().string() + ".partial", 0), std::string::npos)
        << "left behind: " << e.path();
}

void expect_one_line_error(const CliRun& r, int code, const std::string& mentions) {
  EXPECT_EQ(r.code, code) << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
  EXPECT_NE(r.err.find(mentions), std::string::npos) << r.err;
}

std::vector<std::string> csv_lines(const fs::path& p) {
  std::vector<std::string> lines;
  std::ifstream in(p);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

// One 1.2 s phantom session shared by the tests of this suite.
class SimulatePhantom : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("phantom"));
    CliRun r = run(cli::run_simulate, {"--scenario", "phantom", "--tumor", "multi", "--seed", "7", "--seconds", "1.2",
                                    "--out", dir_->string()});
    code_ = r.code;
    err_ = new std::string(r.err);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete err_;
  }
  void SetUp() override { ASSERT_EQ(code_, 0) << *err_; }

  static fs::path* dir_;
  static std::string* err_;
  static int code_;
};
fs::path* SimulatePhantom::dir_ = nullptr;
std::string* SimulatePhantom::err_ = nullptr;
int SimulatePhantom::code_ = -1;

hal::sim::SimRigOptions phantom_options() {
  hal::sim::SimRigOptions o;
  o.scenario = hal::sim::Scenario::Phantom;
  o.tumor = hal::sim::TumorShape::Multi;
  o.seed = 7;
  o.seconds = 1.2;
  return o;
}

}  // namespace

TEST_F(SimulatePhantom, InfoJsonReportsTheSession) {
  CliRun info = run(cli::run_info, {dir_->string(), "--json"});
  ASSERT_EQ(info.code, 0) << info.err;
  auto j = hal::json::parse(info.out);
  ASSERT_TRUE(j.ok()) << j.error() << "\n" << info.out;
  EXPECT_EQ(j->find("frames")->get<long long>(), 36);
  EXPECT_NEAR(j->find("duration_s")->get<double>(), 1.2, 1e-9);
  EXPECT_EQ(j->find("force_samples")->get<long long>(), 1200);
  EXPECT_EQ(j->find("dropped_left")->get<long long>(), 0);
  EXPECT_EQ(j->find("dropped_right")->get<long long>(), 0);
  EXPECT_FALSE(j->find("truncated")->get<bool>());
  EXPECT_EQ(j->find("scenario")->get<std::string>(), "phantom");
  EXPECT_EQ(j->find("tumor")->get<std::string>(), "multi");
  EXPECT_EQ(j->find("seed")->get<long long>(), 7);
  EXPECT_DOUBLE_EQ(j->find("fps")->get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(j->find("force_rate_hz")->get<double>(), 1000.0);

  CliRun human = run(cli::run_info, {dir_->string()});
  ASSERT_EQ(human.code, 0) << human.err;
  EXPECT_NE(human.out.find("frames:"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("36 stereo pairs"), std::string::npos) << human.out;
  EXPECT_NE(human.out.find("complete"), std::string::npos) << human.out;
  EXPECT_EQ(human.out.find('{'), std::string::npos) << "human output is not JSON";
}

TEST_F(SimulatePhantom, VideoIsThePixelExactRender) {
  auto rig = hal::sim::SimRig::create(phantom_options());
  ASSERT_TRUE(rig.ok()) << rig.error();
  auto session = hal::session::SessionReader::open(dir_->string());
  ASSERT_TRUE(session.ok()) << session.error();
  ASSERT_EQ((*session)->frames().size(), 36u);
  for (hal::SourceId eye : {hal::SourceId::Left, hal::SourceId::Right}) {
    hal::session::SessionVideoReader video(*session, eye);
    for (int k : {0, 29, 30, 35}) {  // both sides of a segment boundary
      auto img = video.read(k);
      ASSERT_TRUE(img.ok()) << img.error();
      cv::Mat expected;
      (*rig)->render_eye(k, eye, expected);
      EXPECT_EQ(cv::norm(*img, expected, cv::NORM_INF), 0.0) << to_string(eye) << " frame " << k;
    }
  }
}

TEST_F(SimulatePhantom, CsvMatchesTheRig) {
  auto rig = hal::sim::SimRig::create(phantom_options());
  ASSERT_TRUE(rig.ok()) << rig.error();
  auto session = hal::session::SessionReader::open(dir_->string());
  ASSERT_TRUE(session.ok()) << session.error();
  const auto force = (*session)->load_force().value();
  auto truth = (*rig)->force_samples(0.0, 1.2);
  ASSERT_EQ(force.size(), truth.size());
  for (std::size_t i = 0; i < force.size(); i += 97) {
    EXPECT_EQ(force[i].serial, truth[i].serial);
    EXPECT_NEAR(force[i].time_s, truth[i].time_s, 1e-9);
    EXPECT_NEAR(force[i].wavelength_nm[2], truth[i].wavelength_nm[2], 1e-9);
    EXPECT_EQ(force[i].force_valid, truth[i].force_valid);
    if (truth[i].force_valid) {
      EXPECT_NEAR(force[i].f_n, truth[i].f_n, 1e-9);
    }
  }
  for (const auto& fr : (*session)->frames()) {
    ASSERT_TRUE(fr.force_serial.has_value()) << "frame " << fr.frame;
    // The paired sample is the nearest in time: at 1 kHz, serial = round(t * 1000).
    EXPECT_EQ(*fr.force_serial, static_cast<std::uint64_t>(std::llround(fr.t_left_s * 1000.0))) << fr.frame;
  }
  // truth_tool.csv: one row per frame, same values as the rig.
  auto lines = csv_lines(*dir_ / "truth_tool.csv");
  ASSERT_EQ(lines.size(), 37u);
  EXPECT_EQ(lines[0],
            "frame,time_s,x_mm,y_mm,z_mm,xl_px,yl_px,xr_px,yr_px,disparity_px,scale,rotation_deg,visible,in_contact,"
            "press,indentation_mm,force_n");
  auto tt = (*rig)->tool_truth(33 / 30.0);
  std::stringstream row(lines[34]);
  std::vector<double> v;
  for (std::string f; std::getline(row, f, ',');) v.push_back(std::stod(f));
  ASSERT_EQ(v.size(), 17u);
  EXPECT_EQ(v[0], 33);
  EXPECT_NEAR(v[4], tt.tip_mm.z, 1e-5);
  EXPECT_NEAR(v[5], tt.left_px.x, 1e-3);
  EXPECT_NEAR(v[9], tt.disparity_px, 1e-3);
  EXPECT_NEAR(v[16], tt.force_n, 1e-5);
  // Truth maps: the mask and the 16-bit stiffness map (K * 1e4).
  cv::Mat mask = cv::imread((*dir_ / "truth_inclusion_mask.png").string(), cv::IMREAD_UNCHANGED);
  cv::Mat k16 = cv::imread((*dir_ / "truth_stiffness.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mask.type(), CV_8UC1);
  ASSERT_EQ(k16.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(mask, (*rig)->inclusion_mask_left(), cv::NORM_INF), 0.0);
  cv::Mat k;
  k16.convertTo(k, CV_32F, 1e-4);
  EXPECT_LT(cv::norm(k, (*rig)->stiffness_map_left(), cv::NORM_INF), 1e-4);
  EXPECT_TRUE(fs::exists(*dir_ / "truth_presses.csv"));
}

// The simulated session through the replay devices, as the pipeline would consume it.
TEST_F(SimulatePhantom, ReplaysThroughTheDeviceInterfaces) {
  auto rig = hal::sim::SimRig::create(phantom_options());
  ASSERT_TRUE(rig.ok()) << rig.error();
  auto tl = hal::open_replay(dir_->string(), {hal::ReplayMode::AsFastAsPossible, 1.0, false},
                             std::make_shared<ManualClock>());
  ASSERT_TRUE(tl.ok()) << tl.error();
  hal::ReplayCamera left(*tl, hal::SourceId::Left), right(*tl, hal::SourceId::Right);
  hal::ReplayForceSensor force(*tl);
  ASSERT_TRUE(left.open().ok() && right.open().ok() && force.open().ok());
  std::uint64_t next_serial = 0;
  for (int k = 0; k < 36; ++k) {
    auto l = left.grab(1.0);
    auto r = right.grab(1.0);
    ASSERT_TRUE(l.ok() && r.ok()) << "frame " << k;
    EXPECT_EQ(l->index, k);
    EXPECT_DOUBLE_EQ(l->time_s, k / 30.0);
    EXPECT_DOUBLE_EQ(r->time_s, k / 30.0);
    if (k % 20 == 7) {
      cv::Mat expected;
      (*rig)->render_eye(k, hal::SourceId::Right, expected);
      EXPECT_EQ(cv::norm(r->image, expected, cv::NORM_INF), 0.0) << "frame " << k;
    }
    auto samples = force.read(1.0);
    ASSERT_TRUE(samples.ok()) << samples.error();
    for (const auto& s : *samples) EXPECT_EQ(s.serial, next_serial++);
  }
  EXPECT_EQ(next_serial, 1200u);
  auto end = left.grab(1.0);
  ASSERT_FALSE(end.ok());
  EXPECT_TRUE(hal::is_end_of_session(end.error())) << end.error();
}

TEST_F(SimulatePhantom, CalibrationIsTheRigs) {
  auto cal = tracking::load_calibration((*dir_ / "calibration.yaml").string());
  ASSERT_TRUE(cal.ok()) << cal.error();
  hal::sim::StereoModel model;
  EXPECT_EQ(cal->image_size, cv::Size(model.width, model.height));
  EXPECT_LT(cv::norm(cal->P1, model.P1(), cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(cal->P2, model.P2(), cv::NORM_INF), 1e-6);
  EXPECT_NEAR(cal->baseline(), model.baseline_mm, 1e-9);
}

TEST(SimulateScenarios, LungAndStageWriteTheirTruth) {
  const fs::path lung = scratch("lung"), stage = scratch("stage");
  CliRun l = run(cli::run_simulate, {"--scenario", "lung", "--seconds", "0.5", "--out", lung.string()});
  ASSERT_EQ(l.code, 0) << l.err;
  CliRun s = run(cli::run_simulate, {"--scenario=stage", "--seconds=0.5", "--seed=3", "--out", stage.string()});
  ASSERT_EQ(s.code, 0) << s.err;
  auto landmarks = csv_lines(lung / "truth_landmarks.csv");
  ASSERT_GT(landmarks.size(), 15u);
  EXPECT_EQ(landmarks[0], "frame,time_s,id,xl_px,yl_px,xr_px,yr_px,x_mm,y_mm,z_mm,in_stiff_patch");
  EXPECT_FALSE(fs::exists(lung / "truth_tool.csv"));
  auto st = csv_lines(stage / "truth_stage.csv");
  ASSERT_EQ(st.size(), 16u);
  for (std::size_t i = 1; i < st.size(); ++i) {
    double d = std::stod(st[i].substr(st[i].rfind(',') + 1));
    EXPECT_GE(d, 0.0);
    EXPECT_LE(d, 16.0);
  }
  EXPECT_EQ(csv_lines(stage / "truth_tool.csv").size(), 16u);
  CliRun info = run(cli::run_info, {stage.string(), "--json"});
  ASSERT_EQ(info.code, 0) << info.err;
  auto j = hal::json::parse(info.out);
  ASSERT_TRUE(j.ok());
  EXPECT_EQ(j->find("scenario")->get<std::string>(), "stage");
  EXPECT_TRUE(j->find("tumor")->is_null());
  EXPECT_EQ(j->find("frames")->get<long long>(), 15);
  fs::remove_all(lung);
  fs::remove_all(stage);
}

TEST(SimulateDeterminism, SameSeedSameFilesOtherSeedOtherFiles) {
  const fs::path a = scratch("det_a"), b = scratch("det_b"), c = scratch("det_c");
  for (const auto& [dir, seed] : {std::pair{a, "11"}, std::pair{b, "11"}, std::pair{c, "12"}}) {
    CliRun r = run(cli::run_simulate, {"--scenario", "phantom", "--tumor", "arbitrary", "--seed", seed, "--seconds",
                                    "0.6", "--out", dir.string()});
    ASSERT_EQ(r.code, 0) << r.err;
  }
  for (const char* f : {"frames.csv", "force.csv", "truth_tool.csv", "truth_presses.csv", "truth_stiffness.png",
                        "truth_inclusion_mask.png", "calibration.yaml"})
    EXPECT_EQ(slurp(a / f), slurp(b / f)) << f << " differs between two runs with the same seed";
  EXPECT_NE(slurp(a / "force.csv"), slurp(c / "force.csv"));
  EXPECT_NE(slurp(a / "truth_stiffness.png"), slurp(c / "truth_stiffness.png"));
  // Video: the same decoded pixels.
  auto sa = hal::session::SessionReader::open(a.string());
  auto sb = hal::session::SessionReader::open(b.string());
  ASSERT_TRUE(sa.ok() && sb.ok());
  hal::session::SessionVideoReader va(*sa, hal::SourceId::Right), vb(*sb, hal::SourceId::Right);
  for (int k : {0, 9, 17}) {
    auto ia = va.read(k);
    auto ib = vb.read(k);
    ASSERT_TRUE(ia.ok() && ib.ok());
    EXPECT_EQ(cv::norm(*ia, *ib, cv::NORM_INF), 0.0) << "frame " << k;
  }
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(c);
}

// Issue 9: a variable operator's presses, in the truth file (columns appended at the end).
TEST(SimulateScenarios, VariableOperatorPressesAreInTheTruth) {
  const fs::path out = scratch("variable");
  CliRun r = run(cli::run_simulate, {"--scenario", "phantom", "--operator", "variable", "--operator-error", "2", "--seconds", "11",
                                     "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream in(slurp(out / "truth_presses.csv"));
  std::string header, line;
  std::getline(in, header);
  EXPECT_NE(header.find(",hc_lambda,stiff,load_s,unload_s,elastic_depth_at_target_mm"), std::string::npos) << header;
  int rows = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) f.push_back(cell);
    ASSERT_EQ(f.size(), 19u) << line;
    const double peak = std::stod(f[9]), load = std::stod(f[16]), unload = std::stod(f[17]);
    EXPECT_GE(peak, 6.0 - 1e-6);
    EXPECT_LE(peak, 10.0 + 1e-6);
    EXPECT_GE(load, 2.0);
    EXPECT_LE(load, 3.0);
    EXPECT_GE(unload, 0.6);
    EXPECT_LE(unload, 1.0);
    ++rows;
  }
  EXPECT_GE(rows, 2);  // 11 s hold two presses of at most 5.2 s
}

TEST(SimulateBadInput, OneLineErrorExitTwoNothingWritten) {
  const fs::path out = scratch("bad");
  const std::string o = out.string();
  struct Case {
    cli::CommandArgs args;
    const char* mentions;
  };
  const Case cases[] = {
      {{"--scenario", "heart", "--out", o}, "unknown scenario 'heart'"},
      {{"--scenario", "lung", "--tumor", "oval", "--out", o}, "--tumor"},
      {{"--scenario", "stage", "--tumor", "none", "--out", o}, "phantom only"},
      {{"--scenario", "phantom", "--tumor", "square", "--out", o}, "square"},
      {{"--scenario", "phantom", "--seconds", "0", "--out", o}, "--seconds"},
      {{"--scenario", "phantom", "--seconds", "-3", "--out", o}, "--seconds"},
      {{"--scenario", "phantom", "--seconds", "1e9", "--out", o}, "out of range"},
      {{"--scenario", "phantom", "--seconds", "abc", "--out", o}, "not a number"},
      {{"--scenario", "phantom", "--seconds", "nan", "--out", o}, "--seconds"},
      {{"--scenario", "phantom", "--seed", "-1", "--out", o}, "--seed"},
      {{"--scenario", "phantom", "--seed", "1.5", "--out", o}, "--seed"},
      {{"--scenario", "phantom", "--seed", "99999999999999999999", "--out", o}, "--seed"},
      {{"--scenario", "phantom"}, "--out"},
      {{"--out", o}, "--scenario"},
      {{"--scenario", "phantom", "--out", o, "--bogus"}, "--bogus"},
      {{"--scenario", "phantom", "--operator", "sloppy", "--out", o}, "unknown operator 'sloppy'"},
      {{"--scenario", "lung", "--operator", "variable", "--out", o}, "phantom only"},
      {{"--scenario", "phantom", "--operator-error", "9", "--out", o}, "--operator-error"},
      {{"--scenario", "phantom", "--operator-error", "0,5", "--out", o}, "--operator-error"},
      {{"--scenario", "phantom", "--out", o, "extra"}, "extra"},
  };
  for (const auto& c : cases) {
    CliRun r = run(cli::run_simulate, c.args);
    SCOPED_TRACE(c.mentions);
    expect_one_line_error(r, 2, c.mentions);
    expect_nothing_written(out);
  }
}

TEST(SimulateBadInput, UnwritableOrExistingOutput) {
  const fs::path base = scratch("busy");
  fs::create_directories(base);
  // Under a regular file: cannot be created (also when running as root).
  { std::ofstream(base / "file") << "x"; }
  CliRun r = run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.1", "--out", (base / "file" / "s").string()});
  expect_one_line_error(r, 2, "--out");
  // An existing file as DIR.
  r = run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.1", "--out", (base / "file").string()});
  expect_one_line_error(r, 2, "not a folder");
  // An existing, non-empty folder is refused and left alone; --force replaces it.
  const fs::path busy = base / "session";
  fs::create_directories(busy);
  { std::ofstream(busy / "notes.txt") << "keep me"; }
  r = run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.1", "--out", busy.string()});
  expect_one_line_error(r, 2, "not empty");
  EXPECT_EQ(slurp(busy / "notes.txt"), "keep me");
  expect_nothing_written(base / "session_none");
  r = run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.1", "--out", busy.string(), "--force"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(busy / "notes.txt"));
  EXPECT_TRUE(fs::exists(busy / "session.json"));
  for (const auto& e : fs::directory_iterator(base))
    EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
  // An existing empty folder is fine.
  fs::create_directories(base / "empty");
  r = run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.1", "--out", (base / "empty").string()});
  EXPECT_EQ(r.code, 0) << r.err;
  fs::remove_all(base);
}

TEST(InfoBadInput, MissingNewerAndTruncatedSessions) {
  CliRun r = run(cli::run_info, {"/nonexistent/session"});
  expect_one_line_error(r, 2, "not a session folder");
  r = run(cli::run_info, {});
  expect_one_line_error(r, 2, "expected one session folder");
  r = run(cli::run_info, {"a", "b"});
  expect_one_line_error(r, 2, "expected one session folder");

  const fs::path dir = scratch("info_states");
  ASSERT_EQ(run(cli::run_simulate, {"--scenario", "phantom", "--seconds", "0.2", "--out", dir.string()}).code, 0);
  auto doc = hal::json::parse(slurp(dir / "session.json"));
  ASSERT_TRUE(doc.ok());
  // A recording that did not end cleanly.
  (*doc)["complete"] = false;
  { std::ofstream(dir / "session.json", std::ios::trunc) << doc->dump(2); }
  r = run(cli::run_info, {dir.string(), "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = hal::json::parse(r.out);
  ASSERT_TRUE(j.ok());
  EXPECT_TRUE(j->find("truncated")->get<bool>());
  EXPECT_EQ(j->find("frames")->get<long long>(), 6);
  r = run(cli::run_info, {dir.string()});
  EXPECT_NE(r.out.find("TRUNCATED"), std::string::npos) << r.out;
  // A newer format.
  (*doc)["format_version"] = 99;
  { std::ofstream(dir / "session.json", std::ios::trunc) << doc->dump(2); }
  r = run(cli::run_info, {dir.string(), "--json"});
  expect_one_line_error(r, 2, "format_version 99 is newer");
  EXPECT_TRUE(r.out.empty());
  fs::remove_all(dir);
}
