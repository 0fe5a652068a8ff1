// Speed of the lung-surface tracker (issue 13) on the simulated lung scenario, left view,
// 640x480: (1) how many 50x50 templates fit in the 33 ms frame budget on 2 threads (target
// >= 100), (2) 150x150 predicted windows against 500x500 windows at equal accuracy (target
// >= 10x), (3) cv::TrackerCSRT on 6 templates beside ours. Prints a table with the load
// average before each figure; not run by ctest. Run it alone (no build, no tests).
// Options: --part 1|2|3 (one section only), --runs N (each figure is the median of N runs;
// section 2 also prints the median of the per-run speed-ups), --templates N (section 1 at
// this count only, 2 threads: for profiling), --size WxH (the rig's image size, default
// 640x480; on 640x480 a 500x500 window is clipped to the image, so section 2 at e.g. 1024x768
// is the comparison of the windows the target names; section 2 says how many were clipped).
#include <hal/sim/sim_rig.h>
#include <surface/surface_tracker.h>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#ifdef PALPATION_HAVE_OPENCV_TRACKING
#include <opencv2/tracking.hpp>
#endif

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

using namespace palpation;
using namespace palpation::surface;

namespace {

std::string load() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return "load " + a + " " + b + " " + c;
}

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

struct Frames {
  std::vector<cv::Mat> grey, bgr;
  std::vector<std::vector<hal::sim::LandmarkTruth>> truth;
};

Frames render(int count, cv::Size size) {
  hal::sim::SimRigOptions o;
  o.scenario = hal::sim::Scenario::Lung;
  o.image_width = size.width;
  o.image_height = size.height;
  o.seconds = count / 30.0 + 1.0;
  auto rig = hal::sim::SimRig::create(o);
  Frames f;
  if (!rig.ok()) {
    std::fprintf(stderr, "%s\n", rig.error().c_str());
    return f;
  }
  for (int k = 0; k < count; ++k) {
    cv::Mat bgr, g;
    (*rig)->render_eye(k, hal::SourceId::Left, bgr);
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    f.bgr.push_back(bgr);
    f.grey.push_back(g);
    f.truth.push_back((*rig)->landmarks(k / 30.0));
  }
  return f;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

struct BenchRun {
  double ms = 0, p90 = 0, rmse = NAN;
  int lost = 0;
};

// Tracks `clicks` over the frames; median and 90th-percentile ms per frame, RMSE against the
// truth for the first `truth_count` templates (the landmarks).
BenchRun run(const Frames& f, const std::vector<cv::Point2d>& clicks, const SurfaceTrackerOptions& o, int truth_count) {
  BenchRun r;
  auto tr = SurfaceTracker::create(o);
  if (!tr.ok() || !tr->initialize(f.grey[0], clicks).ok()) {
    std::fprintf(stderr, "initialisation failed\n");
    return r;
  }
  std::vector<double> ms;
  double se = 0;
  int n = 0;
  for (std::size_t k = 1; k < f.grey.size(); ++k) {
    const double t0 = now_s();
    const auto s = tr->track(f.grey[k]);
    ms.push_back(1000 * (now_s() - t0));
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (!s[i].has_position()) {
        ++r.lost;
        continue;
      }
      if (static_cast<int>(i) >= truth_count) continue;
      const cv::Point2d e = s[i].position_px - f.truth[k][i].left_px;
      se += e.dot(e);
      ++n;
    }
  }
  r.ms = median(ms);
  std::sort(ms.begin(), ms.end());
  r.p90 = ms[ms.size() * 9 / 10];
  r.rmse = n ? std::sqrt(se / n) : NAN;
  return r;
}

// n template centres on a lattice over the middle of the image, where the moving lung keeps
// them in view (a template that leaves the image is lost and searches widened windows).
std::vector<cv::Point2d> many(const Frames& f, int n, const SurfaceTracker& checker) {
  std::vector<cv::Point2d> p;
  const double ox = (f.grey[0].cols - 640) / 2.0, oy = (f.grey[0].rows - 480) / 2.0;  // the same lattice, centred
  for (double step = 60; step >= 10 && static_cast<int>(p.size()) < n; step -= 2) {
    p.clear();
    for (double y = oy + 90; y < oy + 390 && static_cast<int>(p.size()) < n; y += step)
      for (double x = ox + 110; x < ox + 530 && static_cast<int>(p.size()) < n; x += step)
        if (checker.check_template(f.grey[0], {x, y})) p.emplace_back(x, y);
  }
  return p;
}

