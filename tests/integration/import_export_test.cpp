// `palpation import` and `palpation export`, run in-process on tiny inputs: imported PNG
// sequences and videos read back pixel-exact, force serials are joined by time, an exported
// range holds exactly the pairs and force samples in range, pixel-exact; bad input is one
// line naming the file (and line) and leaves nothing behind.
#include "cli/commands.h"
#include "file_text.h"

#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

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

CliRun run(const cli::CommandArgs& args) {
  std::ostringstream out, err;
  CliRun r;
  r.code = cli::run_main(args, out, err);
  r.out = out.str();
  r.err = err.str();
  return r;
}

fs::path scratch(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("palpation_impexp_" + std::to_string(::getpid())) / name;
  fs::remove_all(p);
  fs::create_directories(p.parent_path());
  return p;
}

using palpation::test::slurp;

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream o(p, std::ios::binary);
  o << text;
}

void expect_nothing_written(const fs::path& out) {
  EXPECT_FALSE(fs::exists(out) && !fs::is_empty(out)) << out;
  if (!fs::exists(out.parent_path())) return;
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().rfind(out.filename().string() + ".partial", 0), std::string::npos)
        << "left behind: " << e.path();
}

void expect_one_line_error(const CliRun& r, int code, const std::vector<std::string>& mentions) {
  EXPECT_EQ(r.code, code) << r.err;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
  for (const auto& m : mentions) EXPECT_NE(r.err.find(m), std::string::npos) << "no '" << m << "' in: " << r.err;
}

// Seeded noise images (incompressible, so a lossy path would show).
cv::Mat noise_image(int w, int h, int type, int seed) {
  cv::Mat m(h, w, type);
  cv::RNG rng(static_cast<std::uint64_t>(seed) + 1);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

// PNGs NAME_1.png .. NAME_n.png (unpadded, so only a natural sort orders them right).
std::vector<cv::Mat> write_pngs(const fs::path& dir, const std::string& name, int n, int w, int h, int type, int seed) {
  fs::create_directories(dir);
  std::vector<cv::Mat> images;
  for (int k = 0; k < n; ++k) {
    images.push_back(noise_image(w, h, type, seed * 1000 + k));
    EXPECT_TRUE(cv::imwrite((dir / (name + "_" + std::to_string(k + 1) + ".png")).string(), images.back()));
  }
  return images;
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0.0;
}

std::string force_row(double t, int serial, double f) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o.precision(17);
  o << t << ',' << serial << ",1535.1,1540.2,1545.3,1550.4," << f << ",0," << f;
  return o.str();
}

std::shared_ptr<const hal::session::SessionReader> open_session(const fs::path& dir) {
  auto s = hal::session::SessionReader::open(dir.string());
  EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.error());
  return s.ok() ? *s : nullptr;
}

}  // namespace

