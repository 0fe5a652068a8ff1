// Lung-surface tracking (issue 13) on the simulated rig's lung scenario against its landmark
// truth: per-template tracking RMSE, dominant frequencies, the stiff patch's pairs ranked most
// damped and found by the scan-region map, the BMFLC predictor beating constant velocity;
// `palpation surface` run in-process on a simulated session, and its bad-input errors.
#include "cli/commands.h"
#include "surface_cli.h"
#include "file_text.h"

#include <core/csv.h>
#include <core/numbers.h>
#include <hal/session/json.h>
#include <hal/sim/sim_rig.h>
#include <surface/surface_analysis.h>
#include <surface/surface_tracker.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace palpation;
using namespace palpation::surface;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::shared_ptr<const hal::sim::SimRig> lung(double seconds, std::uint64_t seed = 1) {
  hal::sim::SimRigOptions o;
  o.scenario = hal::sim::Scenario::Lung;
  o.seconds = seconds;
  o.seed = seed;
  auto r = hal::sim::SimRig::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return *r;
}

// Strongest frequency of a landmark's truth motion in [lo, hi] Hz on a 0.001 Hz grid (60 s of
// the analytic truth: no tracking, no spectral estimator of ours).
double truth_frequency(const hal::sim::SimRig& rig, int id, bool y_axis, double lo, double hi) {
  std::vector<double> v;
  const double rate = 30.0;
  for (int k = 0; k < 60 * 30; ++k) {
    const auto p = rig.landmarks(k / rate)[static_cast<std::size_t>(id)].left_px;
    v.push_back(y_axis ? p.y : p.x);
  }
  double mean = 0;
  for (double x : v) mean += x / static_cast<double>(v.size());
  double best = 0, f_best = 0;
  for (double f = lo; f <= hi; f += 0.001) {
    std::complex<double> s = 0;
    for (std::size_t i = 0; i < v.size(); ++i) s += (v[i] - mean) * std::polar(1.0, -2 * kPi * f * static_cast<double>(i) / rate);
    if (std::abs(s) > best) best = std::abs(s), f_best = f;
  }
  return f_best;
}

struct LungRun {
  std::vector<hal::sim::LandmarkTruth> truth0;
  std::vector<std::vector<TemplateSample>> frames;
  std::vector<double> rmse;  // per landmark template
  cv::Rect2d region;
  std::vector<TemplatePair> pairs;  // landmark rows and columns, then the scan lattice's
  int scan_from = 0;
  double ms_per_frame = 0;
};

// Tracks the 16 landmarks (clicked at their truth) and a scan lattice over the landmark grid,
// 12 s at 30 fps, left view.
const LungRun& lung_run() {
  static const LungRun run = [] {
    LungRun r;
    const auto rig = lung(12.0);
    r.truth0 = rig->landmarks(0.0);
    std::vector<cv::Point2d> clicks;
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const auto& l : r.truth0) {
      clicks.push_back(l.left_px);
      x0 = std::min(x0, l.left_px.x), y0 = std::min(y0, l.left_px.y);
      x1 = std::max(x1, l.left_px.x), y1 = std::max(y1, l.left_px.y);
    }
    // Neighbours on the 4 x 4 grid (rows and columns).
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 4; ++i) {
        if (i < 3) r.pairs.push_back({4 * j + i, 4 * j + i + 1});
        if (j < 3) r.pairs.push_back({4 * j + i, 4 * (j + 1) + i});
      }
    r.scan_from = static_cast<int>(r.pairs.size());
    r.region = cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
    SurfaceTrackerOptions o;
    o.threads = 2;
    auto tracker = SurfaceTracker::create(o);
    EXPECT_TRUE(tracker.ok());
    cv::Mat bgr, grey;
    rig->render_eye(0, hal::SourceId::Left, bgr);
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    const ScanLayout layout = scan_layout(r.region);
    std::vector<int> index(layout.points.size(), -1);
    for (std::size_t i = 0; i < layout.points.size(); ++i) {
      if (!tracker->check_template(grey, layout.points[i])) continue;
      index[i] = static_cast<int>(clicks.size());
      clicks.push_back(layout.points[i]);
    }
    for (const auto& p : layout.pairs)
      if (index[static_cast<std::size_t>(p.a)] >= 0 && index[static_cast<std::size_t>(p.b)] >= 0)
        r.pairs.push_back({index[static_cast<std::size_t>(p.a)], index[static_cast<std::size_t>(p.b)]});
    auto init = tracker->initialize(grey, clicks);
    EXPECT_TRUE(init.ok()) << (init.ok() ? "" : init.error());
    if (!init.ok()) return r;
    r.frames.push_back(*init);
    std::vector<double> se(r.truth0.size(), 0.0);
    std::vector<int> n(r.truth0.size(), 0);
    double track_s = 0;
    for (std::int64_t k = 1; k < rig->frame_count(); ++k) {
      rig->render_eye(k, hal::SourceId::Left, bgr);
      cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
      const auto t0 = std::chrono::steady_clock::now();
      r.frames.push_back(tracker->track(grey));
      track_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const auto truth = rig->landmarks(static_cast<double>(k) / rig->options().fps);
      for (std::size_t i = 0; i < truth.size(); ++i) {
        const TemplateSample& s = r.frames.back()[i];
        if (!s.has_position()) continue;
        const cv::Point2d e = s.position_px - truth[i].left_px;
        se[i] += e.dot(e);
        ++n[i];
      }
    }
    for (std::size_t i = 0; i < se.size(); ++i) r.rmse.push_back(n[i] > 0 ? std::sqrt(se[i] / n[i]) : 1e9);
    r.ms_per_frame = 1000.0 * track_s / static_cast<double>(std::max<std::size_t>(1, r.frames.size() - 1));
    std::printf("lung 12 s: %zu templates (16 landmarks + %zu scan), %.1f ms per frame on 2 threads\n", clicks.size(),
                clicks.size() - 16, r.ms_per_frame);
    return r;
  }();
  return run;
}

}  // namespace

