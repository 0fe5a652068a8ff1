// palpation surface: lung-surface tracking (thesis chapter 3) of clicked templates in a
// recorded session's left view or a video / image sequence: tracks, BMFLC and constant-velocity
// predictions, PSD, lateral strain of template pairs and, over a scan region, the damping map
// and the most likely stiff region. See docs/surface.md.
#include "cli/commands.h"
#include "cli/frame_sources.h"

#include <core/numbers.h>
#include <hal/session/json.h>
#include <hal/session/session_reader.h>
#include <surface/plots.h>
#include <surface/scan_templates.h>
#include <surface/surface_analysis.h>
#include <surface/surface_tracker.h>
#include <tracking/calibration_images.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <locale>
#include <memory>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

namespace fs = std::filesystem;
using namespace palpation::surface;

const std::vector<OptionSpec> kSpecs = {
    {"session", "DIR", "recorded session folder (its left view and frame times are used)", false},
    {"video", "VIDEO_OR_GLOB", "video file, or image glob (quote it; natural order: 2 before 10)", false},
    {"fps", "F", "frame rate (default: the session's or the video's; image sequences 30)", false},
    {"click", "\"x1,y1;x2,y2;...\"", "template centres in pixels of the first frame (template i = click i)", true},
    {"pairs", "\"0-1,2-3\"", "template pairs whose lateral strain (eq. 3.18) is reported", false},
    {"scan-region", "x,y,w,h", "also sample template pairs along scan lines over this region: damping map, stiff region",
     false},
    {"window", "N", "search window side around the prediction, px (default 150; widened on a low score)", false},
    {"out", "DIR", "output folder: tracks.csv, strain.csv, psd.csv, summary.json, *.png", true},
};

Result<std::vector<cv::Point2d>> parse_clicks(const std::string& text) {
  using R = Result<std::vector<cv::Point2d>>;
  std::vector<cv::Point2d> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(';', start), text.size());
    const std::string item = text.substr(start, end - start);
    const std::size_t comma = item.find(',');
    double x = 0, y = 0;
    if (comma == std::string::npos || !numbers::parse_double(std::string_view(item).substr(0, comma), x) ||
        !numbers::parse_double(std::string_view(item).substr(comma + 1), y))
      return R::failure("--click: '" + item + "' is not x,y (clicks are separated by ';')");
    out.emplace_back(x, y);
    start = end + 1;
  }
  return out;
}

Result<cv::Rect2d> parse_region(const std::string& text) {
  double v[4];
  std::size_t start = 0;
  for (int i = 0; i < 4; ++i) {
    const std::size_t end = i < 3 ? text.find(',', start) : text.size();
    if (end == std::string::npos || !numbers::parse_double(std::string_view(text).substr(start, end - start), v[i]))
      return Result<cv::Rect2d>::failure("--scan-region '" + text + "' is not x,y,w,h");
    start = end + 1;
  }
  if (!(v[2] > 0 && v[3] > 0)) return Result<cv::Rect2d>::failure("--scan-region: width and height must be positive");
  return cv::Rect2d(v[0], v[1], v[2], v[3]);
}

const char* status_text(TrackStatus s) { return tracking::to_string(s); }

std::string px(double v) { return numbers::format_fixed(v, 3); }

hal::json::Value number(double v) { return std::isfinite(v) ? hal::json::Value(v) : hal::json::Value(nullptr); }

hal::json::Value peaks_json(const std::vector<SpectralPeak>& peaks) {
  hal::json::Value a = hal::json::Value::array();
  for (const auto& p : peaks) a.push_back(number(p.frequency_hz));
  return a;
}

