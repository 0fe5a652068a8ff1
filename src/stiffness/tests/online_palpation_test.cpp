// The online analysis against the offline one on the same logs: same presses, flags, classes,
// clusters and status; times within a sample; depths within 0.05 mm (measured differences in
// the comment of ReportsTheLargestDifferences and in docs/stiffness.md). Plus latency, bounded
// memory over a long stream, a hold longer than the window, finish() and reset().

#include "synthetic_palpation.h"

#include <stiffness/analysis.h>
#include <stiffness/online_palpation.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

using namespace palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;

namespace {

const cv::Size kImage(640, 480);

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

// Largest live-vs-offline differences over all comparisons of this test binary.
struct Differences {
  double depth_mm = 0, d_max_mm = 0, time_samples = 0, hc_k_rel = 0, baseline_n = 0, sigma_n = 0;
  int compared_points = 0;
};
Differences g_max;

double abs_diff(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return 0.0;
  return std::abs(a - b);
}

void expect_agreement(const PalpationAnalysis& off, const PalpationAnalysis& on, double dt_s, const std::string& what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(on.points.size(), off.points.size());
  EXPECT_EQ(on.status, off.status) << on.message << " | " << off.message;
  EXPECT_EQ(on.grouping.status, off.grouping.status);
  EXPECT_EQ(on.regions.regions.size(), off.regions.regions.size());
  EXPECT_EQ(on.rectangle.has_value(), off.rectangle.has_value());
  EXPECT_EQ(on.warnings.size(), off.warnings.size());
  ASSERT_EQ(on.segmentation.presses.size(), off.segmentation.presses.size());
  g_max.baseline_n = std::max(g_max.baseline_n, std::abs(on.segmentation.baseline_n - off.segmentation.baseline_n));
  g_max.sigma_n = std::max(g_max.sigma_n, std::abs(on.segmentation.noise_sigma_n - off.segmentation.noise_sigma_n));
  const double tol_t = dt_s * 1.001;
  for (std::size_t i = 0; i < off.points.size(); ++i) {
    SCOPED_TRACE("point " + std::to_string(i + 1));
    const PointAnalysis &a = on.points[i], &b = off.points[i];
    const PressEvent &sa = on.segmentation.presses[i], &sb = off.segmentation.presses[i];
    EXPECT_EQ(a.press.index, b.press.index);
    EXPECT_EQ(press_flags_to_string(a.press.flags), press_flags_to_string(b.press.flags));
    EXPECT_EQ(a.depth_extrapolated, b.depth_extrapolated);
    EXPECT_EQ(a.cls, b.cls);
    EXPECT_EQ(a.cluster, b.cluster);
    EXPECT_EQ(a.used(), b.used());
    const double dts[] = {abs_diff(sa.t_contact_s, sb.t_contact_s), abs_diff(a.press.t_contact_s, b.press.t_contact_s),
                          abs_diff(a.press.t_peak_s, b.press.t_peak_s), abs_diff(a.press.t_release_s, b.press.t_release_s)};
    const char* names[] = {"onset", "fitted contact", "peak", "release"};
    for (int q = 0; q < 4; ++q) {
      const double d = dts[q];
      EXPECT_LE(d, tol_t) << names[q] << " online " << sa.t_contact_s << " " << a.press.t_contact_s << " " << a.press.t_peak_s
                          << " " << a.press.t_release_s << " offline " << sb.t_contact_s << " " << b.press.t_contact_s << " "
                          << b.press.t_peak_s << " " << b.press.t_release_s << " tare " << a.press.tare_n << " "
                          << b.press.tare_n << " base " << on.segmentation.baseline_n << " " << off.segmentation.baseline_n
                          << " sigma " << on.segmentation.noise_sigma_n << " " << off.segmentation.noise_sigma_n
                          << " hc " << a.hc.contact_offset_mm << " " << b.hc.contact_offset_mm << " k " << a.hc.k << " " << b.hc.k;
      g_max.time_samples = std::max(g_max.time_samples, d / dt_s);
    }
    const double dd = abs_diff(a.depth_at_target_mm, b.depth_at_target_mm), dm = abs_diff(a.d_max_mm, b.d_max_mm);
    EXPECT_LE(dd, 0.05) << a.depth_at_target_mm << " vs " << b.depth_at_target_mm;
    EXPECT_LE(dm, 0.05) << a.d_max_mm << " vs " << b.d_max_mm;
    g_max.depth_mm = std::max(g_max.depth_mm, dd);
    g_max.d_max_mm = std::max(g_max.d_max_mm, dm);
    if (a.hc.ok() && b.hc.ok()) g_max.hc_k_rel = std::max(g_max.hc_k_rel, std::abs(a.hc.k / b.hc.k - 1));
    ++g_max.compared_points;
  }
}

// Each press is final by the append that carries the sample settle_s after its release (plus
// `slack_s`, e.g. a position gap the rows waited on), i.e. within 0.5 s of the release.
void expect_latency(const std::vector<Finalisation>& fin, const PalpationAnalysis& off, double settle_s, double dt_s,
                    double slack_s = 0.0) {
  ASSERT_EQ(fin.size(), off.points.size());
  for (std::size_t i = 0; i < fin.size(); ++i) {
    const double t_release = off.segmentation.presses[i].t_release_s;
    EXPECT_LE(fin[i].chunk_first_s, t_release + settle_s + dt_s + slack_s + 1e-9) << "press " << i + 1;
    EXPECT_LE(fin[i].chunk_first_s - t_release, 0.5) << "press " << i + 1;
    EXPECT_GE(fin[i].chunk_last_s, t_release) << "press " << i + 1;  // not before it was released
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
  const OnlinePalpationOptions opt;
  for (const auto& c : sessions()) {
    const auto s = syn::generate(c.o);
    const auto off = offline(s.log);
    ASSERT_GE(off.points.size(), 12u) << c.name;
    const auto ch = chunkers(c.o.seed);
    for (std::size_t k = 0; k < ch.size(); ++k) {
      OnlinePalpation online(kImage, opt);
      const auto fin = feed(online, s.log, ch[k]);
      EXPECT_EQ(online.finish(), 0) << c.name;  // the log ends 0.7 s after the last release
      expect_agreement(off, online.analysis(), 1.0 / c.o.rate_hz, c.name + ", " + kChunkNames[k]);
      expect_latency(fin, off, opt.settle_s, 1.0 / c.o.rate_hz);
    }
  }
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

TEST(OnlinePalpation, BridgesShortPositionGapsAndDropsLongOnesAsPrepareLog) {
  const OnlinePalpationOptions opt;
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
      online.finish();
      expect_agreement(off, online.analysis(), 1.0 / o.rate_hz, "gaps seed " + std::to_string(seed) + ", " + kChunkNames[k]);
      // rows behind a position gap wait until it is bridged (at most max_position_gap_s)
      expect_latency(fin, off, opt.settle_s, 1.0 / o.rate_hz, opt.preparation.max_position_gap_s);
    }
  }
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
  EXPECT_EQ(online.finish(), 1);
  EXPECT_TRUE(online.analysis().points[2].press.flags & kPressTruncated);
  expect_agreement(off, online.analysis(), 1.0 / o.rate_hz, "cut log");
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
  expect_agreement(offline(s.log), online.analysis(), 1.0 / o.rate_hz, "after reset");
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
  opt.analysis.contrast.null_samples = 50;  // 120 points regrouped 120 times: keep the test short
  OnlinePalpation online(kImage, opt);
  PeriodicStream stream;
  const std::size_t total = 600 * 1000;
  const std::size_t bound = static_cast<std::size_t>(opt.statistics_window_s * stream.rate_hz) + 2 +
                            static_cast<std::size_t>(opt.preparation.max_position_gap_s * stream.rate_hz);
  std::size_t most = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < total; i += 33) {
    online.append(stream.rows(i, std::min(total, i + 33)));
    most = std::max(most, online.retained_samples());
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  online.finish();
  EXPECT_LE(most, bound);
  EXPECT_GE(most, bound - 1000);  // the window is used, not more
  const auto& pts = online.analysis().points;
  ASSERT_EQ(pts.size(), 120u);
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
    if (p.press.flags & kPressTruncated) ++truncated;
    else if (!press_rejected(p.press.flags)) ++ok;
  }
  EXPECT_EQ(ok, 4 + 6);  // every press before and after the hold
  EXPECT_LE(truncated, 1);
}

TEST(OnlinePalpation, ReportsTheLargestDifferences) {
  // Runs last (declaration order): the differences of all the comparisons above.
  // Measured: see the printed line (and docs/stiffness.md).
  std::printf("[ online ] %d points compared: depth at target %.4f mm, d_max %.4f mm, times %.2f samples, "
              "HC K %.2e relative, baseline %.4f N, sigma %.4f N\n",
              g_max.compared_points, g_max.depth_mm, g_max.d_max_mm, g_max.time_samples, g_max.hc_k_rel,
              g_max.baseline_n, g_max.sigma_n);
  EXPECT_GT(g_max.compared_points, 0);
}