struct Args {
  int part = 0;  // 0: all
  int runs = 1;
  int templates = 0;  // 0: the 25-step sweep
  cv::Size size{640, 480};
};

bool parse(int argc, char** argv, Args& a) {
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (i + 1 >= argc) return false;
    if (k == "--size") {
      int w = 0, h = 0;
      char x = 0, extra = 0;
      if (std::sscanf(argv[++i], "%d%c%d%c", &w, &x, &h, &extra) != 3 || x != 'x') return false;
      a.size = {w, h};
      continue;
    }
    const int v = std::atoi(argv[++i]);
    if (k == "--part" && v >= 1 && v <= 3) a.part = v;
    else if (k == "--runs" && v >= 1) a.runs = v;
    else if (k == "--templates" && v >= 1) a.templates = v;
    else return false;
  }
  return true;
}

// The median over `runs` repetitions of run() (ms and p90 each the median; RMSE and losses
// are the same every run: the tracker is deterministic).
BenchRun run_median(const Frames& f, const std::vector<cv::Point2d>& clicks, const SurfaceTrackerOptions& o,
                    int truth_count, int runs, std::vector<double>* each_ms = nullptr) {
  std::vector<double> ms, p90;
  BenchRun r;
  for (int k = 0; k < runs; ++k) {
    r = run(f, clicks, o, truth_count);
    ms.push_back(r.ms);
    p90.push_back(r.p90);
  }
  if (each_ms) *each_ms = ms;
  r.ms = median(ms);
  r.p90 = median(p90);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!parse(argc, argv, args)) {
    std::fprintf(stderr, "usage: bench_surface [--part 1|2|3] [--runs N] [--templates N] [--size WxH]\n");
    return 2;
  }
  const int frames = 90;
  std::printf("bench_surface: simulated lung, %dx%d left view, %d frames, 50x50 templates\n", args.size.width,
              args.size.height, frames);
  const Frames f = render(frames, args.size);
  if (f.grey.empty()) return 1;
  std::vector<cv::Point2d> landmarks;
  for (const auto& l : f.truth[0]) landmarks.push_back(l.left_px);
  auto checker = SurfaceTracker::create({});

  if (args.part == 0 || args.part == 1) {
    std::printf("\n(1) templates per frame, window 150x150 (ms per frame: median / p90; median of %d run(s))\n",
                args.runs);
    const std::vector<int> thread_counts = args.templates ? std::vector<int>{2} : std::vector<int>{1, 2};
    const std::vector<bool> refines = args.templates ? std::vector<bool>{true} : std::vector<bool>{true, false};
    const std::vector<int> counts =
        args.templates ? std::vector<int>{args.templates} : std::vector<int>{25, 50, 75, 100, 125, 150, 175};
    for (int threads : thread_counts) {
      cv::setNumThreads(threads);
      for (bool refine : refines) {
        int best = 0;
        for (int n : counts) {
          SurfaceTrackerOptions o;
          o.threads = threads;
          o.refine_alignment = refine;
          const auto pts = many(f, n, *checker);
          if (static_cast<int>(pts.size()) < n) break;
          std::printf("  %s\n", load().c_str());
          const BenchRun r = run_median(f, pts, o, 0, args.runs);
          std::printf("  threads %d, %s: %3d templates  %6.2f / %6.2f ms  (%d lost samples)\n", threads,
                      refine ? "NCC + affine alignment" : "NCC + Fourier-Mellin (thesis)", n, r.ms, r.p90, r.lost);
          if (r.ms <= 33.0) best = n;
          if (r.ms > 45.0) break;
        }
        std::printf("  => threads %d, %s: %d templates within 33 ms (median)\n", threads,
                    refine ? "NCC + affine alignment" : "NCC + Fourier-Mellin", best);
      }
    }
  }

  if (args.part == 0 || args.part == 2) {
    cv::setNumThreads(2);
    std::printf("\n(2) 16 landmarks, window 150x150 (BMFLC-predicted) vs 500x500, 2 threads (%d run(s), "
                "alternating)\n", args.runs);
    // How many landmarks' 500x500 windows the image clips on the first frame (the window is
    // centred on the landmark): clipped windows are smaller, so the comparison is kinder to them.
    int clipped = 0;
    for (const auto& p : landmarks)
      if (p.x - 249.5 < 0 || p.y - 249.5 < 0 || p.x + 249.5 > f.grey[0].cols - 1 || p.y + 249.5 > f.grey[0].rows - 1)
        ++clipped;
    std::printf("  500x500 windows clipped by the %dx%d image on frame 0: %d of %zu\n", f.grey[0].cols,
                f.grey[0].rows, clipped, landmarks.size());
    for (bool refine : {true, false}) {
      SurfaceTrackerOptions o150, o500;
      o150.refine_alignment = o500.refine_alignment = refine;
      o500.window_px = 500;
      o500.max_window_px = 500;
      // Alternate the two so that a change of load hits both; the speed-up is the median of
      // the per-run ratios.
      std::vector<double> ms_a, ms_b, ratio;
      BenchRun a, b;
      for (int k = 0; k < args.runs; ++k) {
        std::printf("  %s\n", load().c_str());
        a = run(f, landmarks, o150, 16);
        b = run(f, landmarks, o500, 16);
        ms_a.push_back(a.ms);
        ms_b.push_back(b.ms);
        ratio.push_back(b.ms / a.ms);
      }
      std::printf("  %s: 150x150 %.2f ms RMSE %.3f px lost %d | 500x500 %.2f ms RMSE %.3f px lost %d | speed-up %.1fx"
                  " (median of per-run ratios; ratio of medians %.1fx)\n",
                  refine ? "NCC + affine alignment" : "NCC + Fourier-Mellin", median(ms_a), a.rmse, a.lost,
                  median(ms_b), b.rmse, b.lost, median(ratio), median(ms_b) / median(ms_a));
    }
  }

  if (args.part != 0 && args.part != 3) return 0;
  std::printf("\n(3) 6 landmarks: ours vs cv::TrackerCSRT (one thread each, same frames)\n");
  cv::setNumThreads(1);
  const std::vector<cv::Point2d> six(landmarks.begin(), landmarks.begin() + 6);
  SurfaceTrackerOptions o1;
  o1.threads = 1;
  std::printf("  %s\n", load().c_str());
  const BenchRun ours = run_median(f, six, o1, 6, args.runs);
  std::printf("  SurfaceTracker, 6 templates: %.2f ms per frame, RMSE %.3f px\n", ours.ms, ours.rmse);