std::string summary_json(const SurfaceReport& r, const std::string& input, std::size_t frames, double fps,
                         int clicked, const std::vector<TemplatePair>& pairs, int scan_pairs_from,
                         const std::vector<std::string>& warnings) {
  using J = hal::json::Value;
  J j = J::object();
  j["input"] = input;
  j["frames"] = frames;
  j["fps"] = number(fps);
  j["templates_clicked"] = clicked;
  J ts = J::array();
  for (const auto& t : r.templates) {
    J o = J::object();
    o["template"] = t.index;
    o["source"] = t.index < clicked ? "click" : "scan";
    o["reference_px"] = J::array({number(t.reference_px.x), number(t.reference_px.y)});
    o["frames_ok"] = t.ok;
    o["frames_lost"] = t.lost;
    o["frames_reacquired"] = t.reacquired;
    J reasons = J::object();
    for (const auto& [reason, n] : t.loss_reasons) reasons[reason] = n;
    o["loss_reasons"] = reasons;
    J dom = J::object(), resp = J::object(), card = J::object(), nb = J::object(), nc = J::object();
    const AxisReport* ax[2] = {&t.x, &t.y};
    const char* names[2] = {"x", "y"};
    for (int a = 0; a < 2; ++a) {
      dom[names[a]] = peaks_json(ax[a]->peaks);
      resp[names[a]] = peaks_json(ax[a]->components.respiratory);
      card[names[a]] = peaks_json(ax[a]->components.cardiac);
      nb[names[a]] = number(ax[a]->nrmse_bmflc);
      nc[names[a]] = number(ax[a]->nrmse_cv);
    }
    o["dominant_frequencies_hz"] = dom;
    o["respiratory_hz"] = resp;
    o["cardiac_hz"] = card;
    o["prediction_nrmse"] = J::object({{"bmflc", nb}, {"constant_velocity", nc}});
    ts.push_back(o);
  }
  j["templates"] = ts;
  // Pairs, most damped first (ranked), then the unranked.
  std::vector<const PairReport*> order;
  for (const auto& p : r.pairs) order.push_back(&p);
  std::stable_sort(order.begin(), order.end(), [](const PairReport* a, const PairReport* b) {
    const int ra = a->strain.rank > 0 ? a->strain.rank : 1 << 30, rb = b->strain.rank > 0 ? b->strain.rank : 1 << 30;
    return ra < rb;
  });
  J ps = J::array();
  for (const PairReport* p : order) {
    J o = J::object();
    o["pair"] = p->strain.pair;
    o["templates"] = J::array({pairs[static_cast<std::size_t>(p->strain.pair)].a, pairs[static_cast<std::size_t>(p->strain.pair)].b});
    o["source"] = p->strain.pair < scan_pairs_from ? "pairs" : "scan";
    o["rank"] = p->strain.rank > 0 ? J(p->strain.rank) : J(nullptr);
    o["strain_peak_to_peak"] = number(p->strain.swing.peak_to_peak);
    o["strain_std"] = number(p->strain.swing.std_dev);
    o["damping"] = number(p->strain.damping);
    o["samples"] = p->strain.swing.samples;
    ps.push_back(o);
  }
  j["pairs"] = ps;
  if (r.map) {
    const StiffRegion& s = r.map->stiff;
    J o = J::object();
    o["scan_region_px"] = J::array({r.map->region_px.x, r.map->region_px.y, r.map->region_px.width, r.map->region_px.height});
    o["found"] = s.found;
    if (s.found) {
      o["box_px"] = J::array({s.box_px.x, s.box_px.y, s.box_px.width, s.box_px.height});
      o["centre_px"] = J::array({s.centre_px.x, s.centre_px.y});
      o["confidence"] = number(s.confidence);
      o["pairs_inside"] = s.pairs_inside;
    } else {
      o["reason"] = s.reason;
    }
    o["peak_damping"] = number(s.peak_damping);
    j["stiff_region"] = o;
  } else {
    j["stiff_region"] = nullptr;
  }
  J w = J::array();
  for (const auto& s : warnings) w.push_back(s);
  j["warnings"] = w;
  return hal::json::dump(j) + "\n";
}

bool write_text(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
  return static_cast<bool>(f);
}

cv::Mat stack(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat out;
  cv::vconcat(a, b, out);
  return out;
}

// The scan region's trackable lattice points become templates after the clicks; their scan
// pairs follow the --pairs ones.
Status add_scan_region(const SurfaceTracker& tracker, const cv::Mat& grey, const cv::Rect2d& region,
                       std::vector<cv::Point2d>& all_clicks, std::vector<TemplatePair>& pairs,
                       std::vector<std::string>& warnings) {
  const ScanTemplates scan = add_scan_templates(tracker, grey, region, all_clicks, pairs);
  if (scan.skipped > 0)
    warnings.push_back("scan region: " + std::to_string(scan.skipped) + " of " + std::to_string(scan.lattice_points) +
                       " lattice points left out (border, no texture or highlight)");
  if (scan.pairs_added == 0)
    return Status::failure("--scan-region: no trackable template pair fits in the region (lattice step 50 px)");
  return Status::success();
}