TEST(SurfaceSim, LandmarksTrackedWithinTwoTenthsOfAPixel) {
  const LungRun& r = lung_run();
  ASSERT_EQ(r.rmse.size(), 16u);
  double worst = 0;
  for (std::size_t i = 0; i < r.rmse.size(); ++i) {
    int ok = 0;
    for (const auto& f : r.frames) ok += f[i].status == TrackStatus::ok;
    EXPECT_EQ(ok, static_cast<int>(r.frames.size())) << "landmark " << i << " lost in some frames";
    EXPECT_LE(r.rmse[i], 0.2) << "landmark " << i;
    worst = std::max(worst, r.rmse[i]);
  }
  std::printf("tracking RMSE per landmark template (px):");
  for (double e : r.rmse) std::printf(" %.3f", e);
  std::printf("; worst %.3f (target <= 0.2)\n", worst);
}

TEST(SurfaceSim, DominantFrequenciesMatchTheTruth) {
  const LungRun& r = lung_run();
  const auto rig = lung(12.0);
  const SurfaceReport rep = analyze_surface(r.frames, 30.0, {}, {});
  double worst_r = 0, worst_c = 0;
  for (int id : {0, 5, 10, 15}) {
    const double fr = truth_frequency(*rig, id, true, 0.1, 0.9);
    const double fc = truth_frequency(*rig, id, true, 1.2, 2.5);
    const AxisReport& y = rep.templates[static_cast<std::size_t>(id)].y;
    ASSERT_FALSE(y.components.respiratory.empty());
    ASSERT_FALSE(y.components.cardiac.empty());
    const double er = std::abs(y.components.respiratory[0].frequency_hz - fr);
    const double ec = std::abs(y.components.cardiac[0].frequency_hz - fc);
    EXPECT_LE(er, 0.02) << "landmark " << id << " respiratory " << y.components.respiratory[0].frequency_hz << " truth " << fr;
    EXPECT_LE(ec, 0.02) << "landmark " << id << " cardiac " << y.components.cardiac[0].frequency_hz << " truth " << fc;
    worst_r = std::max(worst_r, er);
    worst_c = std::max(worst_c, ec);
    if (id == 0)
      std::printf("landmark 0 y: respiratory %.4f Hz (truth %.3f), cardiac %.4f Hz (truth %.3f)\n",
                  y.components.respiratory[0].frequency_hz, fr, y.components.cardiac[0].frequency_hz, fc);
  }
  std::printf("dominant frequency error: respiratory %.4f Hz, cardiac %.4f Hz (target <= 0.02)\n", worst_r, worst_c);
}

