// palpation analyze: the stiffness analysis of one palpation log or session (docs/stiffness.md).
#include "cli/args.h"
#include "cli/commands.h"

#include <hal/session/session_format.h>
#include <hal/session/session_reader.h>
#include <stiffness/analysis.h>
#include <stiffness/overlay.h>
#include <stiffness/report.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

namespace fs = std::filesystem;
namespace st = palpation::stiffness;

const std::vector<OptionSpec>& specs() {
  static const std::vector<OptionSpec> s = {
      {"session", "DIR", "session folder: force.csv + tool positions from DIR/track.csv (palpation track) or truth_tool.csv (simulated)", false},
      {"log", "LOG.csv", "palpation log: time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px", false},
      {"image", "IMAGE", "image the map is drawn on (u_px,v_px are its pixels); default: a blank canvas", false},
      {"target-force", "N", "force the operator aimed for, newtons (default 8)", false},
      {"feature", "NAME", "grouping feature: depth (at the target force, default), dmax, hc_k", false},
      {"k", "N", "number of stiffness groups (default 2; a prior from pre-operative imaging)", false},
      {"out", "DIR", "output folder: points.csv, summary.json, map.png, force_depth.png", true},
  };
  return s;
}

bool write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
  return static_cast<bool>(f);
}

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
    char* end = nullptr;
    const std::string& s = rows[row][static_cast<std::size_t>(col)];
    const double v = std::strtod(s.c_str(), &end);
    return (end && *end == '\0') ? v : std::nan("");
  }
};

Result<CsvTable> read_table(const fs::path& p) {
  std::ifstream in(p);
  if (!in) return Result<CsvTable>::failure(p.string() + ": cannot open");
  CsvTable t;
  std::string line;
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    std::string cell;
    std::istringstream ss(l);
    while (std::getline(ss, cell, ',')) {
      if (!cell.empty() && cell.back() == '\r') cell.pop_back();
      f.push_back(cell);
    }
    if (!l.empty() && l.back() == ',') f.emplace_back();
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
  std::string source;
};

Result<ToolTrack> read_tool_track(const fs::path& dir) {
  struct Layout { const char* file; const char* x; const char* y; const char* z; const char* u; const char* v; };
  const Layout layouts[] = {{"track.csv", "X", "Y", "Z", "xl", "yl"}, {"truth_tool.csv", "x_mm", "y_mm", "z_mm", "xl_px", "yl_px"}};
  for (const auto& l : layouts) {
    if (!fs::exists(dir / l.file)) continue;
    auto t = read_table(dir / l.file);
    if (!t) return Result<ToolTrack>::failure(t.error());
    const int ct = t->column("time_s"), cx = t->column(l.x), cy = t->column(l.y), cz = t->column(l.z), cu = t->column(l.u),
              cv_ = t->column(l.v), cvis = t->column("visible");
    for (auto [c, name] : {std::pair<int, const char*>{ct, "time_s"}, {cx, l.x}, {cy, l.y}, {cz, l.z}, {cu, l.u}, {cv_, l.v}})
      if (c < 0) return Result<ToolTrack>::failure((dir / l.file).string() + ": missing column " + name);
    ToolTrack tr;
    tr.source = l.file;
    for (std::size_t r = 0; r < t->rows.size(); ++r) {
      const bool visible = cvis < 0 || t->number(r, cvis) != 0.0;  // an occluded tip is no measurement
      tr.time_s.push_back(t->number(r, ct));
      tr.mm.emplace_back(visible ? t->number(r, cx) : std::nan(""), t->number(r, cy), t->number(r, cz));
      tr.px.emplace_back(t->number(r, cu), t->number(r, cv_));
    }
    return tr;
  }
  return Result<ToolTrack>::failure("no tool positions in the session (neither track.csv from palpation track nor a "
                                    "simulator truth_tool.csv)");
}

// Joins the force samples with the tool track: positions linearly interpolated at each force
// time between track rows at most max_gap_s apart; elsewhere NaN (prepare_log drops the rows).
st::PalpationLog join_force_and_track(const std::vector<hal::ForceSample>& force, const ToolTrack& tr, double max_gap_s) {
  st::PalpationLog log;
  std::size_t j = 0;
  const double nan = std::nan("");
  for (const auto& s : force) {
    while (j + 1 < tr.time_s.size() && tr.time_s[j + 1] <= s.time_s) ++j;
    cv::Point3d p(nan, nan, nan);
    cv::Point2d q(nan, nan);
    if (j + 1 < tr.time_s.size() && tr.time_s[j] <= s.time_s && tr.time_s[j + 1] - tr.time_s[j] <= max_gap_s) {
      const double a = (s.time_s - tr.time_s[j]) / (tr.time_s[j + 1] - tr.time_s[j]);
      p = tr.mm[j] + (tr.mm[j + 1] - tr.mm[j]) * a;
      q = tr.px[j] + (tr.px[j + 1] - tr.px[j]) * a;
    }
    log.time_s.push_back(s.time_s);
    log.force_n.push_back(s.force_valid ? s.f_n : nan);
    log.tool_mm.push_back(p);
    log.image_px.push_back(q);
  }
  return log;
}

