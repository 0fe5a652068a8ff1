// Cost of the live analysis per new press (issue 9 item 5: "a few ms per press"), as a function
// of the number of points already on the map, and where it goes.
//
//   bench_online_palpation [--presses N] [--rate HZ] [--runs R] [--chunk ROWS]
//
// A synthetic session (src/stiffness/tests/synthetic_palpation.h: oval inclusion, N presses on a
// jittered grid, 1 kHz by default) is fed to OnlinePalpation in chunks of 33 rows (the live
// loop's 30 ms tick at 1 kHz). Every append that finalises a press is timed in thread CPU time
// and filed by the number of points after it; the same pieces are then timed on their own at
// the end of the session (force statistics over the retained history, grouping with its
// contrast test, regions). R runs (seeds 1..R) give medians.

#include "../../src/stiffness/tests/synthetic_palpation.h"

#include <stiffness/analysis.h>
#include <stiffness/grouping.h>
#include <stiffness/online_palpation.h>
#include <stiffness/press_segmentation.h>
#include <stiffness/region.h>

#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace st = palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;

namespace {

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5));
  return v[i];
}

double load_average() {
  double l = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

int usage(const char* what) {
  std::fprintf(stderr, "bench_online_palpation: %s\nusage: bench_online_palpation [--presses N] [--rate HZ] [--runs R] [--chunk ROWS]\n", what);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int presses = 80, runs = 3, chunk = 33;
  double rate_hz = 1000.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&](const char* name) -> const char* {
      if (i + 1 >= argc) return nullptr;
      (void)name;
      return argv[++i];
    };
    const char* v = nullptr;
    if (a == "--presses" && (v = next("--presses"))) presses = std::atoi(v);
    else if (a == "--rate" && (v = next("--rate"))) rate_hz = std::atof(v);
    else if (a == "--runs" && (v = next("--runs"))) runs = std::atoi(v);
    else if (a == "--chunk" && (v = next("--chunk"))) chunk = std::atoi(v);
    else return usage(("unknown or incomplete option " + a).c_str());
  }
  if (presses < 4 || presses > 400) return usage("--presses must be in 4..400");
  if (runs < 1 || chunk < 1 || !(rate_hz >= 100 && rate_hz <= 10000)) return usage("--runs, --chunk >= 1, --rate in 100..10000");

  std::printf("bench_online_palpation: %d presses, %.0f Hz, chunks of %d rows, %d runs; load average %.2f\n", presses,
              rate_hz, chunk, runs, load_average());
  // Cost of a finalising append by the number of points after it, in bands of 10.
  const int bands = (presses + 9) / 10;
  std::vector<std::vector<double>> by_band(static_cast<std::size_t>(bands));
  std::vector<double> all, idle, stats_ms, group_ms, region_ms, analysis_ms;
  // Everything the analysis spent from one finalisation to the next (the retries of a press not
  // yet final and the trigger's statistics refreshes included), and how many appends of those
  // cost over 0.5 ms without finalising.
  std::vector<double> per_press_total;
  std::vector<int> heavy_idle_per_press;
  for (int run = 1; run <= runs; ++run) {
    syn::Options o;
    o.seed = static_cast<unsigned>(run);
    o.rate_hz = rate_hz;
    o.cols = presses >= 10 ? 10 : presses;
    o.rows = (presses + o.cols - 1) / o.cols;
    const syn::Session s = syn::generate(o);
    st::OnlinePalpation online(o.image);
    const std::size_t n = s.log.time_s.size();
    double since_last_ms = 0;
    int heavy_idle = 0;
    for (std::size_t at = 0; at < n; at += static_cast<std::size_t>(chunk)) {
      const std::size_t end = std::min(n, at + static_cast<std::size_t>(chunk));
      st::PalpationLog rows;
      rows.time_s.assign(s.log.time_s.begin() + static_cast<long>(at), s.log.time_s.begin() + static_cast<long>(end));
      rows.force_n.assign(s.log.force_n.begin() + static_cast<long>(at), s.log.force_n.begin() + static_cast<long>(end));
      rows.tool_mm.assign(s.log.tool_mm.begin() + static_cast<long>(at), s.log.tool_mm.begin() + static_cast<long>(end));
      rows.image_px.assign(s.log.image_px.begin() + static_cast<long>(at), s.log.image_px.begin() + static_cast<long>(end));
      const double t0 = thread_cpu_ms();
      const int k = online.append(rows);
      const double ms = thread_cpu_ms() - t0;
      since_last_ms += ms;
      if (k > 0) {
        per_press_total.push_back(since_last_ms / k);
        heavy_idle_per_press.push_back(heavy_idle);
        since_last_ms = 0;
        heavy_idle = 0;
        const std::size_t points = online.analysis().points.size();
        by_band[std::min<std::size_t>(static_cast<std::size_t>(bands - 1), (points - 1) / 10)].push_back(ms);
        all.push_back(ms);
      } else {
        idle.push_back(ms);
        heavy_idle += ms > 0.5 ? 1 : 0;
      }
    }
    // The pieces, once each, on the finished session's points (what a finalisation redoes).
    const st::PalpationAnalysis& a = online.analysis();
    auto prepared = st::prepare_log(s.log);
    if (!prepared) {
      std::fprintf(stderr, "prepare_log: %s\n", prepared.error().c_str());
      return 1;
    }
    const std::size_t window = std::min(prepared->log.size(), static_cast<std::size_t>(60.0 * rate_hz));
    const long from = static_cast<long>(prepared->log.size() - window);
    const std::vector<double> tail(prepared->log.force_n.begin() + from, prepared->log.force_n.end());
    const st::AnalysisOptions opt = st::resolved_options(st::AnalysisOptions{});
    double t0 = thread_cpu_ms();
    const auto stats = st::force_statistics(tail, opt.segmentation);
    stats_ms.push_back(thread_cpu_ms() - t0);
    (void)stats;
    std::vector<double> values;
    std::vector<cv::Point2d> px;
    for (const auto& p : a.points)
      if (p.used()) values.push_back(p.feature), px.push_back(p.press.contact_px);
    t0 = thread_cpu_ms();
    const auto grouping = st::group_points(values, opt.feature, opt.kmeans, opt.contrast);
    group_ms.push_back(thread_cpu_ms() - t0);
    t0 = thread_cpu_ms();
    const auto regions = st::estimate_regions(px, values, grouping, o.image, opt.region);
    region_ms.push_back(thread_cpu_ms() - t0);
    (void)regions;
    t0 = thread_cpu_ms();
    const auto offline = st::analyze_palpation(prepared->log, o.image);
    analysis_ms.push_back(thread_cpu_ms() - t0);
    std::printf("run %d: %zu points (%zu grouped), %s\n", run, a.points.size(), values.size(),
                offline ? "offline analysis ok" : offline.error().c_str());
  }
  std::printf("\nthread CPU ms per append that finalises a press (chunks of %d rows):\n", chunk);
  std::printf("  %-12s %6s %8s %8s %8s\n", "points", "n", "p50", "p90", "max");
  for (int b = 0; b < bands; ++b) {
    const auto& v = by_band[static_cast<std::size_t>(b)];
    if (v.empty()) continue;
    std::printf("  %4d-%-7d %6zu %8.2f %8.2f %8.2f\n", 10 * b + 1, 10 * b + 10, v.size(), percentile(v, 0.5),
                percentile(v, 0.9), percentile(v, 1.0));
  }
  std::printf("  %-12s %6zu %8.2f %8.2f %8.2f\n", "all", all.size(), percentile(all, 0.5), percentile(all, 0.9),
              percentile(all, 1.0));
  std::printf("  other appends: %zu, p50 %.4f ms, max %.3f ms\n", idle.size(), percentile(idle, 0.5), percentile(idle, 1.0));
  std::vector<double> heavy(heavy_idle_per_press.begin(), heavy_idle_per_press.end());
  std::printf("  per press, everything since the previous one: p50 %.2f ms, p90 %.2f ms, max %.2f ms; appends over 0.5 ms "
              "that finalised nothing: median %.0f, max %.0f per press\n",
              percentile(per_press_total, 0.5), percentile(per_press_total, 0.9), percentile(per_press_total, 1.0),
              percentile(heavy, 0.5), percentile(heavy, 1.0));
  std::printf("\npieces at the end of the session (median of %d runs, thread CPU ms):\n", runs);
  std::printf("  force statistics over the last 60 s  %8.2f\n", percentile(stats_ms, 0.5));
  std::printf("  grouping with the contrast test       %8.2f\n", percentile(group_ms, 0.5));
  std::printf("  regions (%dx%d map)                 %8.2f\n", 640, 480, percentile(region_ms, 0.5));
  std::printf("  offline analyze_palpation, whole log  %8.2f\n", percentile(analysis_ms, 0.5));
  std::printf("load average at the end %.2f\n", load_average());
  return 0;
}