TEST(SurfaceSim, BmflcPredictsBetterThanConstantVelocity) {
  const LungRun& r = lung_run();
  const SurfaceReport rep = analyze_surface(r.frames, 30.0, {}, {});
  double b = 0, c = 0;
  for (std::size_t i = 0; i < 16; ++i) {
    const TemplateReport& t = rep.templates[i];
    for (const AxisReport* a : {&t.x, &t.y}) {
      ASSERT_TRUE(std::isfinite(a->nrmse_bmflc) && std::isfinite(a->nrmse_cv));
      EXPECT_LT(a->nrmse_bmflc, a->nrmse_cv) << "template " << i;
      b += a->nrmse_bmflc / 32, c += a->nrmse_cv / 32;
    }
  }
  std::printf("inter-frame prediction NRMSE, mean of 16 templates x 2 axes: BMFLC %.4f, constant velocity %.4f\n", b, c);
}

TEST(SurfaceSim, StiffPatchPairsRankedMostDampedAndMapped) {
  const LungRun& r = lung_run();
  const SurfaceReport rep = analyze_surface(r.frames, 30.0, r.pairs, r.region);
  // Landmark pairs: those with both ends in the patch must take the first ranks among the
  // landmark pairs.
  std::vector<std::pair<int, bool>> ranks;  // rank among landmark pairs, on the patch
  int stiff = 0;
  for (int p = 0; p < r.scan_from; ++p) {
    const auto& pr = r.pairs[static_cast<std::size_t>(p)];
    const bool on = r.truth0[static_cast<std::size_t>(pr.a)].in_stiff_patch && r.truth0[static_cast<std::size_t>(pr.b)].in_stiff_patch;
    stiff += on;
    ranks.push_back({rep.pairs[static_cast<std::size_t>(p)].strain.rank, on});
  }
  ASSERT_GE(stiff, 1);
  std::sort(ranks.begin(), ranks.end());
  std::printf("landmark pairs by swing (most damped first):");
  for (const auto& x : ranks) std::printf(" %s", x.second ? "STIFF" : "soft");
  std::printf("\n");
  for (int i = 0; i < stiff; ++i) EXPECT_TRUE(ranks[static_cast<std::size_t>(i)].second) << "place " << i;
  // The scan map's stiff region lies on the patch.
  ASSERT_TRUE(rep.map.has_value());
  const StiffRegion& s = rep.map->stiff;
  ASSERT_TRUE(s.found) << s.reason;
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const auto& l : r.truth0)
    if (l.in_stiff_patch)
      x0 = std::min(x0, l.left_px.x), y0 = std::min(y0, l.left_px.y), x1 = std::max(x1, l.left_px.x),
      y1 = std::max(y1, l.left_px.y);
  std::printf("stiff region centre (%.0f, %.0f), confidence %.3f; patch landmarks span x %.0f..%.0f y %.0f..%.0f\n",
              s.centre_px.x, s.centre_px.y, s.confidence, x0, x1, y0, y1);
  EXPECT_GE(s.centre_px.x, x0 - 30);
  EXPECT_LE(s.centre_px.x, x1 + 30);
  EXPECT_GE(s.centre_px.y, y0 - 30);
  EXPECT_LE(s.centre_px.y, y1 + 30);
  EXPECT_GT(s.confidence, 0.9);
}

namespace {

using CliRun = test::SurfaceCliRun;
using test::surface_cli;
fs::path scratch(const std::string& name) { return test::surface_scratch(name); }

// A 2 s simulated lung session (once) and its first-frame landmark clicks.
const fs::path& short_session() {
  static const fs::path dir = [] {
    const fs::path d = scratch("lung_session");
    std::ostringstream out, err;
    const int code = cli::run_simulate({"--scenario", "lung", "--seconds", "2", "--out", d.string()}, out, err);
    EXPECT_EQ(code, 0) << err.str();
    return d;
  }();
  return dir;
}

std::string clicks_text(int count) {
  const auto rig = lung(2.0);
  std::string s;
  const auto lm = rig->landmarks(0.0);
  for (int i = 0; i < count; ++i)
    s += (i ? ";" : "") + numbers::format_fixed(lm[static_cast<std::size_t>(i)].left_px.x, 2) + "," +
         numbers::format_fixed(lm[static_cast<std::size_t>(i)].left_px.y, 2);
  return s;
}

void expect_one_line_error(const CliRun& r, const std::string& mentions) {
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(mentions), std::string::npos) << r.err;
}

}  // namespace

