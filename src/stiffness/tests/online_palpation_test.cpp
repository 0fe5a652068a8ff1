// The online analysis against the offline one, analyze_palpation(prepare_log(log)), on the same
// logs fed in chunks of 1, 33 and random sizes:
//  - live (before finish(), what the GUI shows): same presses, flags, classes, clusters, status,
//    peak times; depths within 0.05 mm; onset and release within 0.03 s, the fitted contact
//    time within 0.2 s (online_palpation.h says why these can move);
//  - finished: identical, bit for bit, for streams within the statistics window; the live
//    tolerances for longer ones;
//  - latency, prepare_log's rules, bounded memory over ten minutes at 1 kHz, a hold longer than
//    the window, finish() on a cut log, reset(), create().
// Measured differences: see the comments of the first and third test (they print them) and
// docs/stiffness.md.

#include "synthetic_palpation.h"

#include <stiffness/analysis.h>
#include <stiffness/online_palpation.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <time.h>

using namespace palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;

namespace {

const cv::Size kImage(640, 480);

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

PalpationLog slice(const PalpationLog& l, std::size_t a, std::size_t b) {
  PalpationLog s;
  for (std::size_t i = a; i < b && i < l.size(); ++i) {
    s.time_s.push_back(l.time_s[i]);
    s.force_n.push_back(l.force_n[i]);
    s.tool_mm.push_back(l.tool_mm[i]);
    s.image_px.push_back(l.image_px[i]);
  }
  return s;
}

// Where in the stream each press was finalised: first and last row time of that append.
struct Finalisation {
  double chunk_first_s, chunk_last_s;
};

using Chunker = std::function<std::size_t()>;

std::vector<Finalisation> feed(OnlinePalpation& online, const PalpationLog& log, const Chunker& next_chunk) {
  std::vector<Finalisation> out;
  for (std::size_t i = 0; i < log.size();) {
    const std::size_t j = std::min(log.size(), i + std::max<std::size_t>(1, next_chunk()));
    const int k = online.append(slice(log, i, j));
    for (int m = 0; m < k; ++m) out.push_back({log.time_s[i], log.time_s[j - 1]});
    i = j;
  }
  return out;
}

PalpationAnalysis offline(const PalpationLog& log, const AnalysisOptions& o = {}) {
  auto prepared = prepare_log(log);
  EXPECT_TRUE(prepared.ok()) << (prepared.ok() ? "" : prepared.error());
  auto a = analyze_palpation(prepared->log, kImage, o);
  EXPECT_TRUE(a.ok()) << (a.ok() ? "" : a.error());
  return a.value();
}

// Largest live-vs-offline differences (before finish(), as the GUI shows the points) over the
// comparisons of the test that runs them (reset at its start).
struct Differences {
  double depth_mm = 0, d_max_mm = 0, hc_k_rel = 0, baseline_n = 0, sigma_n = 0;
  double onset_s = 0, fitted_contact_s = 0, peak_s = 0, release_s = 0;
  int points = 0, beyond_one_sample = 0, extrapolation_flips = 0;
  double latency_s = 0;  // release to the sample that finalised the press (1-sample appends)
};
Differences g_live;           // before finish(), as the GUI shows the points
Differences g_long_finished;  // after finish() on streams longer than the statistics window

// One line of figures per test (CTest runs every test in a process of its own).
void print_live(const char* test, const Differences& d) {
  std::printf("[ online ] %s, live vs offline, %d points: depth at target %.4f mm, d_max %.4f mm, HC K %.2e relative; "
              "onset %.4f s, fitted contact %.4f s, peak %.4f s, release %.4f s; %d points beyond one sample, "
              "%d depth_extrapolated flips; baseline %.5f N, sigma %.5f N; finalised at most %.3f s after the release\n",
              test, d.points, d.depth_mm, d.d_max_mm, d.hc_k_rel, d.onset_s, d.fitted_contact_s, d.peak_s, d.release_s,
              d.beyond_one_sample, d.extrapolation_flips, d.baseline_n, d.sigma_n, d.latency_s);
}

double abs_diff(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return 0.0;
  return std::abs(a - b);
}

// The live analysis against the offline one: same presses, flags, classes, clusters, status;
// peak time within a sample, depths within 0.05 mm; onset and release within 0.03 s and the
// fitted contact time within pre_contact_s + 0.05 s (the header says why they can move; the
// largest seen are printed by ReportsTheLargestDifferences).
void expect_live_agreement(const PalpationAnalysis& off, const PalpationAnalysis& on, double dt_s,
                           const std::string& what, Differences& g = g_live) {
  SCOPED_TRACE(what);
  ASSERT_EQ(on.points.size(), off.points.size());
  ASSERT_EQ(on.segmentation.presses.size(), off.segmentation.presses.size());
  EXPECT_EQ(on.status, off.status) << on.message << " | " << off.message;
  EXPECT_EQ(on.grouping.status, off.grouping.status);
  EXPECT_EQ(on.regions.regions.size(), off.regions.regions.size());
  EXPECT_EQ(on.rectangle.has_value(), off.rectangle.has_value());
  g.baseline_n = std::max(g.baseline_n, std::abs(on.segmentation.baseline_n - off.segmentation.baseline_n));
  g.sigma_n = std::max(g.sigma_n, std::abs(on.segmentation.noise_sigma_n - off.segmentation.noise_sigma_n));
  const double sample = dt_s * 1.001;
  for (std::size_t i = 0; i < off.points.size(); ++i) {
    SCOPED_TRACE("point " + std::to_string(i + 1));
    const PointAnalysis &a = on.points[i], &b = off.points[i];
    const PressEvent &sa = on.segmentation.presses[i], &sb = off.segmentation.presses[i];
    EXPECT_EQ(a.press.index, b.press.index);
    EXPECT_EQ(press_flags_to_string(a.press.flags), press_flags_to_string(b.press.flags));
    if (a.depth_extrapolated != b.depth_extrapolated) {  // only where the peak is at the target
      EXPECT_NEAR(b.press.peak_force_n, off.target_force_n, 0.01);
      ++g.extrapolation_flips;
    }
    EXPECT_EQ(a.cls, b.cls);
    EXPECT_EQ(a.cluster, b.cluster);
    EXPECT_EQ(a.used(), b.used());
    const double onset = abs_diff(sa.t_contact_s, sb.t_contact_s), fitted = abs_diff(a.press.t_contact_s, b.press.t_contact_s);
    const double peak = abs_diff(a.press.t_peak_s, b.press.t_peak_s), release = abs_diff(a.press.t_release_s, b.press.t_release_s);
    EXPECT_LE(peak, sample);
    EXPECT_LE(onset, 0.03);
    EXPECT_LE(release, 0.03);
    EXPECT_LE(fitted, 0.2);
    if (onset > sample || release > sample || fitted > sample) ++g.beyond_one_sample;
    g.onset_s = std::max(g.onset_s, onset);
    g.fitted_contact_s = std::max(g.fitted_contact_s, fitted);
    g.peak_s = std::max(g.peak_s, peak);
    g.release_s = std::max(g.release_s, release);
    const double dd = abs_diff(a.depth_at_target_mm, b.depth_at_target_mm), dm = abs_diff(a.d_max_mm, b.d_max_mm);
    EXPECT_LE(dd, 0.05) << a.depth_at_target_mm << " vs " << b.depth_at_target_mm;
    EXPECT_LE(dm, 0.05) << a.d_max_mm << " vs " << b.d_max_mm;
    g.depth_mm = std::max(g.depth_mm, dd);
    g.d_max_mm = std::max(g.d_max_mm, dm);
    if (a.hc.ok() && b.hc.ok()) g.hc_k_rel = std::max(g.hc_k_rel, std::abs(a.hc.k / b.hc.k - 1));
    ++g.points;
  }
}

bool same_number(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

// After finish() on a stream no longer than the statistics window: identical, bit for bit.
void expect_identical(const PalpationAnalysis& off, const PalpationAnalysis& on, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(on.points.size(), off.points.size());
  EXPECT_EQ(on.status, off.status);
  EXPECT_EQ(on.message, off.message);
  EXPECT_EQ(on.warnings, off.warnings);
  EXPECT_EQ(on.segmentation.baseline_n, off.segmentation.baseline_n);
  EXPECT_EQ(on.segmentation.noise_sigma_n, off.segmentation.noise_sigma_n);
  EXPECT_EQ(on.segmentation.contact_threshold_n, off.segmentation.contact_threshold_n);
  EXPECT_TRUE(same_number(on.grouping.p_value, off.grouping.p_value));
  EXPECT_TRUE(same_number(on.grouping.ratio, off.grouping.ratio));
  ASSERT_EQ(on.regions.regions.size(), off.regions.regions.size());
  for (std::size_t r = 0; r < on.regions.regions.size(); ++r) {
    EXPECT_EQ(on.regions.regions[r].polygon, off.regions.regions[r].polygon);
    EXPECT_EQ(on.regions.regions[r].supporting_points, off.regions.regions[r].supporting_points);
  }
  EXPECT_EQ(on.rectangle.has_value(), off.rectangle.has_value());
  if (on.rectangle && off.rectangle) {
    EXPECT_EQ(*on.rectangle, *off.rectangle);
  }
  for (std::size_t i = 0; i < off.points.size(); ++i) {
    SCOPED_TRACE("point " + std::to_string(i + 1));
    const PointAnalysis &a = on.points[i], &b = off.points[i];
    EXPECT_EQ(a.press.index, b.press.index);
    EXPECT_EQ(a.press.flags, b.press.flags);
    EXPECT_EQ(a.press.time_s, b.press.time_s);
    EXPECT_EQ(a.press.force_n, b.press.force_n);
    EXPECT_EQ(a.press.t_contact_s, b.press.t_contact_s);
    EXPECT_EQ(a.press.t_release_s, b.press.t_release_s);
    EXPECT_EQ(a.press.contact_px, b.press.contact_px);
    EXPECT_TRUE(same_number(a.depth_at_target_mm, b.depth_at_target_mm));
    EXPECT_TRUE(same_number(a.d_max_mm, b.d_max_mm));
    EXPECT_TRUE(same_number(a.hc.k, b.hc.k));
    EXPECT_TRUE(same_number(a.feature, b.feature));
    EXPECT_EQ(a.cls, b.cls);
    EXPECT_EQ(a.cluster, b.cluster);
  }
}

// Each press is final by the append that carries the sample settle_s after its release (plus
// `slack_s`, e.g. a position gap the rows waited on), i.e. within 0.5 s of the release. The
// release is the live press's own (it can differ from the offline one by a few samples).
void expect_latency(const std::vector<Finalisation>& fin, const PalpationAnalysis& live, double settle_s, double dt_s,
                    double slack_s = 0.0) {
  ASSERT_EQ(fin.size(), live.points.size());
  for (std::size_t i = 0; i < fin.size(); ++i) {
    const double t_release = live.segmentation.presses[i].t_release_s;
    EXPECT_LE(fin[i].chunk_first_s, t_release + settle_s + dt_s + slack_s + 1e-9) << "press " << i + 1;
    EXPECT_LE(fin[i].chunk_first_s - t_release, 0.5) << "press " << i + 1;
    EXPECT_GE(fin[i].chunk_last_s, t_release) << "press " << i + 1;  // not before it was released
    if (fin[i].chunk_first_s == fin[i].chunk_last_s)
      g_live.latency_s = std::max(g_live.latency_s, fin[i].chunk_last_s - t_release);
  }
}

std::vector<Chunker> chunkers(unsigned seed) {
  auto rng = std::make_shared<std::mt19937>(seed);
  return {[] { return std::size_t{1}; }, [] { return std::size_t{33}; },
          [rng] { return std::uniform_int_distribution<std::size_t>(1, 400)(*rng); }};
}
const char* kChunkNames[] = {"1 sample", "33 samples", "random 1-400"};

// Position gaps, invalid forces and a duplicated timestamp, as a tracker and an interrogator
// produce them: short gaps (bridged), one longer than max_position_gap_s (dropped), one gap in
// the image track only.
PalpationLog damage(const PalpationLog& in, const std::vector<syn::PressTruth>& presses, unsigned seed) {
  PalpationLog l = in;
  std::mt19937 rng(seed);
  const double nan = std::nan("");
  auto blank_tool = [&](double t0, double len_s) {
    for (std::size_t i = 0; i < l.size(); ++i)
      if (l.time_s[i] >= t0 && l.time_s[i] < t0 + len_s) l.tool_mm[i] = cv::Point3d(nan, nan, nan);
  };
  auto blank_image = [&](double t0, double len_s) {
    for (std::size_t i = 0; i < l.size(); ++i)
      if (l.time_s[i] >= t0 && l.time_s[i] < t0 + len_s) l.image_px[i] = cv::Point2d(nan, nan);
  };
  blank_tool(presses[1].t_contact_s + 0.3, 0.12);   // inside a loading: bridged
  blank_tool(presses[2].t_contact_s - 0.5, 0.2);    // before a press: bridged
  blank_tool(presses[3].t_contact_s + 1.6, 0.1);    // around the release: bridged, the rows wait
  blank_image(presses[4].t_contact_s + 0.6, 0.2);   // image track only: bridged
  blank_tool(presses[5].t_contact_s - 0.9, 0.5);    // longer than 0.25 s: dropped
  std::uniform_real_distribution<double> u(0, 1);
  for (std::size_t i = 0; i < l.size(); ++i)
    if (u(rng) < 0.005) l.force_n[i] = nan;          // invalid interrogator samples
  PalpationLog out;
  for (std::size_t i = 0; i < l.size(); ++i) {
    auto push = [&](std::size_t k) {
      out.time_s.push_back(l.time_s[k]);
      out.force_n.push_back(l.force_n[k]);
      out.tool_mm.push_back(l.tool_mm[k]);
      out.image_px.push_back(l.image_px[k]);
    };
    push(i);
    if (i == l.size() / 3) {  // a repeated timestamp: the first is kept
      push(i);
      out.force_n.back() += 1.0;
    }
  }
  return out;
}

struct Case {
  syn::Options o;
  std::string name;
};

std::vector<Case> sessions() {
  std::vector<Case> c;
  syn::Options a;
  a.shape = syn::Shape::Oval, a.seed = 1, a.cols = 5, a.rows = 4;
  c.push_back({a, "oval seed 1 5x4 500 Hz"});
  syn::Options b;
  b.shape = syn::Shape::Multi, b.seed = 2, b.cols = 6, b.rows = 4;
  c.push_back({b, "multi seed 2 6x4 500 Hz"});
  syn::Options n;
  n.shape = syn::Shape::None, n.seed = 3, n.cols = 5, n.rows = 3;
  c.push_back({n, "none seed 3 5x3 500 Hz"});
  syn::Options r;
  r.shape = syn::Shape::Arbitrary, r.seed = 4, r.cols = 4, r.rows = 4, r.rate_hz = 1000, r.baseline_n = 1.2;
  c.push_back({r, "arbitrary seed 4 4x4 1 kHz, 1.2 N offset"});
  syn::Options w;  // a weak press, too hard / too soft, a short (extrapolated) one and a double press
  w.shape = syn::Shape::Oval, w.seed = 5, w.cols = 5, w.rows = 3;
  w.peak_override_n = {2.5, std::nan(""), 11.0, 5.5, std::nan(""), 7.0};
  w.double_press_index = 4;
  c.push_back({w, "weak + double press seed 5"});
  return c;
}

}  // namespace

TEST(OnlinePalpation, AgreesWithTheOfflineAnalysisWhateverTheChunking) {
  // Measured (printed; 5 sessions x 3 chunkings = 270 point comparisons): live depth at target
  // within 0.0061 mm, d_max 0.0082 mm, HC K 0.6 %, peak times equal, onset within 0.016 s,
  // release 0.004 s, fitted contact 0.161 s (a zero crossing at the edge of the pre-contact
  // window), 18 comparisons (6 presses) beyond one sample; each point out at most 0.202 s after
  // its release. Finished: identical for the four sessions within the 60 s window; the 65 s
  // multi session within 0.0059 mm / 0.0080 mm and 0.0037 s (its first presses keep the
  // statistics they were finalised with).
  const OnlinePalpationOptions opt;
  g_live = {};
  g_long_finished = {};
  for (const auto& c : sessions()) {
    const auto s = syn::generate(c.o);
    const auto off = offline(s.log);
    ASSERT_GE(off.points.size(), 12u) << c.name;
    const auto ch = chunkers(c.o.seed);
    for (std::size_t k = 0; k < ch.size(); ++k) {
      OnlinePalpation online(kImage, opt);
      const auto fin = feed(online, s.log, ch[k]);
      const std::string what = c.name + ", " + kChunkNames[k];
      expect_live_agreement(off, online.analysis(), 1.0 / c.o.rate_hz, what + ", live");
      {
        SCOPED_TRACE(what + ", latency");
        expect_latency(fin, online.analysis(), opt.settle_s, 1.0 / c.o.rate_hz);
      }
      // Every press was final before the end (the log ends 0.7 s after the last release);
      // finish() derives again those whose segmentation started within the window.
      const int derived = online.finish();
      if (s.log.time_s.back() - s.log.time_s.front() <= opt.statistics_window_s) {
        EXPECT_EQ(derived, static_cast<int>(off.points.size())) << what;
        expect_identical(off, online.analysis(), what + ", finished");
      } else {  // the first presses keep statistics that never saw the end of the log
        EXPECT_GT(derived, 0) << what;
        EXPECT_LT(derived, static_cast<int>(off.points.size())) << what;
        expect_live_agreement(off, online.analysis(), 1.0 / c.o.rate_hz, what + ", finished", g_long_finished);
      }
      EXPECT_EQ(online.finish(), 0) << what;  // nothing left to finalise or derive
    }
  }
  print_live("sessions", g_live);
  const Differences& l = g_long_finished;
  std::printf("[ online ] sessions longer than the window, finished, %d points: depth at target %.4f mm, d_max %.4f mm; "
              "onset %.4f s, fitted contact %.4f s, release %.4f s; %d points beyond one sample\n",
              l.points, l.depth_mm, l.d_max_mm, l.onset_s, l.fitted_contact_s, l.release_s, l.beyond_one_sample);
  EXPECT_GT(l.points, 0);
}

TEST(OnlinePalpation, WeakAndDoublePressesAreFlaggedAsOffline) {
  const auto c = sessions()[4];
  const auto s = syn::generate(c.o);
  OnlinePalpation online(kImage);
  feed(online, s.log, [] { return std::size_t{33}; });
  online.finish();
  const auto& p = online.analysis().points;
  ASSERT_EQ(p.size(), 15u);
  EXPECT_TRUE(p[0].press.flags & kPressWeak);
  EXPECT_FALSE(p[0].used());
  EXPECT_TRUE(p[2].press.flags & kPressTooHard);
  EXPECT_TRUE(p[3].press.flags & kPressTooSoft);
  EXPECT_TRUE(p[4].press.flags & kPressDouble);
  EXPECT_TRUE(p[5].depth_extrapolated);
  EXPECT_EQ(online.analysis().warnings, offline(s.log).warnings);
  EXPECT_NE(online.analysis().warnings.front().find("press 1 at t="), std::string::npos);
}

TEST(OnlinePalpation, LeavesOutReTouchesAsOffline) {
  const auto c = sessions()[0];
  const auto s = syn::generate(c.o);
  const auto clean = offline(s.log);
  ASSERT_GE(clean.points.size(), 3u);
  PalpationLog log = s.log;
  for (std::size_t k = 0; k + 1 < clean.points.size(); k += 2)
    log = syn::with_force_bump(log, clean.points[k].press.t_release_s + 0.25, 0.5, 0.12);
  const auto off = offline(log);
  ASSERT_EQ(off.points.size(), clean.points.size());
  for (const auto& ch : chunkers(3)) {
    OnlinePalpation online(kImage);
    feed(online, log, ch);
    EXPECT_GE(online.analysis().points.size() + 1, clean.points.size()) << "before finish()";  // the last may wait
    for (const auto& p : online.analysis().points) EXPECT_TRUE(p.used()) << "before finish(): press " << p.press.index;
    online.finish();
    ASSERT_EQ(online.analysis().points.size(), clean.points.size());
    for (std::size_t i = 0; i < clean.points.size(); ++i) {
      EXPECT_EQ(online.analysis().points[i].press.index, static_cast<int>(i) + 1);
      EXPECT_TRUE(online.analysis().points[i].used());
      EXPECT_NEAR(online.analysis().points[i].press.t_contact_s, off.points[i].press.t_contact_s, 1e-9);
    }
    EXPECT_EQ(online.analysis().warnings, off.warnings);
  }
}

TEST(OnlinePalpation, BridgesShortPositionGapsAndDropsLongOnesAsPrepareLog) {
  // Measured (printed; 2 sessions x 3 chunkings = 120 comparisons): live depth at target within
  // 0.0092 mm, d_max 0.0126 mm, release 0.010 s, fitted contact 0.0066 s, 9 comparisons beyond
  // one sample, 3 depth_extrapolated flips (one press peaking at 8.00 N); finished: identical,
  // with exactly prepare_log's rows.
  const OnlinePalpationOptions opt;
  g_live = {};
  for (unsigned seed : {1u, 6u}) {
    syn::Options o;
    o.seed = seed, o.cols = 5, o.rows = 4;
    const auto s = syn::generate(o);
    const auto log = damage(s.log, s.presses, seed);
    auto prepared = prepare_log(log);
    ASSERT_TRUE(prepared.ok());
    ASSERT_GE(prepared->warnings.size(), 4u);  // duplicate, force, interpolated, dropped
    const auto off = offline(log);
    const auto ch = chunkers(seed);
    for (std::size_t k = 0; k < ch.size(); ++k) {
      OnlinePalpation online(kImage, opt);
      const auto fin = feed(online, log, ch[k]);
      const std::string what = "gaps seed " + std::to_string(seed) + ", " + kChunkNames[k];
      expect_live_agreement(off, online.analysis(), 1.0 / o.rate_hz, what + ", live");
      // rows behind a position gap wait until it is bridged (at most max_position_gap_s)
      {
        SCOPED_TRACE(what + ", latency");
        expect_latency(fin, online.analysis(), opt.settle_s, 1.0 / o.rate_hz, opt.preparation.max_position_gap_s);
      }
      online.finish();
      EXPECT_EQ(online.retained_samples(), prepared->log.size());  // the same rows as prepare_log keeps
      expect_identical(off, online.analysis(), what + ", finished");
    }
  }
  print_live("position gaps", g_live);
}

TEST(OnlinePalpation, FinishFinalisesAPressCutByTheEndAsTruncated) {
  syn::Options o;
  o.cols = 3, o.rows = 1;
  const auto s = syn::generate(o);
  const double cut_s = s.presses[2].t_contact_s + 0.5;
  std::size_t n = 0;
  while (n < s.log.size() && s.log.time_s[n] < cut_s) ++n;
  const auto log = slice(s.log, 0, n);
  const auto off = offline(log);
  ASSERT_EQ(off.points.size(), 3u);
  OnlinePalpation online(kImage);
  EXPECT_EQ(feed(online, log, [] { return std::size_t{33}; }).size(), 2u);
  EXPECT_TRUE(online.in_contact());  // the tool is on the tissue at the end of the log
  EXPECT_EQ(online.finish(), 3);  // the cut press finalised, the two before it derived again
  EXPECT_TRUE(online.analysis().points[2].press.flags & kPressTruncated);
  expect_identical(off, online.analysis(), "cut log");
  EXPECT_EQ(online.finish(), 0);  // nothing left
}

TEST(OnlinePalpation, ResetForgetsPointsAndHistory) {
  syn::Options o;
  o.seed = 7, o.cols = 4, o.rows = 3;
  const auto s = syn::generate(o);
  OnlinePalpation online(kImage);
  feed(online, slice(s.log, 0, s.log.size() / 2), [] { return std::size_t{50}; });
  ASSERT_GT(online.analysis().points.size(), 2u);
  online.reset();
  EXPECT_EQ(online.retained_samples(), 0u);
  EXPECT_TRUE(online.analysis().points.empty());
  EXPECT_EQ(online.analysis().status, AnalysisStatus::NoPresses);
  EXPECT_TRUE(std::isnan(online.latest_time_s()));
  EXPECT_EQ(online.analysis().regions.palpated_mask.size(), kImage);
  // the same time base again: accepted after the reset, and the same result as offline
  feed(online, s.log, [] { return std::size_t{50}; });
  online.finish();
  expect_identical(offline(s.log), online.analysis(), "after reset");
}

TEST(OnlinePalpation, DropsRowsThatGoBackInTimeAndSaysWhenColumnsDiffer) {
  OnlinePalpation online(kImage);
  PalpationLog l;
  for (double t : {0.0, 0.001, 0.002, 0.0015, 0.002, 0.003}) {
    l.time_s.push_back(t);
    l.force_n.push_back(0.3);
    l.tool_mm.emplace_back(0, 0, 50);
    l.image_px.emplace_back(320, 240);
  }
  EXPECT_EQ(online.append(l), 0);
  EXPECT_EQ(online.retained_samples(), 4u);  // 0.0015 goes back, the second 0.002 repeats
  EXPECT_DOUBLE_EQ(online.latest_time_s(), 0.003);
  EXPECT_TRUE(online.analysis().warnings.empty());
  l.time_s = {0.004, 0.005};  // the other columns are longer
  online.append(l);
  EXPECT_EQ(online.retained_samples(), 6u);
  ASSERT_EQ(online.analysis().warnings.size(), 1u);
  EXPECT_NE(online.analysis().warnings[0].find("unequal length, 4 rows"), std::string::npos);
}

TEST(OnlinePalpation, AnEmptyImageGivesPointsButNoRegions) {
  syn::Options o;
  o.cols = 3, o.rows = 2;
  const auto s = syn::generate(o);
  OnlinePalpation online(cv::Size(0, 0));
  feed(online, s.log, [] { return std::size_t{100}; });
  online.finish();
  EXPECT_EQ(online.analysis().points.size(), 6u);
  EXPECT_TRUE(online.analysis().regions.regions.empty());
}

TEST(OnlinePalpation, CreateChecksItsArguments) {
  EXPECT_FALSE(OnlinePalpation::create(cv::Size(0, 480)).ok());
  OnlinePalpationOptions o;
  o.statistics_window_s = 0.5;
  EXPECT_FALSE(OnlinePalpation::create(kImage, o).ok());
  o = {};
  o.settle_s = -1;
  EXPECT_FALSE(OnlinePalpation::create(kImage, o).ok());
  auto ok = OnlinePalpation::create(kImage);
  ASSERT_TRUE(ok.ok()) << ok.error();
  EXPECT_EQ(ok->analysis().status, AnalysisStatus::NoPresses);
  // no presses at all: the offline warning
  PalpationLog flat;
  for (int i = 0; i < 3000; ++i) {
    flat.time_s.push_back(i * 0.001);
    flat.force_n.push_back(0.3 + 0.01 * std::sin(i));
    flat.tool_mm.emplace_back(0, 0, 50);
    flat.image_px.emplace_back(320, 240);
  }
  EXPECT_EQ(ok->append(flat), 0);
  EXPECT_EQ(ok->finish(), 0);
  ASSERT_EQ(ok->analysis().warnings.size(), 1u);
  EXPECT_EQ(ok->analysis().warnings, offline(flat).warnings);
}

namespace {

// A long force stream with periodic presses at 1 kHz (row i), on a grid of image points, with a
// flat indentation law; `hold` adds a contact held from hold_from_s for hold_s.
struct PeriodicStream {
  double period_s = 5.0, rate_hz = 1000.0, hold_from_s = -1, hold_s = 0;
  std::mt19937 rng{11};
  std::normal_distribution<double> noise{0.0, 0.05};

