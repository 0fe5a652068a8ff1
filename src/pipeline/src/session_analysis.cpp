// Session folder -> palpation log (see session_analysis.h); moved out of cmd_analyze.cpp so
// the workstation runs the very same loading and analysis.
#include "pipeline/session_analysis.h"

#include "pipeline/force_track_join.h"

#include <core/csv.h>
#include <core/numbers.h>
#include <hal/session/session_format.h>
#include <hal/session/session_reader.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace palpation::pipeline {
namespace {

namespace fs = std::filesystem;
namespace st = palpation::stiffness;

// A small CSV table with named columns (track.csv, truth_tool.csv).
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int column(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    return -1;
  }
  double number(std::size_t row, int col) const {
    if (col < 0 || static_cast<std::size_t>(col) >= rows[row].size() || rows[row][static_cast<std::size_t>(col)].empty()) return std::nan("");
    double v = 0.0;
    return numbers::parse_double(rows[row][static_cast<std::size_t>(col)], v) ? v : std::nan("");
  }
};

Result<CsvTable> read_table(const fs::path& p) {
  std::ifstream in(p);
  if (!in) return Result<CsvTable>::failure(p.string() + ": cannot open");
  CsvTable t;
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    for (std::string_view cell : csv::split(l)) f.emplace_back(cell);
    return f;
  };
  if (!std::getline(in, line)) return Result<CsvTable>::failure(p.string() + ": empty file");
  t.header = split(line);
  while (std::getline(in, line))
    if (!line.empty()) t.rows.push_back(split(line));
  return t;
}

// Tool positions of a session: the tracker's track.csv (palpation track --session DIR --out
// DIR/track.csv) if present, else a simulated session's truth_tool.csv.
struct ToolTrack {
  std::vector<double> time_s;
  std::vector<cv::Point3d> mm;
  std::vector<cv::Point2d> px;
  std::vector<double> disparity_px;
  std::string source;
};

Result<ToolTrack> read_tool_track(const fs::path& dir) {
  struct Layout { const char* file; const char* x; const char* y; const char* z; const char* u; const char* v; const char* d; };
  const Layout layouts[] = {{"track.csv", "X", "Y", "Z", "xl", "yl", "disparity"},
                            {"truth_tool.csv", "x_mm", "y_mm", "z_mm", "xl_px", "yl_px", "disparity_px"}};
  for (const auto& l : layouts) {
    if (!fs::exists(dir / l.file)) continue;
    auto t = read_table(dir / l.file);
    if (!t) return Result<ToolTrack>::failure(t.error());
    const int ct = t->column("time_s"), cx = t->column(l.x), cy = t->column(l.y), cz = t->column(l.z), cu = t->column(l.u),
              cv_ = t->column(l.v), cvis = t->column("visible"), cd = t->column(l.d);
    for (auto [c, name] : {std::pair<int, const char*>{ct, "time_s"}, {cx, l.x}, {cy, l.y}, {cz, l.z}, {cu, l.u}, {cv_, l.v}})
      if (c < 0) return Result<ToolTrack>::failure((dir / l.file).string() + ": missing column " + name);
    ToolTrack tr;
    tr.source = l.file;
    for (std::size_t r = 0; r < t->rows.size(); ++r) {
      const bool visible = cvis < 0 || t->number(r, cvis) != 0.0;  // an occluded tip is no measurement
      tr.time_s.push_back(t->number(r, ct));
      tr.mm.emplace_back(visible ? t->number(r, cx) : std::nan(""), t->number(r, cy), t->number(r, cz));
      tr.px.emplace_back(t->number(r, cu), t->number(r, cv_));
      tr.disparity_px.push_back(visible ? t->number(r, cd) : std::nan(""));  // NaN without the column
    }
    return tr;
  }
  return Result<ToolTrack>::failure("no tool positions in the session (neither track.csv from palpation track nor a "
                                    "simulator truth_tool.csv)");
}

}  // namespace

