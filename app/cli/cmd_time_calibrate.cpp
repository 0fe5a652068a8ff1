// palpation time-calibrate: the camera-to-force clock offset of a session recorded with
// sharp presses (issue 14 item 5), from the tracked indentation depth and the force
// (pipeline/time_offset.h; docs/acquisition.md, "Temporal calibration"). The tool is tracked
// with `palpation track`'s own code path (run_track) into a temporary track.csv, or a given
// track.csv is read.
#include "cli/commands.h"

#include <core/csv.h>
#include <core/numbers.h>
#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <pipeline/live_pipeline.h>
#include <pipeline/time_offset.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

namespace palpation::cli {
namespace {

namespace fs = std::filesystem;
using pipeline::TimeOffsetStatus;

const std::vector<OptionSpec> kSpecs = {
    {"session", "DIR", "recorded session folder (its force.csv, video and calibration)", true},
    {"click", "X,Y[@S]", "tool tip in rectified left pixels at S s into the session (default 0); default: the "
                         "session's first left-eye template annotation", false},
    {"track", "FILE.csv", "use this track.csv (palpation track) instead of tracking the session", false},
    {"max-offset", "S", "search range +/- S seconds, 0.01 .. 2 (default 0.5)", false},
    {"json", "", "print the result as one JSON object", false},
};

struct Failure {
  std::string message;
  int code = 2;
};

// Tool positions from a track.csv: rows whose status is not ok (empty X/Y/Z) are NaN.
Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>> read_track_csv(const std::string& path) {
  using R = Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>>;
  std::ifstream in(path, std::ios::binary);
  if (!in) return R::failure("--track " + path + ": cannot open");
  std::string line;
  if (!std::getline(in, line)) return R::failure("--track " + path + ": empty file");
  const auto header = csv::split(csv::without_bom(line), true);
  const auto col = [&](std::string_view name) {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int ct = col("time_s"), cx = col("X"), cy = col("Y"), cz = col("Z");
  if (ct < 0 || cx < 0 || cy < 0 || cz < 0)
    return R::failure("--track " + path + ": not a track.csv (needs columns time_s, X, Y, Z)");
  std::pair<std::vector<double>, std::vector<cv::Point3d>> out;
  std::size_t line_no = 1;
  const auto num = [](const std::vector<std::string_view>& f, int c) {
    double v = std::nan("");
    if (static_cast<std::size_t>(c) < f.size() && !f[static_cast<std::size_t>(c)].empty() &&
        !numbers::parse_double(f[static_cast<std::size_t>(c)], v))
      v = std::nan("");
    return v;
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto f = csv::split(line, true);
    const double t = num(f, ct);
    if (!std::isfinite(t)) return R::failure("--track " + path + ": line " + std::to_string(line_no) + ": bad time_s");
    if (!out.first.empty() && !(t > out.first.back())) continue;  // not after the previous row
    out.first.push_back(t);
    out.second.emplace_back(num(f, cx), num(f, cy), num(f, cz));
  }
  return out;
}

// The click to track from: --click, else the session's first left-eye template annotation.
struct Click {
  std::string xy;
  long long frame = 0;
};

std::optional<Failure> choose_click(const Args& args, const hal::session::SessionReader& session, Click& click) {
  const auto& frames = session.frames();
  if (frames.empty()) return Failure{"--session " + session.dir() + ": no video frames"};
  if (auto text = args.get("click")) {
    auto c = pipeline::parse_click_spec(*text);
    if (!c) return Failure{c.error()};
    click.xy = numbers::format_round_trip(c->px.x) + "," + numbers::format_round_trip(c->px.y);
    const double at = frames.front().time_s() + c->at_time_s;
    click.frame = static_cast<long long>(frames.size()) - 1;
    for (std::size_t p = 0; p < frames.size(); ++p)
      if (frames[p].time_s() >= at - 1e-9) {
        click.frame = static_cast<long long>(p);
        break;
      }
    if (frames.back().time_s() < at - 1e-9)
      return Failure{"--click '" + *text + "': the session ends before " + numbers::format_general(c->at_time_s) + " s"};
    return std::nullopt;
  }
  for (const auto& t : session.metadata().templates) {
    if (t.eye != "left") continue;
    click.xy = numbers::format_round_trip(t.x_px) + "," + numbers::format_round_trip(t.y_px);
    click.frame = t.frame;
    return std::nullopt;
  }
  return Failure{"--session " + session.dir() + " has no tool-tip template annotation: give --click X,Y[@S]"};
}

// Tracks the session into a temporary track.csv with run_track (the same code path as
// `palpation track`) and reads it back.
Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>> track_session(const std::string& dir, const Click& c) {
  using R = Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>>;
  std::string tmpl = (fs::temp_directory_path() / "palpation-timecal-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) return R::failure("cannot make a temporary folder for the track");
  const fs::path tmp(tmpl);
  const std::string csv = (tmp / "track.csv").string();
  std::ostringstream out, err;
  const int code = run_track({"--session", dir, "--click", c.xy, "--frame", std::to_string(c.frame), "--out", csv}, out, err);
  auto track = code == 0 ? read_track_csv(csv) : R::failure("");
  std::error_code ec;
  fs::remove_all(tmp, ec);
  if (code != 0) {
    std::string e = err.str();
    const std::string prefix = "palpation track: ";
    if (e.rfind(prefix, 0) == 0) e = e.substr(prefix.size());
    while (!e.empty() && e.back() == '\n') e.pop_back();
    return R::failure("tracking failed: " + e);
  }
  return track;
}

std::string seconds_text(double s) { return numbers::format_fixed(s, 4); }

hal::json::Value result_json(const pipeline::TimeOffsetResult& r, const std::string& dir, const std::string& source) {
  using hal::json::Value;
  const auto num = [](double v) { return std::isfinite(v) ? Value(v) : Value(); };
  Value j = Value::object();
  j["session"] = dir;
  j["track"] = source;
  j["status"] = pipeline::to_string(r.status);
  j["offset_s"] = num(r.offset_s);
  j["uncertainty_s"] = num(r.uncertainty_s);
  j["sign"] = "positive: the force clock is ahead of the cameras'; shift force times by -offset_s";
  j["presses_found"] = r.presses_found;
  j["presses_used"] = r.presses_used;
  j["peak_ncc"] = num(r.peak_ncc);
  Value per = Value::array();
  for (double v : r.press_offset_s) per.push_back(num(v));
  j["press_offset_s"] = per;
  if (!r.ok()) j["error"] = r.message;
  return j;
}

}  // namespace

int run_time_calibrate(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto args = Args::parse(argv, kSpecs);
  if (!args) {
    err << "palpation time-calibrate: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("time-calibrate", "--session DIR [--click X,Y[@S] | --track FILE.csv] [--max-offset S] [--json]",
                 "Estimates the camera-to-force clock offset of a session recorded with sharp presses: the\n"
                 "tracked tool's depth along the press direction cross-correlated with |F|^(1/1.5) per\n"
                 "press. Record it on an elastic target: tissue damping adds its own apparent lead.\n"
                 "offset_s > 0: the force clock is ahead of the cameras' (shift force times by -offset_s).\n"
                 "The uncertainty is the 95 % half-width from the spread of the per-press estimates.\n"
                 "Exit 0 ok; 2 bad input or not enough presses; 1 no clear correlation peak or a run-time error.",
                 kSpecs);
    return 0;
  }
  const auto fail = [&](const Failure& f) {
    err << "palpation time-calibrate: " << f.message << "\n";
    return f.code;
  };
  if (!args->positional().empty()) return fail({"unexpected argument '" + args->positional().front() + "'"});
  if (args->has("click") && args->has("track")) return fail({"give either --click or --track, not both"});
  pipeline::TimeOffsetOptions opt;
  const auto max_offset = args->get_double("max-offset", opt.max_offset_s, 0.01, 2.0);
  if (!max_offset) return fail({max_offset.error()});
  opt.max_offset_s = *max_offset;

  const std::string dir = *args->get("session");
  if (!fs::is_directory(dir)) return fail({"--session " + dir + ": not a folder"});
  auto session = hal::session::SessionReader::open(dir);
  if (!session) return fail({"--session " + dir + ": " + session.error()});
  if ((*session)->force_count() == 0) return fail({"--session " + dir + ": no force samples (force.csv is empty)"});

  std::string source;
  Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>> track =
      Result<std::pair<std::vector<double>, std::vector<cv::Point3d>>>::failure("");
  if (auto path = args->get("track")) {
    track = read_track_csv(*path);
    source = *path;
  } else {
    Click click;
    if (auto f = choose_click(*args, **session, click)) return fail(*f);
    track = track_session(dir, click);
    source = "tracked from " + click.xy + " at frame " + std::to_string(click.frame);
  }
  if (!track) return fail({track.error()});
  if (track->first.size() < 2) return fail({"the track has fewer than 2 rows"});

  auto force_samples = (*session)->load_force();
  if (!force_samples) return fail({"--session " + dir + ": " + force_samples.error()});
  pipeline::TimeSeries force;
  for (const auto& s : *force_samples) {
    if (!force.time_s.empty() && !(s.time_s > force.time_s.back())) continue;  // repeated stamp
    force.time_s.push_back(s.time_s);
    force.value.push_back(s.f_n);
  }
  const pipeline::TimeSeries depth = pipeline::press_depth_mm(track->first, track->second, force, opt);
  pipeline::TimeOffsetResult r;
  if (depth.value.empty()) {
    // press_depth_mm found no press to take the direction from: the estimator says why.
    pipeline::TimeSeries flat{track->first, std::vector<double>(track->first.size(), 0.0)};
    r = pipeline::estimate_time_offset(flat, force, opt);
    if (r.ok()) {
      r = pipeline::TimeOffsetResult{};
      r.status = TimeOffsetStatus::no_clear_peak;
      r.message = "no clear peak: the track has no positions during the presses";
    }
  } else {
    r = pipeline::estimate_time_offset(depth, force, opt);
  }
  if (args->flag("json")) {
    out << hal::json::dump(result_json(r, dir, source), 2);
  } else if (r.ok()) {
    out << "offset: " << (r.offset_s >= 0 ? "+" : "") << seconds_text(r.offset_s) << " s +/- "
        << seconds_text(r.uncertainty_s) << " s (95 %) from " << r.presses_used << " of " << r.presses_found
        << " presses, peak correlation " << numbers::format_fixed(r.peak_ncc, 3) << "\n"
        << "sign: positive = the force clock is ahead of the cameras'; shift force times by -offset\n"
        << "track: " << source << "\n";
  }
  if (r.ok()) return 0;
  err << "palpation time-calibrate: " << r.message << "\n";
  return r.status == TimeOffsetStatus::no_clear_peak ? 1 : 2;
}

}  // namespace palpation::cli