struct SessionInput {
  st::PalpationLog log;
  cv::Mat first_left;  // canvas for the map (empty if the video cannot be read)
  std::vector<std::string> notes;
};

Result<SessionInput> input_from_session(const std::string& dir) {
  if (!fs::is_directory(dir)) return Result<SessionInput>::failure("--session " + dir + ": not a folder");
  auto reader = hal::session::SessionReader::open(dir);
  if (!reader) return Result<SessionInput>::failure("--session " + dir + ": " + reader.error());
  if ((*reader)->force().empty()) return Result<SessionInput>::failure("--session " + dir + ": no force samples (force.csv is empty)");
  auto track = read_tool_track(dir);
  if (!track) return Result<SessionInput>::failure("--session " + dir + ": " + track.error());
  SessionInput in;
  in.log = join_force_and_track((*reader)->force(), *track, 0.2);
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

}  // namespace

int run_analyze(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "(--session DIR | --log LOG.csv [--image IMAGE]) [--target-force N] [--feature depth|dmax|hc_k] [--k N] --out DIR";
  auto args = Args::parse(argv, specs());
  if (!args) {
    err << "palpation analyze: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("analyze", synopsis,
                 "Finds the presses in a palpation log, fits Hunt-Crossley and Kelvin-Voigt models per point,\n"
                 "groups the points by stiffness (k-means with a no-contrast test) and maps the stiff regions.",
                 specs());
    return 0;
  }
  if (args->has("session") == args->has("log")) {
    err << "palpation analyze: give exactly one of --session DIR or --log LOG.csv\n";
    return 2;
  }
  st::AnalysisOptions opt;
  auto target = args->get_double("target-force", 8.0, 0.1, 100.0);
  if (!target) { err << "palpation analyze: " << target.error() << "\n"; return 2; }
  opt.segmentation.target_force_n = *target;
  if (auto f = args->get("feature"); f && !st::parse_feature(*f, opt.feature)) {
    err << "palpation analyze: --feature: '" << *f << "' is not one of depth, dmax, hc_k\n";
    return 2;
  }
  auto k = args->get_int("k", 2, 2, 8);
  if (!k) { err << "palpation analyze: " << k.error() << "\n"; return 2; }
  opt.kmeans.k = static_cast<int>(*k);
  opt.contrast.homogeneous_cv = -1;  // per-feature default

  st::PalpationLog raw;
  cv::Mat session_image;
  std::vector<std::string> notes;
  if (args->has("log")) {
    auto r = st::read_palpation_log_csv_file(*args->get("log"));
    if (!r) { err << "palpation analyze: " << r.error() << "\n"; return 2; }
    raw = std::move(r.value());
  } else {
    auto s = input_from_session(*args->get("session"));
    if (!s) { err << "palpation analyze: " << s.error() << "\n"; return 2; }
    raw = std::move(s->log);
    session_image = s->first_left;
    notes = s->notes;
  }
  auto prepared = st::prepare_log(raw);
  if (!prepared) { err << "palpation analyze: " << prepared.error() << "\n"; return 2; }

  cv::Mat image;
  if (auto path = args->get("image")) {
    image = cv::imread(*path, cv::IMREAD_COLOR);
    if (image.empty()) { err << "palpation analyze: --image " << *path << ": cannot read the image\n"; return 2; }
  } else if (!session_image.empty()) {
    image = session_image;
  } else {
    image = blank_canvas(prepared->log);
  }
  prepared->warnings.insert(prepared->warnings.begin(), notes.begin(), notes.end());

  auto analysis = st::analyze_palpation(prepared->log, image.size(), opt);
  if (!analysis) { err << "palpation analyze: " << analysis.error() << "\n"; return 2; }

  const fs::path dir(*args->get("out"));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) { err << "palpation analyze: --out " << dir.string() << ": cannot create the folder\n"; return 1; }

  cv::Mat map = image.clone();
  st::OverlayOptions ov;
  ov.draw_rectangle = true;
  st::draw_stiffness_overlay(map, st::make_stiffness_map(*analysis), ov);
  bool ok = false;
  try {  // imwrite reports some failures by exception
    ok = write_file(dir / "points.csv", st::points_csv(*analysis)) &&
         write_file(dir / "summary.json", st::summary_json(*analysis, prepared->warnings)) &&
         cv::imwrite((dir / "map.png").string(), map) &&
         cv::imwrite((dir / "force_depth.png").string(), st::render_force_depth_plot(*analysis));
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) { err << "palpation analyze: --out " << dir.string() << ": cannot write the results\n"; return 1; }

  for (const auto& w : prepared->warnings) err << "palpation analyze: warning: " << w << "\n";
  for (const auto& w : analysis->warnings) err << "palpation analyze: warning: " << w << "\n";
  out << analysis->points.size() << " presses; " << analysis->message << "; " << analysis->regions.regions.size()
      << (analysis->regions.regions.size() == 1 ? " region" : " regions") << " -> " << dir.string() << "\n";
  return 0;
}

}  // namespace palpation::cli
