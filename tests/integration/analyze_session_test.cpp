// palpation analyze --session: force from force.csv, tool positions from the session's
// track.csv (tracker) or truth_tool.csv (simulator), joined at the force sample times.
#include "../../src/stiffness/tests/synthetic_palpation.h"
#include "file_text.h"

#include "cli/commands.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace fs = std::filesystem;
using palpation::test::slurp;
namespace syn = palpation::stiffness::synthetic;

namespace {

// A session folder without video: session.json, frames.csv (no rows), force.csv at the
// synthetic rate and, unless `tool_file` is empty, tool positions at 30 Hz.
fs::path write_session(const std::string& name, const syn::Session& s, const std::string& tool_file) {
  const fs::path d = fs::temp_directory_path() / ("palpation_analyze_session_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "session.json")
      << "{\"format_version\": 1, \"complete\": true, \"fps\": 30.0, \"force_rate_hz\": 500.0,\n"
         " \"video\": {\"codec\": \"FFV1\", \"container\": \"matroska\", \"width\": 640, \"height\": 480, \"color\": true,"
         " \"frames_per_segment\": 30, \"left_pattern\": \"left_%05d.mkv\", \"right_pattern\": \"right_%05d.mkv\"},\n"
         " \"counts\": {\"frames\": 0, \"force_samples\": "
      << s.log.size() << ", \"dropped_left\": 0, \"dropped_right\": 0}}\n";
  std::ofstream(d / "frames.csv") << "frame,t_left_s,t_right_s,force_serial\n";
  {
    std::ofstream f(d / "force.csv");
    f << "time_s,serial,wl1_nm,wl2_nm,wl3_nm,wl4_nm,fx_n,fy_n,f_n\n" << std::setprecision(10);
    for (std::size_t i = 0; i < s.log.size(); ++i)
      f << s.log.time_s[i] << ',' << i << ",1535,1540,1545,1550," << s.log.force_n[i] << ",0," << s.log.force_n[i] << '\n';
  }
  if (tool_file.empty()) return d;
  std::ofstream f(d / tool_file);
  f << std::setprecision(10);
  const bool tracker = tool_file == "track.csv";
  f << (tracker ? "frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status\n"
                : "frame,time_s,x_mm,y_mm,z_mm,xl_px,yl_px,visible\n");
  int frame = 0;
  for (double t = 0; t < s.log.time_s.back(); t += 1.0 / 30, ++frame) {
    std::size_t i = static_cast<std::size_t>(std::lower_bound(s.log.time_s.begin(), s.log.time_s.end(), t) - s.log.time_s.begin());
    if (i >= s.log.size()) break;
    const auto& p = s.log.tool_mm[i];
    const auto& q = s.log.image_px[i];
    const double ti = s.log.time_s[i];
    if (tracker) {
      if (frame % 97 == 50) {  // a lost frame now and then: numbers empty
        f << frame << ',' << ti << ",,,,,,,,,,,0.2,lost\n";
        continue;
      }
      f << frame << ',' << ti << ',' << q.x << ',' << q.y << ",0,0,0," << p.x << ',' << p.y << ',' << p.z << ",1,0,0.9,ok\n";
    } else {
      f << frame << ',' << ti << ',' << p.x << ',' << p.y << ',' << p.z << ',' << q.x << ',' << q.y << ",1\n";
    }
  }
  return d;
}

int analyze(const fs::path& session, const fs::path& out, std::string& stdout_text, std::string& stderr_text) {
  std::ostringstream o, e;
  const int code = palpation::cli::run_analyze({"--session", session.string(), "--out", out.string()}, o, e);
  stdout_text = o.str();
  stderr_text = e.str();
  return code;
}

int stiff_points_correct(const fs::path& points_csv, const syn::Session& s) {
  std::istringstream in(slurp(points_csv));
  std::string line;
  std::getline(in, line);
  int correct = 0;
  std::size_t i = 0;
  while (std::getline(in, line) && i < s.presses.size()) {
    const bool stiff = line.find(",stiff,") != std::string::npos;
    correct += stiff == s.presses[i++].stiff ? 1 : 0;
  }
  return correct;
}

}  // namespace

TEST(AnalyzeSession, SimulatorTruthPositionsAt30HzJoinedWithTheForce) {
  syn::Options o;
  o.seed = 21;
  o.cols = 5;
  o.rows = 4;
  const auto s = syn::generate(o);
  const fs::path d = write_session("truth", s, "truth_tool.csv");
  std::string out, err;
  ASSERT_EQ(analyze(d, d / "out", out, err), 0) << err;
  EXPECT_NE(err.find("truth_tool.csv (simulator ground truth"), std::string::npos) << err;
  const std::string summary = slurp(d / "out" / "summary.json");
  EXPECT_NE(summary.find("\"points\": 20"), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"contrast\": true"), std::string::npos) << summary;
  EXPECT_GE(stiff_points_correct(d / "out" / "points.csv", s), 19);
  fs::remove_all(d);
}

TEST(AnalyzeSession, TrackerOutputWithLostFramesIsUsedFirst) {
  syn::Options o;
  o.seed = 22;
  o.cols = 5;
  o.rows = 4;
  const auto s = syn::generate(o);
  const fs::path d = write_session("track", s, "track.csv");
  std::string out, err;
  ASSERT_EQ(analyze(d, d / "out", out, err), 0) << err;
  EXPECT_NE(err.find("tool positions from track.csv"), std::string::npos) << err;
  EXPECT_NE(slurp(d / "out" / "summary.json").find("\"contrast\": true"), std::string::npos);
  EXPECT_GE(stiff_points_correct(d / "out" / "points.csv", s), 19);
  fs::remove_all(d);
}

TEST(AnalyzeSession, WithoutToolPositionsSaysWhatIsMissingInOneLine) {
  syn::Options o;
  o.cols = 2;
  o.rows = 1;
  const fs::path d = write_session("none", syn::generate(o), "");
  std::string out, err;
  EXPECT_EQ(analyze(d, d / "out", out, err), 2);
  EXPECT_NE(err.find("no tool positions"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1);
  EXPECT_FALSE(fs::exists(d / "out" / "summary.json"));
  fs::remove_all(d);
  EXPECT_EQ(analyze("/nonexistent/session", "/tmp/x", out, err), 2);
  EXPECT_NE(err.find("not a folder"), std::string::npos);
}
