// Reacquisition harness (issue 10): how soon, and how right, the tool-tip tracker comes back
// after the tool was hidden, over many simulated-rig runs.
//
//   bench_reacquire [--runs N] [--scenario occlusion|exit|both] [--seconds S] [--run I] [--trace] [--baseline]
//                   [--hypotheses-per-frame N] [--verify-candidates N] [--hide H]
// --hide H: the tool is hidden H s (default 1.5; the search's bank cycle is at another phase
// when the tool reappears, docs/tracking.md session 15).
// --baseline: the tracker with the reacquisition before issue 10 (last (s, theta) only).
//
// Scenarios (phantom, image noise 2 grey levels, the default +/-30 deg tool rotation):
//   occlusion  a second instrument covers the tracked point for 1.5 s (SimRigOptions::occlusion)
//   exit       the tool leaves through the nearest border, stays out 1.5 s and comes back turned
//              by 25 deg and 1.1x nearer, 5 mm away (SimRigOptions::tool_exit, defaults)
// Run i of N (per scenario) starts the hide at kStarts[i % 8] (eight phases of the 2.7 s press
// cycle) with seed 1 + i / 8; it lasts start + 1.5 s + S (S = --seconds, default 6 s after the
// scripted hide; the run length sets the press grid, so every start is a scene of its own).
// N defaults to 24 (8 starts x 3 seeds). --run I runs only run I (0-based) of
// each scenario; --trace prints every frame (truth, status, reason, errors).
//
// The tracker is started at frame 0 on the truth's left pixel with the colour left image, as
// tests/integration/track_sim_test.cpp does, and then runs on every pair (grey images).
// Per run: frames hidden (truth.visible false); false ok (ok or reacquired while hidden);
// latency = frames from the first visible frame after the hide to the first ok / reacquired
// frame ("never" when the run ends first); the share of visible frames after that which are ok;
// 2-D RMS (px, per point over both views) and depth RMS (mm) of the ok frames after it; wrong
// locks (ok or reacquired, visible, with a 2-D error above 1 px in either view, anywhere in
// the run). Then a summary per scenario and the wall time of track() (steady clock) split by
// the state it was called in (after a lost frame: searching; otherwise tracking). The timings
// are only indicative on a shared machine.
#include <hal/sim/sim_rig.h>
#include <tracking/tool_tip_tracker.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

