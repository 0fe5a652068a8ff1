// `palpation time-calibrate` end to end on simulated sessions with a known force-clock offset
// (issue 14 item 5): an elastic phantom (--hc-lambda-ratio 0, "sharp presses") simulated with
// --force-offset-ms 40 and tracked once; the same recording with its force.csv times shifted
// back by 40 and 65 ms (offsets 0 and -25 ms), so the 6 s video (2 presses) is rendered and
// tracked only once; a session without presses, tracked from the click by time-calibrate
// itself; the one-line errors of bad options.
#include "cli/commands.h"
#include "file_text.h"

#include <core/numbers.h>
#include <hal/session/session_reader.h>
#include <hal/session/session_writer.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>

namespace palpation {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("palpation_timecal_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

int run(const cli::CommandArgs& args, std::string& out, std::string& err) {
  std::ostringstream o, e;
  const int code = cli::run_main(args, o, e);
  out = o.str();
  err = e.str();
  return code;
}

// The tool tip in the first frame, from the simulator's truth (xl_px, yl_px of row 1).
std::string first_click(const fs::path& session) {
  std::istringstream in(test::slurp(session / "truth_tool.csv"));
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  std::vector<std::string> f;
  std::string cell;
  std::istringstream r(row);
  while (std::getline(r, cell, ',')) f.push_back(cell);
  return f.at(5) + "," + f.at(6);
}

// A copy of `from` whose force.csv time_s column is shifted by delta_s: the force clock moved.
void copy_with_force_shift(const fs::path& from, const fs::path& to, double delta_s) {
  fs::copy(from, to, fs::copy_options::recursive);
  std::istringstream in(test::slurp(from / "force.csv"));
  std::ofstream out(to / "force.csv", std::ios::binary | std::ios::trunc);
  std::string line;
  std::getline(in, line);
  out << line << "\n";
  while (std::getline(in, line)) {
    const auto comma = line.find(',');
    double t = 0;
    ASSERT_TRUE(numbers::parse_double(std::string_view(line).substr(0, comma), t)) << line;
    out << numbers::format_round_trip(t + delta_s) << line.substr(comma) << "\n";
  }
}

double json_number(const std::string& json, const std::string& key) {
  const auto at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return std::nan("");
  double v = std::nan("");
  const std::size_t start = at + key.size() + 4;
  const std::size_t end = json.find_first_of(",\n}", start);
  numbers::parse_double(std::string_view(json).substr(start, end - start), v);
  return v;
}

TEST(TimeCalibrate, RecoversKnownOffsetsOfSimulatedSessions) {
  const fs::path root = temp_dir("offsets");
  const fs::path s40 = root / "plus40";
  std::string out, err;
  ASSERT_EQ(run({"simulate", "--scenario", "phantom", "--hc-lambda-ratio", "0", "--seconds", "6", "--force-offset-ms",
                 "40", "--out", s40.string()},
                out, err),
            0)
      << err;
  EXPECT_NE(test::slurp(s40 / "session.json").find("\"force_offset_s\": 0.04"), std::string::npos);

  // Tracked once (palpation track, the code path time-calibrate runs without --track, which
  // the no-press test below takes); the force clock then moved to 0 and -25 ms in copies.
  const std::string track = (root / "track.csv").string();
  ASSERT_EQ(run({"track", "--session", s40.string(), "--click", first_click(s40), "--out", track}, out, err), 0) << err;
  for (const double truth_s : {0.040, 0.0, -0.025}) {
    fs::path s = s40;
    if (truth_s != 0.040) {
      s = root / ("shifted" + std::to_string(static_cast<int>(std::lround(truth_s * 1000))));
      copy_with_force_shift(s40, s, truth_s - 0.040);
    }
    ASSERT_EQ(run({"time-calibrate", "--session", s.string(), "--track", track, "--json"}, out, err), 0) << err;
    const double est = json_number(out, "offset_s"), u = json_number(out, "uncertainty_s");
    std::printf("truth %+.3f s: estimate %+.4f s +/- %.4f s\n", truth_s, est, u);
    EXPECT_LE(std::abs(est - truth_s), 0.005) << out;
    EXPECT_LE(std::abs(est - truth_s), u) << out;
    EXPECT_EQ(json_number(out, "presses_used"), 2) << out;
  }
  // Plain text: the offset and the sign convention.
  ASSERT_EQ(run({"time-calibrate", "--session", s40.string(), "--track", track}, out, err), 0) << err;
  EXPECT_EQ(out.rfind("offset: +0.04", 0), 0u) << out;
  EXPECT_NE(out.find("force clock is ahead"), std::string::npos) << out;
  fs::remove_all(root);
}

TEST(TimeCalibrate, SessionWithoutPressesIsNotEnoughPresses) {
  const fs::path root = temp_dir("nopress");
  const fs::path s = root / "s";
  std::string out, err;
  // Each bad input: one line and exit 2.
  const auto one_line_error = [&](const cli::CommandArgs& args, const std::string& names) {
    EXPECT_EQ(run(args, out, err), 2) << names;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_EQ(err.rfind("palpation time-calibrate: ", 0), 0u) << err;
    EXPECT_NE(err.find(names), std::string::npos) << err;
  };
  // 1.2 s: the first press would start at 1.45 s.
  ASSERT_EQ(run({"simulate", "--scenario", "phantom", "--seconds", "1.2", "--out", s.string()}, out, err), 0) << err;
  one_line_error({"time-calibrate", "--session", s.string()}, "give --click");
  EXPECT_EQ(run({"time-calibrate", "--session", s.string(), "--click", first_click(s), "--json"}, out, err), 2);
  EXPECT_NE(out.find("\"status\": \"not enough presses\""), std::string::npos) << out;
  EXPECT_EQ(err, "palpation time-calibrate: not enough presses: found 0 in the force, need at least 2\n");

  // Without --click: the session's tool-tip template annotation is the click.
  {
    auto reader = hal::session::SessionReader::open(s.string());
    ASSERT_TRUE(reader.ok()) << reader.error();
    hal::session::SessionMetadata meta = (*reader)->metadata();
    hal::session::TemplateAnnotation tip;
    const std::string xy = first_click(s);
    ASSERT_TRUE(numbers::parse_double(std::string_view(xy).substr(0, xy.find(',')), tip.x_px));
    ASSERT_TRUE(numbers::parse_double(std::string_view(xy).substr(xy.find(',') + 1), tip.y_px));
    tip.width_px = tip.height_px = 64;
    tip.label = "tool tip";
    meta.templates.push_back(tip);
    ASSERT_TRUE(hal::session::write_session_metadata(s.string(), meta).ok());
  }
  EXPECT_EQ(run({"time-calibrate", "--session", s.string(), "--json"}, out, err), 2);
  EXPECT_NE(out.find("\"track\": \"tracked from " + first_click(s).substr(0, 6)), std::string::npos) << out;
  EXPECT_NE(err.find("not enough presses"), std::string::npos) << err;
  EXPECT_EQ(run({"time-calibrate", "--session", s.string(), "--max-offset", "0"}, out, err), 2);
  EXPECT_NE(err.find("--max-offset"), std::string::npos) << err;

  // Bad options, each one line and exit 2.
  one_line_error({"time-calibrate"}, "--session");
  one_line_error({"time-calibrate", "--session", (root / "none").string()}, "not a folder");
  one_line_error({"time-calibrate", "--session", s.string(), "--click", "1;2"}, "--click");
  one_line_error({"time-calibrate", "--session", s.string(), "--click", "1,2", "--max-offset", "5"}, "--max-offset");
  one_line_error({"time-calibrate", "--session", s.string(), "--click", "1,2", "--track", "t.csv"}, "not both");
  one_line_error({"time-calibrate", "--session", s.string(), "--track", (root / "none.csv").string()}, "cannot open");
  one_line_error({"time-calibrate", "--session", s.string(), "--click", "1,2@9"}, "ends before");
  EXPECT_EQ(run({"simulate", "--scenario", "phantom", "--force-offset-ms", "2000", "--out", (root / "x").string()}, out, err),
            2);
  EXPECT_EQ(err.rfind("palpation simulate: --force-offset-ms", 0), 0u) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  fs::remove_all(root);
}

}  // namespace
}  // namespace palpation