// Blank canvas covering every tool position (when no image is given).
cv::Mat blank_canvas(const st::PalpationLog& log) {
  double w = 640, h = 480;
  for (const auto& p : log.image_px) {
    if (std::isfinite(p.x)) w = std::max(w, std::ceil(p.x) + 40);
    if (std::isfinite(p.y)) h = std::max(h, std::ceil(p.y) + 40);
  }
  w = std::min(w, 4096.0);
  h = std::min(h, 4096.0);
  return cv::Mat(cv::Size(static_cast<int>(w), static_cast<int>(h)), CV_8UC3, cv::Scalar(60, 60, 60));
}

Result<SessionInput> input_from_session(const std::string& dir) {
  if (!fs::is_directory(dir)) return Result<SessionInput>::failure("--session " + dir + ": not a folder");
  auto reader = hal::session::SessionReader::open(dir);
  if (!reader) return Result<SessionInput>::failure("--session " + dir + ": " + reader.error());
  if ((*reader)->force_count() == 0)
    return Result<SessionInput>::failure("--session " + dir + ": no force samples (force.csv is empty)");
  auto force = (*reader)->load_force();
  if (!force) return Result<SessionInput>::failure("--session " + dir + ": " + force.error());
  auto track = read_tool_track(dir);
  if (!track) return Result<SessionInput>::failure("--session " + dir + ": " + track.error());
  SessionInput in;
  std::vector<TrackPoint> points(track->time_s.size());
  for (std::size_t i = 0; i < points.size(); ++i) points[i] = {track->time_s[i], track->mm[i], track->px[i]};
  in.log = join_force_and_track(*force, points, kMaxTrackGapS);
  in.track_time_s = track->time_s;
  in.disparity_px = track->disparity_px;
  in.notes.push_back("tool positions from " + track->source +
                     (track->source == "truth_tool.csv" ? " (simulator ground truth, not a tracker)" : ""));
  for (const auto& w : (*reader)->warnings()) in.notes.push_back("session: " + w);
  if ((*reader)->summary().frames > 0) {
    hal::session::SessionVideoReader video(*reader, hal::SourceId::Left);
    if (auto img = video.read(0)) {
      in.first_left = *img;
      if (in.first_left.channels() == 1) cv::cvtColor(in.first_left, in.first_left, cv::COLOR_GRAY2BGR);
    }
  }
  return in;
}


double mean_press_disparity_px(const st::PalpationAnalysis& analysis, const SessionInput& input) {
  // The track row nearest each contact time (rows are in time order).
  double sum = 0.0;
  int n = 0;
  for (const auto& p : analysis.points) {
    const auto& t = input.track_time_s;
    auto it = std::lower_bound(t.begin(), t.end(), p.press.t_contact_s);
    if (it == t.end()) continue;
    if (it != t.begin() && std::abs(*(it - 1) - p.press.t_contact_s) < std::abs(*it - p.press.t_contact_s)) --it;
    const double d = input.disparity_px[static_cast<std::size_t>(it - t.begin())];
    if (std::isfinite(d)) {
      sum += d;
      ++n;
    }
  }
  return n > 0 ? sum / n : std::nan("");
}

Result<SessionAnalysis> analyze_session(const std::string& dir, const st::AnalysisOptions& options) {
  auto input = input_from_session(dir);
  if (!input) return Result<SessionAnalysis>::failure(input.error());
  auto prepared = st::prepare_log(input->log);
  if (!prepared) return Result<SessionAnalysis>::failure(prepared.error());
  SessionAnalysis out;
  out.image = input->first_left.empty() ? blank_canvas(prepared->log) : input->first_left;
  auto analysis = st::analyze_palpation(prepared->log, out.image.size(), options);
  if (!analysis) return Result<SessionAnalysis>::failure(analysis.error());
  out.analysis = std::move(analysis.value());
  out.warnings = input->notes;
  out.warnings.insert(out.warnings.end(), prepared->warnings.begin(), prepared->warnings.end());
  out.mean_disparity_px = mean_press_disparity_px(out.analysis, *input);
  return out;
}

}  // namespace palpation::pipeline