#ifdef PALPATION_HAVE_OPENCV_TRACKING
  {
    std::vector<cv::Ptr<cv::Tracker>> trackers;
    for (const auto& p : six) {
      auto t = cv::TrackerCSRT::create();
      t->init(f.bgr[0], cv::Rect(cvRound(p.x - 24.5), cvRound(p.y - 24.5), 50, 50));
      trackers.push_back(t);
    }
    std::vector<double> ms;
    double se = 0;
    int n = 0;
    std::printf("  %s\n", load().c_str());
    for (std::size_t k = 1; k < f.bgr.size(); ++k) {
      const double t0 = now_s();
      std::vector<cv::Rect> boxes(six.size());
      for (std::size_t i = 0; i < six.size(); ++i) trackers[i]->update(f.bgr[k], boxes[i]);
      ms.push_back(1000 * (now_s() - t0));
      for (std::size_t i = 0; i < six.size(); ++i) {
        const cv::Point2d c(boxes[i].x + (boxes[i].width - 1) / 2.0, boxes[i].y + (boxes[i].height - 1) / 2.0);
        const cv::Point2d e = c - f.truth[k][i].left_px;
        se += e.dot(e);
        ++n;
      }
    }
    std::printf("  cv::TrackerCSRT, 6 templates: %.2f ms per frame, RMSE %.3f px (box centre)\n", median(ms),
                std::sqrt(se / std::max(1, n)));
  }
#else
  std::printf("  (OpenCV contrib tracking module not found: CSRT skipped)\n");
#endif
  return 0;
}