// strain.csv: frame,time_s,pair,strain.
std::string strain_csv(const SurfaceReport& report, const std::vector<double>& times) {
  std::ostringstream strain;
  strain.imbue(std::locale::classic());
  strain << "frame,time_s,pair,strain\n";
  for (std::size_t k = 0; k < times.size(); ++k)
    for (std::size_t p = 0; p < report.pairs.size(); ++p)
      strain << k << ',' << numbers::format_fixed(times[k], 4) << ',' << p << ','
             << numbers::format_fixed(report.pairs[p].series[k], 6) << '\n';
  return strain.str();
}

// psd.csv: template,axis,freq_hz,power.
std::string psd_csv(const SurfaceReport& report) {
  std::ostringstream psd;
  psd.imbue(std::locale::classic());
  psd << "template,axis,freq_hz,power\n";
  for (const auto& tr : report.templates) {
    const AxisReport* ax[2] = {&tr.x, &tr.y};
    for (int a = 0; a < 2; ++a)
      for (std::size_t b = 0; b < ax[a]->psd.power.size(); ++b)
        psd << tr.index << ',' << (a == 0 ? "x" : "y") << ',' << numbers::format_fixed(ax[a]->psd.frequency_hz[b], 4)
            << ',' << numbers::format_general(ax[a]->psd.power[b], 6) << '\n';
  }
  return psd.str();
}

// displacement.png, psd.png, strain.png (the clicked templates, or all when there are only
// scan templates, up to 8; the first 8 pairs) and damping_map.png with a scan region.
bool write_plots(const fs::path& dir, const SurfaceReport& report, const std::vector<std::vector<TemplateSample>>& frames,
                 const std::vector<double>& times, std::size_t clicked, const std::vector<TemplatePair>& pairs,
                 const cv::Mat& first_bgr) {
  const std::size_t shown = std::min<std::size_t>(8, clicked == 0 ? report.templates.size() : clicked);
  std::vector<PlotSeries> dx, dy, pw;
  std::vector<double> fx;
  for (std::size_t i = 0; i < shown; ++i) {
    PlotSeries sx{"T" + std::to_string(i) + " x", {}}, sy{"T" + std::to_string(i) + " y", {}};
    for (const auto& f : frames) {
      sx.y.push_back(f[i].has_position() ? f[i].position_px.x - frames[0][i].position_px.x : NAN);
      sy.y.push_back(f[i].has_position() ? f[i].position_px.y - frames[0][i].position_px.y : NAN);
    }
    dx.push_back(std::move(sx));
    dy.push_back(std::move(sy));
    if (fx.empty()) fx = report.templates[i].x.psd.frequency_hz;
    if (report.templates[i].x.psd.power.size() == fx.size())
      pw.push_back({"T" + std::to_string(i) + " x", report.templates[i].x.psd.power});
  }
  std::vector<PlotSeries> st;
  for (std::size_t p = 0; p < std::min<std::size_t>(8, report.pairs.size()); ++p) {
    const auto& pr = pairs[p];
    st.push_back({"T" + std::to_string(pr.a) + "-T" + std::to_string(pr.b), report.pairs[p].series});
  }
  PlotOptions po;
  po.x_label = "time (s)";
  po.y_label = "displacement x (px)";
  po.title = "Template displacement in x (thesis fig. 3.5)";
  const cv::Mat px_plot = line_plot(times, dx, po);
  po.y_label = "displacement y (px)";
  po.title = "Template displacement in y (thesis fig. 3.6)";
  const cv::Mat py_plot = line_plot(times, dy, po);
  PlotOptions pp;
  pp.title = "Welch PSD of the x displacement (thesis fig. 3.7)";
  pp.x_label = "frequency (Hz)";
  pp.y_label = "px^2/Hz (log10)";
  pp.log_y = true;
  PlotOptions sp;
  sp.title = "Lateral strain eq. 3.18 (thesis fig. 3.14)";
  sp.x_label = "time (s)";
  sp.y_label = "strain";
  try {
    bool ok = cv::imwrite((dir / "displacement.png").string(), stack(px_plot, py_plot)) &&
              cv::imwrite((dir / "psd.png").string(), line_plot(fx, pw, pp)) &&
              cv::imwrite((dir / "strain.png").string(), line_plot(times, st, sp));
    if (ok && report.map) {
      std::vector<cv::Point2d> refs;
      for (const auto& tr : report.templates) refs.push_back(tr.reference_px);
      ok = cv::imwrite((dir / "damping_map.png").string(), damping_overlay(first_bgr, *report.map, refs));
    }
    return ok;
  } catch (const cv::Exception&) {
    return false;
  }
}

}  // namespace