TEST(ImportCli, PngSequenceRoundTripsPixelExact) {
  const fs::path in = scratch("png_in");
  const fs::path out = scratch("png_out");
  auto left = write_pngs(in, "left", 12, 48, 32, CV_8UC3, 1);
  auto right = write_pngs(in, "right", 12, 48, 32, CV_8UC3, 2);
  CliRun r = run({"import", "--left", (in / "left_*.png").string(), "--right", (in / "right_*.png").string(), "--out",
                  out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  auto s = open_session(out);
  ASSERT_TRUE(s);
  EXPECT_FALSE(s->truncated());
  ASSERT_EQ(s->frames().size(), 12u);
  EXPECT_DOUBLE_EQ(s->metadata().fps, 30.0);
  EXPECT_EQ(s->metadata().video.codec, "FFV1");
  EXPECT_TRUE(s->metadata().video.color);
  EXPECT_EQ(s->metadata().left_camera, "import:" + (in / "left_*.png").string());
  EXPECT_TRUE(s->metadata().calibration_file.empty());
  EXPECT_EQ(s->force_count(), 0);
  hal::session::SessionVideoReader lv(s, hal::SourceId::Left), rv(s, hal::SourceId::Right);
  for (int k = 0; k < 12; ++k) {
    const auto& fr = s->frames()[static_cast<std::size_t>(k)];
    EXPECT_EQ(fr.frame, k);
    EXPECT_DOUBLE_EQ(fr.t_left_s, k / 30.0);
    EXPECT_DOUBLE_EQ(fr.t_right_s, k / 30.0);
    EXPECT_FALSE(fr.force_serial.has_value());
    auto a = lv.read(k);
    auto b = rv.read(k);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_TRUE(same_pixels(*a, left[static_cast<std::size_t>(k)])) << "left " << k;  // natural order: _2 before _10
    EXPECT_TRUE(same_pixels(*b, right[static_cast<std::size_t>(k)])) << "right " << k;
  }
  CliRun info = run({"info", out.string(), "--json"});
  ASSERT_EQ(info.code, 0) << info.err;
  auto j = hal::json::parse(info.out);
  ASSERT_TRUE(j.ok()) << info.out;
  EXPECT_EQ(j->find("frames")->get<long long>(), 12);
  EXPECT_EQ(j->find("width")->get<long long>(), 48);
}

TEST(ImportCli, GreyVideoWithItsOwnFpsAndCalibration) {
  const fs::path in = scratch("video_in");
  const fs::path out = scratch("video_out");
  fs::create_directories(in);
  std::vector<cv::Mat> frames;
  for (const char* eye : {"left", "right"}) {
    cv::VideoWriter w((in / (std::string(eye) + ".mkv")).string(), cv::CAP_FFMPEG,
                      cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 25.0, cv::Size(40, 24), false);
    ASSERT_TRUE(w.isOpened());
    for (int k = 0; k < 6; ++k) {
      frames.push_back(noise_image(40, 24, CV_8UC1, (eye[0] == 'l' ? 0 : 50) + k));
      w.write(frames.back());
    }
  }
  const fs::path calib = in / "rig.yaml";
  {
    cv::FileStorage fsw(calib.string(), cv::FileStorage::WRITE);
    fsw << "image_width" << 40 << "image_height" << 24;
    fsw << "P1" << cv::Mat(cv::Mat::eye(3, 4, CV_64F)) << "P2" << cv::Mat(cv::Mat::eye(3, 4, CV_64F));
  }
  CliRun r = run({"import", "--left", (in / "left.mkv").string(), "--right", (in / "right.mkv").string(), "--calib",
                  calib.string(), "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  auto s = open_session(out);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->frames().size(), 6u);
  EXPECT_DOUBLE_EQ(s->metadata().fps, 25.0);
  EXPECT_DOUBLE_EQ(s->frames()[5].t_left_s, 5 / 25.0);
  EXPECT_EQ(slurp(out / "calibration.yaml"), slurp(calib));
  EXPECT_EQ(s->metadata().calibration_file, "calibration.yaml");
  // A grey FFV1 video decodes to BGR through VideoCapture; the imported pixels are its
  // grey values in all three channels.
  hal::session::SessionVideoReader lv(s, hal::SourceId::Left), rv(s, hal::SourceId::Right);
  for (int k = 0; k < 6; ++k) {
    auto a = lv.read(k);
    auto b = rv.read(k);
    ASSERT_TRUE(a.ok() && b.ok());
    for (auto [img, expected] : {std::pair{&*a, frames[static_cast<std::size_t>(k)]},
                                 std::pair{&*b, frames[static_cast<std::size_t>(6 + k)]}}) {
      std::vector<cv::Mat> ch;
      cv::split(*img, ch);
      for (const auto& c : ch) EXPECT_TRUE(same_pixels(c, expected)) << k;
    }
  }
}

TEST(ImportCli, ForceSamplesJoinTheNearestSerial) {
  const fs::path in = scratch("force_in");
  const fs::path out = scratch("force_out");
  write_pngs(in, "left", 5, 16, 12, CV_8UC1, 3);
  write_pngs(in, "right", 5, 16, 12, CV_8UC1, 4);
  // 100 Hz samples from 0.003 s, serials from 500, one lost peak (no force) at serial 510.
  std::string csv = std::string(hal::session::kForceCsvHeader) + "\n";
  for (int i = 0; i < 50; ++i) {
    if (i == 10) csv += "0.103,510,1535,1540,,1550,,,\n";
    else csv += force_row(0.003 + 0.01 * i, 500 + i, 0.01 * i) + "\n";
  }
  write_text(in / "force.csv", csv);
  CliRun r = run({"import", "--left", (in / "left_*.png").string(), "--right", (in / "right_*.png").string(), "--fps",
                  "10", "--force", (in / "force.csv").string(), "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  auto s = open_session(out);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->frames().size(), 5u);
  EXPECT_FALSE(s->metadata().video.color);
  const auto force = s->load_force().value();
  ASSERT_EQ(force.size(), 50u);
  EXPECT_FALSE(force[10].force_valid);
  EXPECT_TRUE(std::isnan(force[10].wavelength_nm[2]));
  EXPECT_DOUBLE_EQ(force[20].f_n, 0.2);
  EXPECT_EQ(s->metadata().force_sensor, "import:" + (in / "force.csv").string());
  EXPECT_NEAR(s->metadata().force_rate_hz, 100.0, 1e-6);
  // Frame k at k/10 s; samples at 0.003 + 0.01 i: the nearest is i = 10 k (3 ms after; the one before is 7 ms).
  for (int k = 0; k < 5; ++k) {
    const auto& fr = s->frames()[static_cast<std::size_t>(k)];
    EXPECT_DOUBLE_EQ(fr.t_left_s, k / 10.0);
    ASSERT_TRUE(fr.force_serial.has_value()) << k;
    EXPECT_EQ(*fr.force_serial, static_cast<std::uint64_t>(500 + 10 * k)) << k;
  }
}

TEST(ImportCli, DifferentFrameCountsImportTheShorterWithAWarning) {
  const fs::path in = scratch("count_in");
  const fs::path out = scratch("count_out");
  write_pngs(in, "left", 7, 16, 12, CV_8UC3, 5);
  write_pngs(in, "right", 5, 16, 12, CV_8UC3, 6);
  CliRun r = run({"import", "--left", (in / "left_*.png").string(), "--right", (in / "right_*.png").string(), "--out",
                  out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_NE(r.err.find("warning: left has 7 frames, right 5; imported the first 5 pairs"), std::string::npos) << r.err;
  auto s = open_session(out);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->frames().size(), 5u);
}

TEST(ImportCli, MismatchedSizesAreOneLineErrorsNamingTheFiles) {
  const fs::path in = scratch("size_in");
  const fs::path out = scratch("size_out");
  write_pngs(in, "left", 3, 16, 12, CV_8UC3, 7);
  write_pngs(in, "right", 3, 20, 12, CV_8UC3, 8);
  CliRun r = run({"import", "--left", (in / "left_*.png").string(), "--right", (in / "right_*.png").string(), "--out",
                  out.string()});
  expect_one_line_error(r, 2, {"same size", "16x12", "20x12", (in / "right_1.png").string()});
  expect_nothing_written(out);

  // A later frame of another size: found while writing, still bad input, nothing left.
  ASSERT_TRUE(cv::imwrite((in / "left_3.png").string(), noise_image(16, 14, CV_8UC3, 9)));
  for (int k = 1; k <= 3; ++k) fs::copy_file(in / ("left_" + std::to_string(k) + ".png"), in / ("l2_" + std::to_string(k) + ".png"));
  for (int k = 1; k <= 3; ++k)
    ASSERT_TRUE(cv::imwrite((in / ("r2_" + std::to_string(k) + ".png")).string(), noise_image(16, 12, CV_8UC3, k)));
  r = run({"import", "--left", (in / "l2_*.png").string(), "--right", (in / "r2_*.png").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {(in / "l2_3.png").string(), "16x14"});
  expect_nothing_written(out);
}

TEST(ImportCli, MissingFilesAreOneLineErrors) {
  const fs::path in = scratch("missing_in");
  const fs::path out = scratch("missing_out");
  write_pngs(in, "left", 2, 16, 12, CV_8UC3, 10);
  const std::string l = (in / "left_*.png").string();
  CliRun r = run({"import", "--left", l, "--right", (in / "nothing_*.png").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {"--right", "no files match", "nothing_*.png"});
  r = run({"import", "--left", (in / "gone.avi").string(), "--right", l, "--out", out.string()});
  expect_one_line_error(r, 2, {"--left", (in / "gone.avi").string(), "no such file"});
  write_text(in / "junk.mp4", "not a video");
  r = run({"import", "--left", (in / "junk.mp4").string(), "--right", l, "--out", out.string()});
  expect_one_line_error(r, 2, {"--left", (in / "junk.mp4").string()});
  r = run({"import", "--left", l, "--right", l, "--force", (in / "none.csv").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {"--force", (in / "none.csv").string(), "no such file"});
  r = run({"import", "--left", l, "--right", l, "--calib", (in / "none.yaml").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {"--calib", (in / "none.yaml").string()});
  write_text(in / "nop2.yaml", "%YAML:1.0\n---\nP1: !!opencv-matrix\n   rows: 3\n   cols: 4\n   dt: d\n"
                               "   data: [ 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0. ]\n");
  r = run({"import", "--left", l, "--right", l, "--calib", (in / "nop2.yaml").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {"--calib", (in / "nop2.yaml").string(), "P2"});
  write_text(in / "bad.yaml", "this: [is not\n");
  r = run({"import", "--left", l, "--right", l, "--calib", (in / "bad.yaml").string(), "--out", out.string()});
  expect_one_line_error(r, 2, {"--calib", (in / "bad.yaml").string()});
  r = run({"import", "--left", l, "--right", l, "--fps", "0", "--out", out.string()});
  expect_one_line_error(r, 2, {"--fps"});
  r = run({"import", "--left", l, "--right", l, "--fps", "2,5", "--out", out.string()});
  expect_one_line_error(r, 2, {"--fps", "2,5"});
  r = run({"import", "--left", l, "--out", out.string()});
  expect_one_line_error(r, 2, {"--right"});
  // An unquoted glob the shell expanded: extra arguments, with the hint to quote it.
  r = run({"import", "--left", (in / "left_1.png").string(), (in / "left_2.png").string(), "--right", l, "--out",
           out.string()});
  expect_one_line_error(r, 2, {"unexpected argument", "quoted"});
  expect_nothing_written(out);
}

TEST(ImportCli, BadForceCsvNamesFileAndLine) {
  const fs::path in = scratch("badforce_in");
  const fs::path out = scratch("badforce_out");
  write_pngs(in, "left", 2, 16, 12, CV_8UC3, 11);
  const std::string l = (in / "left_*.png").string();
  const std::string header = std::string(hal::session::kForceCsvHeader) + "\n";
  const fs::path f = in / "force.csv";
  struct Case {
    std::string text;
    std::vector<std::string> mentions;
  };
  const std::vector<Case> cases = {
      {header + force_row(0.001, 1, 0.1) + "\n0.002,2,1535,1540,1545,1550,0.1,0,abc\n" + force_row(0.003, 3, 0.1) + "\n",
       {f.string() + ":3", "f_n", "abc"}},
      {header + "0,002,2,1535,1540,1545,1550,0.1,0,0.1\n", {f.string() + ":2", "expected 9 fields"}},  // decimal comma
      {header + force_row(0.001, 5, 0.1) + "\n" + force_row(0.002, 5, 0.1) + "\n", {f.string() + ":3", "serial"}},
      {header + force_row(0.002, 1, 0.1) + "\n" + force_row(0.001, 2, 0.1) + "\n", {f.string() + ":3", "time_s"}},
      {header + "0.001,-1,1535,1540,1545,1550,0.1,0,0.1\n", {f.string() + ":2", "serial"}},
      {header + "0.001,1,1535,1540,1545,1550,0.1,,0.1\n", {f.string() + ":2", "fy_n"}},
      {header + "0.001,1,1535,1540,1545,1550,0.1,0,nan\n", {f.string() + ":2", "f_n"}},
      {"time,serial,force\n", {f.string() + ":1", "header"}},
      {"", {f.string() + ":1", "empty"}},
      {header + force_row(0.001, 1, 0.1) + "\n\n" + force_row(0.002, 2, 0.1) + "\n", {f.string() + ":3", "empty line"}},
  };
  for (const auto& c : cases) {
    write_text(f, c.text);
    CliRun r = run({"import", "--left", l, "--right", l, "--force", f.string(), "--out", out.string()});
    SCOPED_TRACE(c.text);
    expect_one_line_error(r, 2, c.mentions);
    expect_nothing_written(out);
  }
  // Trailing blank lines and CRLF line ends are fine.
  write_text(f, header + force_row(0.001, 1, 0.1) + "\r\n" + force_row(0.002, 2, 0.1) + "\r\n\n\n");
  CliRun r = run({"import", "--left", l, "--right", l, "--force", f.string(), "--out", out.string()});
  EXPECT_EQ(r.code, 0) << r.err;
}

namespace {

// One 1 s simulated stage session (30 pairs, 1 kHz force) shared by the export tests.
class ExportCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("stage"));
    CliRun r = run({"simulate", "--scenario", "stage", "--seconds", "1", "--out", dir_->string()});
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
fs::path* ExportCli::dir_ = nullptr;
std::string* ExportCli::err_ = nullptr;
int ExportCli::code_ = -1;

}  // namespace

TEST_F(ExportCli, RangeHoldsExactlyThePairsAndForceInRangePixelExact) {
  const fs::path out = scratch("cut");
  CliRun r = run({"export", dir_->string(), "--from", "0.2", "--to", "0.5", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  auto src = open_session(*dir_);
  auto cut = open_session(out);
  ASSERT_TRUE(src && cut);
  std::vector<std::size_t> expected;
  for (std::size_t p = 0; p < src->frames().size(); ++p)
    if (src->frames()[p].t_left_s >= 0.2 && src->frames()[p].t_left_s <= 0.5) expected.push_back(p);
  ASSERT_EQ(expected.size(), 10u);  // frames 6 .. 15 at 30 fps
  ASSERT_EQ(cut->frames().size(), expected.size());
  EXPECT_FALSE(cut->truncated());
  hal::session::SessionVideoReader sl(src, hal::SourceId::Left), sr(src, hal::SourceId::Right);
  hal::session::SessionVideoReader cl(cut, hal::SourceId::Left), cr(cut, hal::SourceId::Right);
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const auto& a = src->frames()[expected[i]];
    const auto& b = cut->frames()[i];
    EXPECT_EQ(b.frame, a.frame);
    EXPECT_EQ(b.t_left_s, a.t_left_s);
    EXPECT_EQ(b.t_right_s, a.t_right_s);
    EXPECT_EQ(b.force_serial, a.force_serial);
    auto x = sl.read(static_cast<std::int64_t>(expected[i]));
    auto y = cl.read(static_cast<std::int64_t>(i));
    ASSERT_TRUE(x.ok() && y.ok());
    EXPECT_TRUE(same_pixels(*x, *y)) << "left " << i;
    x = sr.read(static_cast<std::int64_t>(expected[i]));
    y = cr.read(static_cast<std::int64_t>(i));
    ASSERT_TRUE(x.ok() && y.ok());
    EXPECT_TRUE(same_pixels(*x, *y)) << "right " << i;
  }
  EXPECT_EQ(cut->frames().front().frame, 6);
  std::vector<hal::ForceSample> force_in_range;
  const auto src_force = src->load_force().value();
  for (const auto& s : src_force)
    if (s.time_s >= 0.2 && s.time_s <= 0.5) force_in_range.push_back(s);
  EXPECT_GT(force_in_range.size(), 290u);
  const auto cut_force = cut->load_force().value();
  ASSERT_EQ(cut_force.size(), force_in_range.size());
  for (std::size_t i = 0; i < force_in_range.size(); ++i) {
    EXPECT_EQ(cut_force[i].serial, force_in_range[i].serial);
    EXPECT_EQ(cut_force[i].time_s, force_in_range[i].time_s);
  }
  EXPECT_EQ(slurp(out / "calibration.yaml"), slurp(*dir_ / "calibration.yaml"));
  const auto& m = cut->metadata();
  EXPECT_EQ(m.left_camera, src->metadata().left_camera);
  EXPECT_EQ(m.force_sensor, src->metadata().force_sensor);
  EXPECT_EQ(m.fps, src->metadata().fps);
  EXPECT_EQ(m.force_rate_hz, src->metadata().force_rate_hz);
  EXPECT_EQ(m.video.codec, src->metadata().video.codec);
  EXPECT_EQ(m.video.color, src->metadata().video.color);
  ASSERT_TRUE(m.scenario.has_value());
  EXPECT_EQ(m.scenario->name, "stage");
  EXPECT_TRUE(m.scenario->truth_files.empty());
  EXPECT_FALSE(fs::exists(out / "truth_stage.csv"));
  EXPECT_FALSE(fs::exists(out / "truth_tool.csv"));

  CliRun info = run({"info", out.string(), "--json"});
  ASSERT_EQ(info.code, 0) << info.err;
  auto j = hal::json::parse(info.out);
  ASSERT_TRUE(j.ok()) << info.out;
  EXPECT_EQ(j->find("frames")->get<long long>(), 10);
  EXPECT_EQ(j->find("force_samples")->get<long long>(), static_cast<long long>(force_in_range.size()));
  EXPECT_FALSE(j->find("truncated")->get<bool>());
  EXPECT_EQ(j->find("scenario")->get<std::string>(), "stage");
  EXPECT_NEAR(j->find("duration_s")->get<double>(), 10 / 30.0, 1e-9);
}

TEST_F(ExportCli, BadInputIsOneLineAndWritesNothing) {
  const fs::path out = scratch("bad_cut");
  const std::string d = dir_->string();
  CliRun r = run({"export", d, "--from", "0.5", "--to", "0.5", "--out", out.string()});
  expect_one_line_error(r, 2, {"--from", "--to"});
  r = run({"export", d, "--from", "0.6", "--to", "0.2", "--out", out.string()});
  expect_one_line_error(r, 2, {"--from"});
  r = run({"export", d, "--from", "5", "--to", "6", "--out", out.string()});
  expect_one_line_error(r, 2, {"no stereo pairs", d});
  r = run({"export", d, "--from", "0.01", "--to", "0.02", "--out", out.string()});  // between two frames
  expect_one_line_error(r, 2, {"no stereo pairs"});
  r = run({"export", (dir_->parent_path() / "no_such_session").string(), "--from", "0", "--to", "1", "--out",
           out.string()});
  expect_one_line_error(r, 2, {"not a session folder"});
  r = run({"export", d, "--from", "abc", "--to", "1", "--out", out.string()});
  expect_one_line_error(r, 2, {"--from", "abc"});
  r = run({"export", d, "--from", "0", "--to", "1", "--out", d});
  expect_one_line_error(r, 2, {"--out"});
  r = run({"export", "--from", "0", "--to", "1", "--out", out.string()});
  expect_one_line_error(r, 2, {"one session folder"});
  expect_nothing_written(out);
  fs::create_directories(out);
  write_text(out / "keep.txt", "x");
  r = run({"export", d, "--from", "0", "--to", "1", "--out", out.string()});
  expect_one_line_error(r, 2, {"not empty"});
  EXPECT_EQ(slurp(out / "keep.txt"), "x");
}

TEST(ExportAnnotations, AnnotationsOnExportedFramesAreRenumbered) {
  const fs::path src = scratch("annot_src");
  const fs::path out = scratch("annot_cut");
  hal::session::SessionWriterOptions o;
  o.metadata.fps = 10;
  o.metadata.left_camera = "test:left";
  o.metadata.right_camera = "test:right";
  o.metadata.video.width = 16;
  o.metadata.video.height = 8;
  o.metadata.video.color = false;
  o.metadata.video.frames_per_segment = 4;
  {
    auto w = hal::session::SessionWriter::create(src.string(), o);
    ASSERT_TRUE(w.ok()) << w.error();
    for (int k = 0; k < 10; ++k) {
      hal::StereoPair p;
      p.index = 100 + 2 * k;  // capture rounds with gaps
      p.left = {noise_image(16, 8, CV_8UC1, k), k / 10.0, p.index, hal::SourceId::Left};
      p.right = {noise_image(16, 8, CV_8UC1, 20 + k), k / 10.0 + 0.001, p.index, hal::SourceId::Right};
      ASSERT_TRUE((*w)->write_pair(p).ok());
    }
    hal::session::TemplateAnnotation t;
    t.frame = 3;
    t.label = "early";
    (*w)->add_template(t);
    t.frame = 7;
    t.label = "kept";
    (*w)->add_template(t);
    hal::session::PalpatedPointAnnotation pp;
    pp.frame = 5;
    pp.label = "first";
    (*w)->add_palpated_point(pp);
    ASSERT_TRUE((*w)->close().ok());
  }
  CliRun r = run({"export", src.string(), "--from", "0.45", "--to", "0.9", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  auto s = open_session(out);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->frames().size(), 5u);  // positions 5 .. 9
  EXPECT_EQ(s->frames().front().frame, 110);
  EXPECT_DOUBLE_EQ(s->frames().front().t_right_s, 0.501);
  EXPECT_FALSE(s->metadata().video.color);
  EXPECT_EQ(s->metadata().video.frames_per_segment, 4);
  ASSERT_EQ(s->metadata().templates.size(), 1u);
  EXPECT_EQ(s->metadata().templates[0].label, "kept");
  EXPECT_EQ(s->metadata().templates[0].frame, 2);
  ASSERT_EQ(s->metadata().palpated_points.size(), 1u);
  EXPECT_EQ(s->metadata().palpated_points[0].frame, 0);
  EXPECT_TRUE(s->metadata().calibration_file.empty());
  hal::session::SessionVideoReader lv(s, hal::SourceId::Left);
  for (int i = 0; i < 5; ++i) {
    auto img = lv.read(i);
    ASSERT_TRUE(img.ok()) << img.error();
    EXPECT_TRUE(same_pixels(*img, noise_image(16, 8, CV_8UC1, 5 + i))) << i;
  }
}