TEST(SurfaceCli, WritesTheFilesOfTheContract) {
  const fs::path out = scratch("surface_out");
  const CliRun r = surface_cli({"--session", short_session().string(), "--click", clicks_text(4), "--pairs", "0-1,2-3",
                                "--scan-region", "250,150,200,150", "--out", out.string()});
  ASSERT_EQ(r.code, 0) << r.err;
  // 60 frames do not exceed the 60-frame warm-up: a warning, no NRMSE, no crash.
  EXPECT_NE(r.err.find("warm-up"), std::string::npos) << r.err;
  const std::string tracks = test::slurp(out / "tracks.csv");
  ASSERT_EQ(tracks.rfind("frame,time_s,template,x,y,pred_x,pred_y,score,status\n", 0), 0u);
  std::istringstream lines(tracks);
  std::string line;
  std::getline(lines, line);
  int rows = 0, templates = 0;
  while (std::getline(lines, line)) {
    const auto f = csv::split(line);
    ASSERT_EQ(f.size(), 9u) << line;
    std::int64_t frame = 0, t = 0;
    ASSERT_TRUE(numbers::parse_int64(f[0], frame));
    ASSERT_TRUE(numbers::parse_int64(f[2], t));
    templates = std::max<int>(templates, static_cast<int>(t) + 1);
    EXPECT_TRUE(f[8] == "ok" || f[8] == "lost" || f[8] == "reacquired") << line;
    if (f[8] != "lost") {
      EXPECT_TRUE(numbers::parse_double(f[3]).has_value()) << line;
    }
    ++rows;
  }
  EXPECT_GT(templates, 4);  // the scan lattice's templates after the clicks
  EXPECT_EQ(rows, 60 * templates);
  EXPECT_EQ(test::slurp(out / "strain.csv").rfind("frame,time_s,pair,strain\n", 0), 0u);
  EXPECT_EQ(test::slurp(out / "psd.csv").rfind("template,axis,freq_hz,power\n", 0), 0u);
  auto j = hal::json::parse(test::slurp(out / "summary.json"));
  ASSERT_TRUE(j.ok()) << j.error();
  EXPECT_EQ((*j)["templates"].size(), static_cast<std::size_t>(templates));
  EXPECT_TRUE((*j)["templates"][0]["prediction_nrmse"]["bmflc"]["x"].is_null());
  EXPECT_GE((*j)["pairs"].size(), 2u);
  EXPECT_TRUE((*j)["stiff_region"].is_object());
  for (const char* png : {"displacement.png", "psd.png", "strain.png", "damping_map.png"})
    EXPECT_TRUE(fs::exists(out / png)) << png;
}

TEST(SurfaceCli, BadInputGivesOneLineErrors) {
  const std::string s = short_session().string();
  const std::string o = scratch("bad").string();
  expect_one_line_error(surface_cli({"--session", s, "--click", "5,100", "--out", o}), "border");
  expect_one_line_error(surface_cli({"--session", s, "--click", "141.25,92.52;300,200;141.25,92.52", "--out", o}),
                        "identical");
  expect_one_line_error(surface_cli({"--session", s, "--click", clicks_text(3), "--pairs", "0-1,2-2", "--out", o}),
                        "itself");
  expect_one_line_error(surface_cli({"--session", s, "--click", clicks_text(3), "--pairs", "0-3", "--out", o}),
                        "outside");
  expect_one_line_error(surface_cli({"--session", s, "--click", "1,2;3", "--out", o}), "x,y");
  expect_one_line_error(surface_cli({"--session", s, "--fps", "3", "--click", clicks_text(1), "--out", o}), "Nyquist");
  expect_one_line_error(surface_cli({"--video", "/nonexistent.mp4", "--click", "100,100", "--out", o}), "no such file");
  expect_one_line_error(surface_cli({"--click", "100,100", "--out", o}), "--session");
  expect_one_line_error(surface_cli({"--session", s, "--click", clicks_text(1), "--scan-region", "0,0,-5,4", "--out", o}),
                        "scan-region");
}
