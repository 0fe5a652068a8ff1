// palpation analyze: the stiffness analysis of one palpation log or session (docs/stiffness.md).
#include <pipeline/session_analysis.h>
#include <pipeline/command_line.h>
#include "cli/commands.h"

#include <stiffness/analysis.h>
#include <stiffness/overlay.h>
#include <stiffness/report.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <locale>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

namespace fs = std::filesystem;
namespace st = palpation::stiffness;
using pipeline::blank_canvas;
using pipeline::input_from_session;

const std::vector<OptionSpec>& specs() {
  static const std::vector<OptionSpec> s = {
      {"session", "DIR", "session folder: force.csv + tool positions from DIR/track.csv (palpation track) or truth_tool.csv (simulated)", false},
      {"log", "LOG.csv", "palpation log: time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px", false},
      {"image", "IMAGE", "image the map is drawn on (u_px,v_px are its pixels); default: a blank canvas", false},
      {"target-force", "N", "force the operator aimed for, newtons (default 8)", false},
      {"feature", "NAME", "grouping feature: elastic_depth (default: the top of the loading curve carried to the target force), depth (on the loading curve at the target force), dmax, hc_k, hc_depth", false},
      {"k", "N", "number of stiffness groups (default 2; a prior from pre-operative imaging)", false},
      {"out", "DIR", "output folder: points.csv, summary.json, map.png, force_depth.png", true},
  };
  return s;
}

bool write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f.imbue(std::locale::classic());
  f << text;
  return static_cast<bool>(f);
}

}  // namespace

int run_analyze(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "(--session DIR | --log LOG.csv [--image IMAGE]) [--target-force N] [--feature elastic_depth|depth|dmax|hc_k|hc_depth] [--k N] --out DIR";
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
    err << "palpation analyze: --feature: '" << *f << "' is not one of elastic_depth, depth, dmax, hc_k, hc_depth\n";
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