  double force_at(double t) {
    if (hold_from_s >= 0 && t >= hold_from_s && t < hold_from_s + hold_s) {
      const double u = std::min({1.0, (t - hold_from_s) / 0.5, (hold_from_s + hold_s - t) / 0.5});
      return 8.0 * u;
    }
    const double ph = std::fmod(t, period_s);
    if (ph >= 1.5 && ph < 2.5) return 8.0 * std::pow(0.5 * (1 - std::cos(CV_PI * (ph - 1.5))), 1.5);
    if (ph >= 2.5 && ph < 3.1) return 8.0 * std::pow(0.5 * (1 + std::cos(CV_PI * (ph - 2.5) / 0.6)), 1.5);
    return 0.0;
  }
  PalpationLog rows(std::size_t from, std::size_t to) {
    PalpationLog l;
    for (std::size_t i = from; i < to; ++i) {
      const double t = static_cast<double>(i) / rate_hz;
      const double f = force_at(t);
      const int press = static_cast<int>(t / period_s);
      const cv::Point2d px(100.0 + 60.0 * (press % 8), 100.0 + 50.0 * ((press / 8) % 6));
      l.time_s.push_back(t);
      l.force_n.push_back(0.2 + f + noise(rng));
      l.tool_mm.emplace_back(px.x * 0.1, px.y * 0.1, 100.0 + 2.0 * std::pow(f / 8.0, 1.0 / 1.5) * 5.0);
      l.image_px.push_back(px);
    }
    return l;
  }
};

}  // namespace

TEST(OnlinePalpation, MemoryStaysFlatOverTenMinutesAt1kHz) {
  OnlinePalpationOptions opt;
  // A press every 10 s, regrouped each time with a shorter contrast Monte Carlo: the test stays
  // short under Debug + ASan (regrouping n points costs ~n * 0.1 ms here).
  opt.analysis.contrast.null_samples = 50;
  OnlinePalpation online(kImage, opt);
  PeriodicStream stream;
  stream.period_s = 10.0;
  const std::size_t total = 600 * 1000;
  const std::size_t bound = static_cast<std::size_t>(opt.statistics_window_s * stream.rate_hz) + 2 +
                            static_cast<std::size_t>(opt.preparation.max_position_gap_s * stream.rate_hz);
  std::size_t most = 0;
  const auto t0 = std::chrono::steady_clock::now();
  double finalising_ms = 0, other_ms = 0;
  for (std::size_t i = 0; i < total; i += 33) {
    const auto rows = stream.rows(i, std::min(total, i + 33));
    const double c0 = thread_cpu_ms();
    const int k = online.append(rows);
    (k > 0 ? finalising_ms : other_ms) += thread_cpu_ms() - c0;
    most = std::max(most, online.retained_samples());
  }
  std::printf("[ online ] CPU: finalising appends %.0f ms, others %.0f ms\n", finalising_ms, other_ms);

  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  online.finish();
  EXPECT_LE(most, bound);
  EXPECT_GE(most, bound - 1000);  // the window is used, not more
  const auto& pts = online.analysis().points;
  ASSERT_EQ(pts.size(), 60u);
  for (const auto& p : pts) EXPECT_FALSE(press_rejected(p.press.flags)) << p.press.index;
  std::printf("[ online ] 600 s at 1 kHz in 33-row appends: %.2f s wall, at most %zu rows held (bound %zu)\n", wall_s,
              most, bound);
}

TEST(OnlinePalpation, AHoldLongerThanTheWindowIsCappedAndFlaggedTruncated) {
  OnlinePalpationOptions opt;
  opt.statistics_window_s = 20.0;
  OnlinePalpation online(kImage, opt);
  PeriodicStream stream;
  stream.hold_from_s = 20.0;  // presses 1-4, a 30 s hold instead of presses 5-10, presses 11-16
  stream.hold_s = 30.0;
  const std::size_t total = 80 * 1000;
  std::size_t most = 0;
  for (std::size_t i = 0; i < total; i += 33) {
    online.append(stream.rows(i, std::min(total, i + 33)));
    most = std::max(most, online.retained_samples());
  }
  online.finish();
  EXPECT_LE(most, static_cast<std::size_t>(20.0 * stream.rate_hz) + 2 + 250);
  int ok = 0, truncated = 0;
  for (const auto& p : online.analysis().points) {
    if (p.press.flags & kPressTruncated) {
      ++truncated;
      // what the window still held of it: from 20 s after the last press before it to its end
      EXPECT_GE(p.press.time_s.front(), 50.0 - 20.0 - 2.0);
      EXPECT_NEAR(p.press.t_release_s, 50.0, 0.1);
      EXPECT_FALSE(p.used());
    } else if (!press_rejected(p.press.flags)) {
      ++ok;
    }
  }
  EXPECT_EQ(ok, 4 + 6);  // every press before and after the hold
  EXPECT_EQ(truncated, 1);
}


TEST(OnlinePalpation, PrintsTheCostOfAFinalisation) {
  // One rough figure, not a benchmark: thread CPU time of the appends that finalise a press
  // (33-row ticks, 1 kHz, 20 presses) against those that do not, and the two big parts.
  syn::Options o;
  o.seed = 9, o.cols = 5, o.rows = 4, o.rate_hz = 1000;
  const auto s = syn::generate(o);
  OnlinePalpation online(kImage);
  std::vector<double> with, without;
  for (std::size_t i = 0; i < s.log.size(); i += 33) {
    const auto rows = slice(s.log, i, i + 33);
    const double t0 = thread_cpu_ms();
    const int k = online.append(rows);
    (k > 0 ? with : without).push_back(thread_cpu_ms() - t0);
  }
  ASSERT_EQ(with.size(), 20u);
  std::vector<double> force(s.log.force_n.begin(), s.log.force_n.end());
  double t0 = thread_cpu_ms();
  const auto stats = force_statistics(force);
  const double stats_ms = thread_cpu_ms() - t0;
  PalpationAnalysis a = online.analysis();
  t0 = thread_cpu_ms();
  group_and_map_points(a, kImage, AnalysisOptions{});
  const double map_ms = thread_cpu_ms() - t0;
  std::sort(with.begin(), with.end());
  std::sort(without.begin(), without.end());
  std::printf("[ online ] finalising append: median %.2f ms, max %.2f ms CPU (of which statistics over %zu samples "
              "%.2f ms, grouping + regions of 20 points %.2f ms); other appends median %.3f ms\n",
              with[with.size() / 2], with.back(), force.size(), stats_ms, map_ms, without[without.size() / 2]);
  EXPECT_GT(stats.noise_sigma_n, 0.0);
}