namespace {

using namespace palpation;
using hal::sim::SimRig;
using hal::sim::SimRigOptions;
using tracking::TrackStatus;

constexpr double kStarts[] = {3.0, 4.45, 5.9, 7.35, 8.8, 10.25, 11.7, 13.15};
double g_hide_s = 1.5;  // --hide
constexpr int kWithinFrames = 30;  // the aim: ok again within 1 s
constexpr double kWrongLockPx = 1.0;

struct RunResult {
  std::string scenario;
  std::uint64_t seed = 0;
  double start_s = 0;
  int frames = 0, hidden = 0, false_ok = 0;
  int visible_before = 0, ok_before = 0;  // frames before the hide
  int latency = -1;                        // frames; -1: never
  int visible_after = 0, ok_after = 0;     // after the reacquisition frame
  double e2d = 0, ez = 0;                  // sums over the ok frames after reacquisition
  int n_acc = 0;
  int wrong_locks = 0, wrong_before = 0;  // all, and those before the hide
  double worst_px = 0;                     // largest 2-D error of a wrong lock
  double first_wrong_s = -1;
  bool failed = false;
  std::string error;
  double rms2d() const { return std::sqrt(e2d / std::max(1, 2 * n_acc)); }  // per point (x, y), both views
  double rmsz() const { return std::sqrt(ez / std::max(1, n_acc)); }
};

struct Timings {
  std::vector<double> searching, tracking;  // ms
};

bool good(TrackStatus s) { return s == TrackStatus::ok || s == TrackStatus::reacquired; }

// --baseline: the reacquisition before issue 10 (the last (s, theta) only, no confirmation).
bool g_baseline = false;
// --hypotheses-per-frame N: ToolTipTrackerOptions::reacquire_hypotheses_per_frame (0: default).
int g_hypotheses_per_frame = 0;
// --verify-candidates N: ToolTipTrackerOptions::reacquire_verify_candidates (0: default).
int g_verify_candidates = 0;

RunResult run(const std::string& scenario, std::uint64_t seed, double start_s, double tail_s, bool trace, Timings& timings) {
  RunResult res;
  res.scenario = scenario;
  res.seed = seed;
  res.start_s = start_s;
  SimRigOptions o;
  o.seed = seed;
  o.seconds = start_s + g_hide_s + tail_s;
  o.image_noise_sigma = 2.0;
  if (scenario == "occlusion") {
    o.occlusion = true;
    o.occlusion_start_s = start_s;
    o.occlusion_duration_s = g_hide_s;
  } else {
    o.tool_exit = true;
    o.tool_exit_start_s = start_s;
    o.tool_exit_duration_s = g_hide_s;
  }
  auto rig_r = SimRig::create(o);
  if (!rig_r) {
    res.failed = true;
    res.error = rig_r.error();
    return res;
  }
  const SimRig& rig = **rig_r;
  auto g = tracking::geometry_from_q(rig.model().Q());
  if (!g) {
    res.failed = true;
    res.error = g.error();
    return res;
  }
  // The truth first: where the hide is.
  const std::int64_t n = rig.frame_count();
  std::vector<hal::sim::ToolTruth> truth(static_cast<std::size_t>(n));
  std::int64_t first_hidden = -1, reappear = -1;
  for (std::int64_t k = 0; k < n; ++k) {
    truth[static_cast<std::size_t>(k)] = rig.tool_truth(static_cast<double>(k) / o.fps);
    const bool vis = truth[static_cast<std::size_t>(k)].visible;
    if (!vis && first_hidden < 0) first_hidden = k;
    if (vis && first_hidden >= 0 && reappear < 0) reappear = k;
  }
  if (first_hidden < 0 || reappear < 0) {
    res.failed = true;
    res.error = "no hide followed by a visible frame in the run";
    return res;
  }

  tracking::ToolTipTrackerOptions topt;
  if (g_baseline) {
    topt.reacquire_hypotheses = false;
    topt.reacquire_confirm_frames = 0;
  }
  if (g_hypotheses_per_frame > 0) topt.reacquire_hypotheses_per_frame = g_hypotheses_per_frame;
  if (g_verify_candidates > 0) topt.reacquire_verify_candidates = g_verify_candidates;
  // Experiments (not a tuned interface): BENCH_LP_SCALE, BENCH_LP_ROT override the limits within
  // which the Fourier-Mellin estimate replaces the hypothesis; BENCH_RIGHT_PEAKS the right
  // view's alignment starts per left peak; BENCH_JAW_END=0 turns the jaw-end check off,
  // BENCH_JAW_END_TOL sets its tolerance (px).
  if (const char* e = std::getenv("BENCH_LP_SCALE")) topt.reacquire_log_polar_max_log_scale_change = std::atof(e);
  if (const char* e = std::getenv("BENCH_LP_ROT")) topt.reacquire_log_polar_max_rotation_change_deg = std::atof(e);
  if (const char* e = std::getenv("BENCH_LP_SECOND")) topt.reacquire_log_polar_second_start = std::atoi(e) != 0;
  if (const char* e = std::getenv("BENCH_LP_PLACES")) topt.reacquire_log_polar_places = std::atoi(e);
  if (const char* e = std::getenv("BENCH_CONFIRM_JUMP")) topt.confirm_max_jump_px = std::atof(e);
  if (const char* e = std::getenv("BENCH_JAW_END")) topt.reacquire_jaw_end_check = std::atoi(e) != 0;
  if (const char* e = std::getenv("BENCH_JAW_END_STEP")) topt.jaw_end_check_min_step_px = std::atof(e);
  if (const char* e = std::getenv("BENCH_JAW_END_TOL")) topt.reacquire_jaw_end_tolerance_px = std::atof(e);
  if (const char* e = std::getenv("BENCH_RIGHT_PEAKS")) topt.reacquire_right_peaks = std::atoi(e);  // right alignment starts
  // The bank's grid: BENCH_SCALE_STEP (ratio), BENCH_SCALE_STEPS (k max), BENCH_ROT_STEP (deg).
  if (const char* e = std::getenv("BENCH_SCALE_STEP")) topt.reacquire_scale_step = std::atof(e);
  if (const char* e = std::getenv("BENCH_SCALE_STEPS")) topt.reacquire_scale_steps = std::atoi(e);
  if (const char* e = std::getenv("BENCH_ROT_STEP")) topt.reacquire_rotation_step_deg = std::atof(e);
  tracking::ToolTipTracker tracker(topt);
  // Diagnostics: this frame to /tmp (whole, and a 5x crop around the truth's left point).
  const char* dump_frame = std::getenv("BENCH_DUMP_FRAME");
  const long long dump_k = dump_frame ? std::atoll(dump_frame) : -1;
  cv::Mat lb, rb, l, r;
  TrackStatus prev = TrackStatus::lost;
  for (std::int64_t k = 0; k < n; ++k) {
    rig.render(k, lb, rb);
    if (k == dump_k) {
      cv::Mat shown = lb.clone();
      const auto& t = truth[static_cast<std::size_t>(k)];
      cv::rectangle(shown, cv::Rect(cvRound(t.left_px.x) - 32, cvRound(t.left_px.y) - 32, 64, 64), cv::Scalar(0, 255, 0));
      cv::imwrite("/tmp/bench_reacquire_frame.png", shown);
      cv::Mat crop;
      cv::getRectSubPix(lb, cv::Size(96, 96), cv::Point2f(t.left_px), crop);
      cv::resize(crop, crop, cv::Size(), 5, 5, cv::INTER_NEAREST);
      cv::circle(crop, cv::Point(240, 240), 4, cv::Scalar(0, 255, 0), 1);
      cv::imwrite("/tmp/bench_reacquire_crop.png", crop);
    }
    cv::cvtColor(lb, l, cv::COLOR_BGR2GRAY);
    cv::cvtColor(rb, r, cv::COLOR_BGR2GRAY);
    const hal::sim::ToolTruth& tt = truth[static_cast<std::size_t>(k)];
    tracking::TrackSample s;
    if (k == 0) {
      auto init = tracker.initialize(l, r, tt.left_px, *g, lb);
      if (!init) {
        res.failed = true;
        res.error = "initialize: " + init.error();
        return res;
      }
      s = *init;
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      s = tracker.track(l, r, 1.0 / o.fps);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      (prev == TrackStatus::lost ? timings.searching : timings.tracking).push_back(ms);
    }
    prev = s.status;
    ++res.frames;
    if (trace) {
      std::printf("  frame %4lld %6.2f s truth %s L (%7.2f, %7.2f) R (%7.2f, %7.2f) | %-10s %-19s L (%7.2f, %7.2f) R (%7.2f, %7.2f) score %.3f\n",
                  static_cast<long long>(k), static_cast<double>(k) / o.fps, tt.visible ? "visible" : "hidden ", tt.left_px.x,
                  tt.left_px.y, tt.right_px.x, tt.right_px.y, tracking::to_string(s.status), tracking::to_string(s.reason),
                  s.left_px.x, s.left_px.y, s.right_px.x, s.right_px.y, s.score);
      const auto& probe = tracker.last_reacquisition();
      if (!probe.tried.empty()) {
        // The truth in the tracker's internal sense (counter-clockwise rotation).
        const double truth_rot = -tt.rotation_deg;
        std::size_t best = 0, nearest = 0;
        double nearest_d = HUGE_VAL;
        for (std::size_t i = 0; i < probe.tried.size(); ++i) {
          const auto& h = probe.tried[i];
          if (h.half_score > probe.tried[best].half_score) best = i;
          const double d = std::hypot((h.pose.rotation_deg - truth_rot) / topt.reacquire_rotation_step_deg,
                                      std::log(h.pose.scale / tt.scale) / std::log(topt.reacquire_scale_step));
          if (d < nearest_d) nearest_d = d, nearest = i;
        }
        auto describe = [&](std::size_t i) {
          const auto& h = probe.tried[i];
          char b[160];
          std::snprintf(b, sizeof b, "s %.3f r %+6.1f score %.3f err %6.1f px", h.pose.scale, h.pose.rotation_deg,
                        h.half_score, cv::norm(h.left_px - tt.left_px));
          return std::string(b);
        };
        std::printf("        search: truth s %.3f r %+6.1f | %zu tried | best: %s | nearest pose (%.2f steps): %s\n", tt.scale,
                    truth_rot, probe.tried.size(), describe(best).c_str(), nearest_d, describe(nearest).c_str());
        for (const auto& v : probe.verified)
          if (v.first < probe.tried.size())
            std::printf("        verified: %s -> %s\n", describe(v.first).c_str(), tracking::to_string(v.second));
        for (const auto& ps : probe.poses)
          std::printf("          poses: hypothesis s %.3f r %+6.1f | Fourier-Mellin s %.3f r %+6.1f (response %.3f) | kept s %.3f r %+6.1f | climbed r %+6.1f\n",
                      ps.hypothesis.scale, ps.hypothesis.rotation_deg, ps.log_polar.scale, ps.log_polar.rotation_deg,
                      ps.log_polar.response, ps.kept.scale, ps.kept.rotation_deg, ps.climbed.rotation_deg);
        for (const auto& pk : probe.peaks)
          std::printf("          peak err %5.1f px (right %5.1f px, d %.1f vs %.1f): left NCC %.3f right NCC %.3f aligned %.4f: %s\n",
                      cv::norm(pk.left_px - tt.left_px), cv::norm(pk.right_px - tt.right_px), pk.left_px.x - pk.right_px.x,
                      tt.left_px.x - tt.right_px.x, pk.left_ncc, pk.right_ncc, pk.aligned, pk.stopped);
        for (const auto& pk : probe.peaks)
          if (std::isfinite(pk.end_score[0]) || std::isfinite(pk.end_score[1]))
            std::printf("            end: left %.3f at (%+.1f, %+.1f) right %.3f at (%+.1f, %+.1f) [peak err %.1f]\n", pk.end_score[0],
                        pk.end_offset[0].x, pk.end_offset[0].y, pk.end_score[1], pk.end_offset[1].x, pk.end_offset[1].y,
                        cv::norm(pk.left_px - tt.left_px));
        for (const auto& pk : probe.peaks)
          for (const auto& a : pk.alignments)
            std::printf("            align: left %s %.4f | right %s %.4f at err %.1f px\n", tracking::to_string(a.left_status),
                        a.left_zncc, tracking::to_string(a.right_status), a.right_zncc, cv::norm(a.right_centre - tt.right_px));
      }
    }
    if (!tt.visible) {
      ++res.hidden;
      res.false_ok += good(s.status);
      continue;
    }
    double err_l = 0, err_r = 0;
    if (good(s.status)) {
      err_l = cv::norm(s.left_px - tt.left_px);
      err_r = cv::norm(s.right_px - tt.right_px);
      if (std::max(err_l, err_r) > kWrongLockPx || !std::isfinite(err_l + err_r)) {
        ++res.wrong_locks;
        res.wrong_before += k < first_hidden;
        if (res.first_wrong_s < 0) res.first_wrong_s = static_cast<double>(k) / o.fps;
        res.worst_px = std::max(res.worst_px, std::isfinite(err_l + err_r) ? std::max(err_l, err_r) : 1e9);
      }
    }
    if (k < first_hidden) {
      ++res.visible_before;
      res.ok_before += s.status == TrackStatus::ok;
      continue;
    }
    if (k < reappear) continue;  // visible frames inside the hide (none in these scenarios)
    if (res.latency < 0) {
      if (!good(s.status)) continue;
      res.latency = static_cast<int>(k - reappear);
    } else {
      ++res.visible_after;
      res.ok_after += s.status == TrackStatus::ok;
    }
    if (s.status == TrackStatus::ok) {
      res.e2d += err_l * err_l + err_r * err_r;
      res.ez += std::pow(s.position.z - tt.tip_mm.z, 2);
      ++res.n_acc;
    }
  }
  return res;
}

double quantile(std::vector<double> v, double q) {  // nearest rank; +inf stays +inf
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - (q > 0 ? 1 : 0);
  return v[std::min(i, v.size() - 1)];
}

std::string frames_and_s(double frames, double fps) {
  if (std::isnan(frames)) return "-";
  if (std::isinf(frames)) return "never";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.0f (%.2f s)", frames, frames / fps);
  return buf;
}

void print_run(const RunResult& r, double fps) {
  if (r.failed) {
    std::printf("%-9s seed %llu start %5.2f s: FAILED: %s\n", r.scenario.c_str(), static_cast<unsigned long long>(r.seed),
                r.start_s, r.error.c_str());
    return;
  }
  char lat[64];
  if (r.latency < 0) {
    std::snprintf(lat, sizeof lat, "never");
  } else {
    std::snprintf(lat, sizeof lat, "%d frames (%.2f s)", r.latency, r.latency / fps);
  }
  char wrong[96] = "";
  if (r.wrong_locks) {
    std::snprintf(wrong, sizeof wrong, " (%d before the hide; first at %.2f s, worst %.1f px)", r.wrong_before, r.first_wrong_s,
                  r.worst_px);
  }
  std::printf(
      "%-9s seed %llu start %5.2f s: %d frames, hidden %d, false ok %d | before: ok %d/%d | reacquired after %s | "
      "ok after %d/%d (%.1f %%), 2-D %.3f px, depth %.3f mm (%d ok) | wrong locks %d%s\n",
      r.scenario.c_str(), static_cast<unsigned long long>(r.seed), r.start_s, r.frames, r.hidden, r.false_ok, r.ok_before,
      r.visible_before, lat, r.ok_after, r.visible_after, r.visible_after ? 100.0 * r.ok_after / r.visible_after : 0.0,
      r.rms2d(), r.rmsz(), r.n_acc, r.wrong_locks, wrong);
}

void summarise(const std::string& scenario, const std::vector<RunResult>& runs, double fps) {
  std::vector<double> lat;
  int failed = 0, within = 0, never = 0, false_ok = 0, wrong = 0, wrong_before = 0, vis_after = 0, ok_after = 0, n_acc = 0;
  double e2d = 0, ez = 0;
  for (const auto& r : runs) {
    if (r.failed) {
      ++failed;
      continue;
    }
    lat.push_back(r.latency < 0 ? std::numeric_limits<double>::infinity() : r.latency);
    within += r.latency >= 0 && r.latency <= kWithinFrames;
    never += r.latency < 0;
    false_ok += r.false_ok;
    wrong += r.wrong_locks;
    wrong_before += r.wrong_before;
    vis_after += r.visible_after;
    ok_after += r.ok_after;
    e2d += r.e2d;
    ez += r.ez;
    n_acc += r.n_acc;
  }
  const std::size_t m = lat.size();
  std::printf("\n== %s: %zu runs (%d failed to run)\n", scenario.c_str(), m, failed);
  if (m == 0) return;
  std::printf("latency (never counted as infinite): median %s, p90 %s, max %s\n", frames_and_s(quantile(lat, 0.5), fps).c_str(),
              frames_and_s(quantile(lat, 0.9), fps).c_str(), frames_and_s(quantile(lat, 1.0), fps).c_str());
  std::printf("reacquired within %d frames (%.1f s): %d/%zu (%.0f %%); never: %d\n", kWithinFrames, kWithinFrames / fps, within,
              m, 100.0 * within / m, never);
  std::printf("false ok while hidden: %d; wrong locks (> %.0f px): %d (%d of them before the hide)\n", false_ok, kWrongLockPx,
              wrong, wrong_before);
  std::printf("after reacquisition: ok in %d of %d visible frames (%.1f %%); 2-D RMS %.3f px, depth RMS %.3f mm over %d ok frames\n",
              ok_after, vis_after, vis_after ? 100.0 * ok_after / vis_after : 0.0, std::sqrt(e2d / std::max(1, 2 * n_acc)),
              std::sqrt(ez / std::max(1, n_acc)), n_acc);
}

void print_timings(const char* what, const std::vector<double>& ms) {
  if (ms.empty()) {
    std::printf("track() %-9s: no frames\n", what);
    return;
  }
  std::printf("track() %-9s: %zu frames, median %.2f ms, p99 %.2f ms, max %.2f ms\n", what, ms.size(), quantile(ms, 0.5),
              quantile(ms, 0.99), quantile(ms, 1.0));
}

int usage(const char* argv0) {
  std::fprintf(stderr, "usage: %s [--runs N] [--scenario occlusion|exit|both] [--seconds S] [--run I] [--trace] [--baseline] [--hypotheses-per-frame N] [--verify-candidates N] [--hide H]\n", argv0);
  std::fprintf(stderr, "  N runs per scenario (default 24: 8 start times x 3 seeds); S s after the hide (default 6); H s hidden (default 1.5);\n");
  std::fprintf(stderr, "  I: only run I (0-based: start I %% 8, seed 1 + I / 8); --trace: every frame\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 24;
  std::string scenario = "both";
  double tail_s = 6.0;
  int only = -1;
  bool trace = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--runs" && has_value) {
      runs = std::atoi(argv[++i]);
    } else if (a == "--scenario" && has_value) {
      scenario = argv[++i];
    } else if (a == "--seconds" && has_value) {
      tail_s = std::atof(argv[++i]);
    } else if (a == "--run" && has_value) {
      only = std::atoi(argv[++i]);
    } else if (a == "--trace") {
      trace = true;
    } else if (a == "--baseline") {
      g_baseline = true;
    } else if (a == "--hypotheses-per-frame" && has_value) {
      g_hypotheses_per_frame = std::atoi(argv[++i]);
      if (g_hypotheses_per_frame < 1) return usage(argv[0]);
    } else if (a == "--verify-candidates" && has_value) {
      g_verify_candidates = std::atoi(argv[++i]);
      if (g_verify_candidates < 1) return usage(argv[0]);
    } else if (a == "--hide" && has_value) {
      g_hide_s = std::atof(argv[++i]);
      if (!(g_hide_s > 0.2 && g_hide_s < 10.0)) return usage(argv[0]);
    } else {
      return usage(argv[0]);
    }
  }
  if (runs < 1 || !(tail_s > 0) || only < -1 || (scenario != "occlusion" && scenario != "exit" && scenario != "both")) return usage(argv[0]);
  std::vector<std::string> scenarios;
  if (scenario == "both" || scenario == "occlusion") scenarios.push_back("occlusion");
  if (scenario == "both" || scenario == "exit") scenarios.push_back("exit");

  const double fps = SimRigOptions{}.fps;
  Timings timings;
  std::vector<std::vector<RunResult>> all;
  for (const auto& sc : scenarios) {
    std::vector<RunResult> results;
    for (int i = only >= 0 ? only : 0; i < (only >= 0 ? only + 1 : runs); ++i) {
      const double start = kStarts[i % 8];
      const std::uint64_t seed = 1 + static_cast<std::uint64_t>(i / 8);
      results.push_back(run(sc, seed, start, tail_s, trace, timings));
      print_run(results.back(), fps);
      std::fflush(stdout);
    }
    all.push_back(results);
  }
  for (std::size_t i = 0; i < scenarios.size(); ++i) summarise(scenarios[i], all[i], fps);
  std::printf("\n");
  print_timings("searching", timings.searching);
  print_timings("tracking", timings.tracking);
  std::printf("(wall time on whatever else this machine runs: indicative only)\n");
  return 0;
}