int run_surface(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "(--session DIR | --video VIDEO_OR_GLOB) [--fps F] --click \"x1,y1;x2,y2;...\" [--pairs \"0-1,2-3\"] "
      "[--scan-region x,y,w,h] [--window N] --out DIR";
  auto args = Args::parse(argv, kSpecs);
  if (!args.ok()) {
    err << "palpation surface: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("surface", synopsis,
                 "Tracks the clicked lung-surface templates (thesis ch. 3: 50x50 templates, scale/rotation update,\n"
                 "gradient NCC, BMFLC Kalman window prediction) and writes to DIR:\n"
                 "  tracks.csv  frame,time_s,template,x,y,pred_x,pred_y,score,status\n"
                 "  strain.csv  frame,time_s,pair,strain (eq. 3.18; pairs: --pairs first, then the scan pairs)\n"
                 "  psd.csv     template,axis,freq_hz,power (Welch, px^2/Hz)\n"
                 "  summary.json, displacement.png, psd.png, strain.png (damping_map.png with --scan-region)",
                 kSpecs);
    return 0;
  }
  const auto fail = [&](const std::string& msg, int code) {
    err << "palpation surface: " << msg << "\n";
    return code;
  };
  const bool use_session = args->has("session");
  if (use_session == args->has("video")) return fail("give either --session DIR or --video VIDEO_OR_GLOB", 2);
  auto clicks = parse_clicks(*args->get("click"));
  if (!clicks.ok()) return fail(clicks.error(), 2);
  const auto window = args->get_int("window", 150, 20, 4000);
  if (!window.ok()) return fail(window.error(), 2);
  const auto fps_opt = args->get_double("fps", 30.0, 1e-3, 1e5);
  if (!fps_opt.ok()) return fail(fps_opt.error(), 2);
  std::optional<cv::Rect2d> region;
  if (args->has("scan-region")) {
    auto r = parse_region(*args->get("scan-region"));
    if (!r.ok()) return fail(r.error(), 2);
    region = *r;
  }
  std::vector<TemplatePair> pairs;
  if (args->has("pairs")) {
    auto p = parse_pairs(*args->get("pairs"), static_cast<int>(clicks->size()));
    if (!p.ok()) return fail("--pairs: " + p.error(), 2);
    pairs = *p;
  }

  // Input: the session's left view, or a video / image glob.
  std::unique_ptr<FrameSource> source;
  double fps = *fps_opt;
  std::string input;
  if (use_session) {
    input = *args->get("session");
    auto session = hal::session::SessionReader::open(input);
    if (!session.ok()) return fail(session.error(), 2);
    if (!args->has("fps") && (*session)->metadata().fps > 0) fps = (*session)->metadata().fps;
    source = session_eye_source(*session, hal::SourceId::Left);
  } else {
    input = *args->get("video");
    auto opened = open_frame_source("video", input, fps, args->has("fps"));
    if (!opened.ok()) return fail(opened.error(), 2);
    source = std::move(opened->source);
    fps = opened->fps;
  }

  SurfaceTrackerOptions to;
  to.window_px = static_cast<int>(*window);
  to.max_window_px = std::max(to.max_window_px, to.window_px);
  to.bmflc.frame_rate_hz = fps;
  to.constant_velocity.frame_rate_hz = fps;
  auto tracker = SurfaceTracker::create(to);
  if (!tracker.ok()) return fail(tracker.error() + " (--fps " + numbers::format_general(fps) + ")", 2);

  const fs::path dir(*args->get("out"));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) return fail("--out " + dir.string() + ": cannot create the folder", 1);
  std::ofstream tracks(dir / "tracks.csv", std::ios::binary);
  tracks.imbue(std::locale::classic());
  if (!tracks) return fail("--out " + dir.string() + ": cannot write tracks.csv", 1);
  tracks << "frame,time_s,template,x,y,pred_x,pred_y,score,status\n";
  // A run that fails leaves no tracks.csv behind (it would be a partial table next to no
  // other result, or a header alone after a refused click).
  const auto fail_run = [&](const std::string& message, int code) {
    tracks.close();
    std::error_code ignored;
    fs::remove(dir / "tracks.csv", ignored);
    return fail(message, code);
  };

  std::vector<std::string> warnings;
  std::vector<std::vector<TemplateSample>> frames;
  std::vector<double> times;
  std::vector<cv::Point2d> all_clicks = *clicks;
  cv::Mat image, grey, first_bgr;
  double t = 0;
  std::string error;
  int scan_pairs_from = static_cast<int>(pairs.size());
  while (source->next(image, t, error)) {
    to_grey(image, grey);
    std::vector<TemplateSample> s;
    if (frames.empty()) {
      if (image.channels() == 3) first_bgr = image.clone(); else cv::cvtColor(grey, first_bgr, cv::COLOR_GRAY2BGR);
      // The clicks first (each must be trackable), then the scan lattice's trackable points.
      for (std::size_t i = 0; i < clicks->size(); ++i)
        if (Status ok = tracker->check_template(grey, (*clicks)[i]); !ok)
          return fail_run("--click: template " + std::to_string(i) + " at (" + numbers::format_general((*clicks)[i].x) + "," +
                          numbers::format_general((*clicks)[i].y) + "): " + ok.error(),
                      2);
      if (region)
        if (Status st = add_scan_region(*tracker, grey, *region, all_clicks, pairs, warnings); !st)
          return fail_run(st.error(), 2);
      auto init = tracker->initialize(grey, all_clicks);
      if (!init.ok()) return fail_run("--click: " + init.error(), 2);
      s = *init;
    } else {
      if (grey.size() != first_bgr.size()) return fail_run(input + ": frame " + std::to_string(frames.size()) + " changes the image size", 2);
      s = tracker->track(grey);
    }
    const std::size_t k = frames.size();
    for (std::size_t i = 0; i < s.size(); ++i) {
      const TemplateSample& x = s[i];
      tracks << k << ',' << numbers::format_fixed(t, 4) << ',' << i << ','
             << (x.has_position() ? px(x.position_px.x) : "") << ',' << (x.has_position() ? px(x.position_px.y) : "")
             << ',' << px(x.predicted_px.x) << ',' << px(x.predicted_px.y) << ',' << numbers::format_fixed(x.score, 4)
             << ',' << status_text(x.status) << '\n';
    }
    frames.push_back(std::move(s));
    times.push_back(t);
  }
  if (!error.empty()) return fail_run(error, 1);
  if (frames.empty()) return fail_run(input + ": no frames", 2);
  tracks.close();
  if (!tracks) return fail("--out " + dir.string() + ": cannot write tracks.csv", 1);

  const SurfaceReport report = analyze_surface(frames, fps, pairs, region ? *region : cv::Rect2d(), {});
  warnings.insert(warnings.end(), report.warnings.begin(), report.warnings.end());

  const bool ok = write_text(dir / "strain.csv", strain_csv(report, times)) && write_text(dir / "psd.csv", psd_csv(report)) &&
                  write_text(dir / "summary.json", summary_json(report, input, frames.size(), fps,
                                                                static_cast<int>(clicks->size()), pairs, scan_pairs_from,
                                                                warnings)) &&
                  write_plots(dir, report, frames, times, clicks->size(), pairs, first_bgr);
  if (!ok) return fail("--out " + dir.string() + ": cannot write the results", 1);
  for (const auto& w : warnings) err << "palpation surface: warning: " << w << "\n";
  out << report.templates.size() << " templates over " << frames.size() << " frames, " << report.pairs.size()
      << " pairs";
  if (report.map)
    out << "; stiff region: "
        << (report.map->stiff.found ? "confidence " + numbers::format_fixed(report.map->stiff.confidence, 2)
                                    : std::string("none"));
  out << " -> " << dir.string() << "\n";
  return 0;
}

}  // namespace palpation::cli
