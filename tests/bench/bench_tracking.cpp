// Speed of the tool-tip tracker (thesis Algorithm 1) on one core, side by side with OpenCV's
// TrackerKCF / TrackerCSRT / legacy MOSSE run on the left and right images of the same
// sequence, and the share of each step. Prints a table; not run by ctest.
//
// Sequence: 640x480 rectified-equivalent stereo pairs rendered from a real image (Middlebury
// Cones) as a textured plane carrying the tracked point, scaled 0.8-1.25, rotated +/-30 deg,
// moving in x, y and depth (disparity 64-76 px, about 46-55 mm at f = 700 px, b = 5 mm), with
// Gaussian noise sigma 2. The "raw" images are the rectified ones warped by a known small
// rectifying rotation, so the whole-pair figure includes a real cv::remap with CV_16SC2 maps.
#include <core/clock.h>
#include <tracking/tool_tip_tracker.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#ifdef PALPATION_HAVE_OPENCV_TRACKING
#include <opencv2/tracking.hpp>
#include <opencv2/tracking/tracking_legacy.hpp>
#endif

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

using namespace palpation;
using namespace palpation::tracking;

namespace {

constexpr double kF = 700.0, kB = 5.0;
const cv::Size kSize(640, 480);

struct Pose {
  cv::Point2d left_px;
  double disparity_px, scale, rotation_deg;
};

Pose pose_at(int k) {
  const double t = k / 30.0;
  Pose p;
  p.left_px = {320 + 60 * std::sin(2 * CV_PI * 0.3 * t), 240 + 40 * std::sin(2 * CV_PI * 0.21 * t)};
  p.disparity_px = 70 + 6 * std::sin(2 * CV_PI * 0.25 * t);
  p.scale = 1.0 + 0.22 * std::sin(2 * CV_PI * 0.17 * t);
  p.rotation_deg = 30.0 * std::sin(2 * CV_PI * 0.13 * t);
  return p;
}

void render(const cv::Mat& tex, const Pose& p, double dx, cv::RNG& rng, cv::Mat& out) {
  const cv::Point2f anchor(225, 190);
  cv::Mat m = cv::getRotationMatrix2D(anchor, p.rotation_deg, p.scale);
  m.at<double>(0, 2) += p.left_px.x + dx - anchor.x;
  m.at<double>(1, 2) += p.left_px.y - anchor.y;
  cv::Mat w, n(kSize, CV_32F);
  cv::warpAffine(tex, w, m, kSize, cv::INTER_CUBIC, cv::BORDER_REFLECT);
  rng.fill(n, cv::RNG::NORMAL, 0, 2.0);
  w.convertTo(w, CV_32F);
  w += n;
  w.convertTo(out, CV_8U);
}

struct Stats {
  std::vector<double> ms;
  double e2d = 0, ez = 0;
  int n = 0, lost = 0;
  double median() {
    std::vector<double> v = ms;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
    return v[v.size() / 2];
  }
  double q25() {
    std::vector<double> v = ms;
    std::sort(v.begin(), v.end());
    return v[v.size() / 4];
  }
  double p95() {
    std::vector<double> v = ms;
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(0.95 * (v.size() - 1))];
  }
  void add_error(const Pose& p, cv::Point2d l, cv::Point2d r) {
    const double zt = kF * kB / p.disparity_px, z = kF * kB / (l.x - r.x);
    e2d += std::pow(l.x - p.left_px.x, 2) + std::pow(l.y - p.left_px.y, 2) +
           std::pow(r.x - (p.left_px.x - p.disparity_px), 2) + std::pow(r.y - p.left_px.y, 2);
    ez += (z - zt) * (z - zt);
    ++n;
  }
  double rms2d() const { return std::sqrt(e2d / std::max(1, 2 * n)); }
  double rmsz() const { return std::sqrt(ez / std::max(1, n)); }
};

}  // namespace

int main() {
  cv::setNumThreads(1);
  const std::string path = std::string(PALPATION_SHARED_DATA_DIR) + "/middlebury2003_cones/im2.png";
  const cv::Mat tex = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (tex.empty()) {
    std::fprintf(stderr, "bench_tracking: %s not found\n", path.c_str());
    return 1;
  }
  const int frames = 240;
  // Rectified sequence and the "raw" images it comes from (a 0.6 degree rectifying rotation
  // per camera), with the maps that undo it.
  const cv::Matx33d k(kF, 0, 319.5, 0, kF, 239.5, 0, 0, 1);
  cv::Mat r1, r2;
  cv::Rodrigues(cv::Vec3d(0.004, -0.006, 0.003), r1);
  cv::Rodrigues(cv::Vec3d(-0.003, 0.005, -0.002), r2);
  cv::Mat map1l, map2l, map1r, map2r;
  cv::initUndistortRectifyMap(k, cv::noArray(), r1, k, kSize, CV_16SC2, map1l, map2l);
  cv::initUndistortRectifyMap(k, cv::noArray(), r2, k, kSize, CV_16SC2, map1r, map2r);
  const cv::Matx33d h1 = k * cv::Matx33d(r1).t() * k.inv(), h2 = k * cv::Matx33d(r2).t() * k.inv();
  std::vector<cv::Mat> left(frames), right(frames), raw_left(frames), raw_right(frames);
  cv::RNG rng(42);
  for (int i = 0; i < frames; ++i) {
    const Pose p = pose_at(i);
    render(tex, p, 0.0, rng, left[i]);
    render(tex, p, -p.disparity_px, rng, right[i]);
    cv::warpPerspective(left[i], raw_left[i], h1, kSize, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::warpPerspective(right[i], raw_right[i], h2, kSize, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  }

  RectifiedGeometry g;
  g.focal_px = kF;
  g.cx = g.cx_right = 319.5;
  g.cy = 239.5;
  g.baseline = kB;
  MonotonicClock clock;

  // Ours: tracking step only (pre-rectified pairs), and the whole pair incl. remap.
  Stats step, whole, remap_only, track_in_whole;
  std::vector<double> share(TrackTimings::count, 0.0);
  double share_total = 0;
  for (int run = 0; run < 2; ++run) {
    ToolTipTrackerOptions topt;
    // BENCH_JAW_END_STEP=D: ToolTipTrackerOptions::jaw_end_check_min_step_px (0: off), for A/B runs.
    if (const char* e = std::getenv("BENCH_JAW_END_STEP")) topt.jaw_end_check_min_step_px = std::atof(e);
    ToolTipTracker tracker(topt);
    tracker.set_profiling_clock(run == 0 ? &clock : nullptr);
    auto init = tracker.initialize(left[0], right[0], pose_at(0).left_px, g);
    if (!init.ok()) {
      std::fprintf(stderr, "bench_tracking: init failed: %s\n", init.error().c_str());
      return 1;
    }
    if (run == 0)
      std::printf("initial match: %s, %d px template, mask %s\n", to_string(tracker.initial_match().method),
                  tracker.initial_match().template_size, tracker.mask_source());
    cv::Mat rl(kSize, CV_8U), rr(kSize, CV_8U);
    for (int i = 1; i < frames; ++i) {
      const double t0 = clock.now_s();
      TrackSample s;
      if (run == 0) {
        s = tracker.track(left[i], right[i], 1.0 / 30);
      } else {
        cv::remap(raw_left[i], rl, map1l, map2l, cv::INTER_LINEAR);
        cv::remap(raw_right[i], rr, map1r, map2r, cv::INTER_LINEAR);
        const double t1 = clock.now_s();
        remap_only.ms.push_back(1e3 * (t1 - t0));
        s = tracker.track(rl, rr, 1.0 / 30);
        track_in_whole.ms.push_back(1e3 * (clock.now_s() - t1));
      }
      const double ms = 1e3 * (clock.now_s() - t0);
      Stats& st = run == 0 ? step : whole;
      st.ms.push_back(ms);
      if (s.status != TrackStatus::ok) {
        ++st.lost;
        continue;
      }
      if (run == 0) {
        for (int k2 = 0; k2 < TrackTimings::count; ++k2) share[k2] += tracker.timings().ms[k2];
        share_total += ms;
      }
      const Pose p = pose_at(i);
      const double zt = kF * kB / p.disparity_px;
      st.e2d += std::pow(s.left_px.x - p.left_px.x, 2) + std::pow(s.left_px.y - p.left_px.y, 2) +
                std::pow(s.right_px.x - (p.left_px.x - p.disparity_px), 2) + std::pow(s.right_px.y - p.left_px.y, 2);
      st.ez += std::pow(s.position.z - zt, 2);
      ++st.n;
    }
  }

  struct Row {
    std::string name;
    Stats st;
  };
  std::vector<Row> rows;
  // OpenCV's trackers get BGR images (KCF's colour-names feature needs 3 channels).
  std::vector<cv::Mat> left_bgr(frames), right_bgr(frames);
  for (int i = 0; i < frames; ++i) {
    cv::cvtColor(left[i], left_bgr[i], cv::COLOR_GRAY2BGR);
    cv::cvtColor(right[i], right_bgr[i], cv::COLOR_GRAY2BGR);
  }
  rows.push_back({"ToolTipTracker (after rectification)", step});
  rows.push_back({"ToolTipTracker + 2 remaps (whole pair)", whole});
#ifdef PALPATION_HAVE_OPENCV_TRACKING
  const cv::Point2d p0 = pose_at(0).left_px;
  const int box = 64;
  const cv::Rect bl(cvRound(p0.x - box / 2.0), cvRound(p0.y - box / 2.0), box, box);
  const cv::Rect br(cvRound(p0.x - pose_at(0).disparity_px - box / 2.0), bl.y, box, box);
  // Runs one tracker per eye through the sequence, for both OpenCV interfaces (cv::Tracker with
  // cv::Rect, cv::legacy::Tracker with cv::Rect2d). Box centres move with the template; the
  // tracked point is where the tip was relative to the box centre at init.
  const auto follow = [&](Stats& st, auto& tl, auto& tr, auto& a, auto& b) {
    const auto tip_in = [&](const auto& now, const cv::Rect& init, double disparity_px) {
      return cv::Point2d(now.x + (now.width - 1) / 2.0 + (p0.x - disparity_px - (init.x + (box - 1) / 2.0)),
                         now.y + (now.height - 1) / 2.0 + (p0.y - (init.y + (box - 1) / 2.0)));
    };
    for (int i = 1; i < frames; ++i) {
      const double t0 = clock.now_s();
      const bool okl = tl->update(left_bgr[i], a);
      const bool okr = tr->update(right_bgr[i], b);
      st.ms.push_back(1e3 * (clock.now_s() - t0));
      if (!okl || !okr) {
        ++st.lost;
        continue;
      }
      st.add_error(pose_at(i), tip_in(a, bl, 0.0), tip_in(b, br, pose_at(0).disparity_px));
    }
  };
  const auto run_opencv = [&](const std::string& name, const std::function<cv::Ptr<cv::Tracker>()>& make) {
    Stats st;
    cv::Ptr<cv::Tracker> tl = make(), tr = make();
    cv::Rect a = bl, b = br;
    tl->init(left_bgr[0], a);
    tr->init(right_bgr[0], b);
    // KCF learns only in its first update(): give it the init frame once (else a constant offset).
    tl->update(left_bgr[0], a);
    tr->update(right_bgr[0], b);
    follow(st, tl, tr, a, b);
    rows.push_back({name, st});
  };
  run_opencv("cv::TrackerKCF (left + right)", [] { return cv::Ptr<cv::Tracker>(cv::TrackerKCF::create()); });
  run_opencv("cv::TrackerCSRT (left + right)", [] { return cv::Ptr<cv::Tracker>(cv::TrackerCSRT::create()); });
  {  // legacy MOSSE has the legacy interface (Rect2d)
    Stats st;
    cv::Ptr<cv::legacy::Tracker> tl = cv::legacy::TrackerMOSSE::create(), tr = cv::legacy::TrackerMOSSE::create();
    cv::Rect2d a = bl, b = br;
    tl->init(left_bgr[0], a);
    tr->init(right_bgr[0], b);
    follow(st, tl, tr, a, b);
    rows.push_back({"cv::legacy::TrackerMOSSE (left + right)", st});
  }
#else
  std::printf("(OpenCV contrib tracking module not found: KCF/CSRT/MOSSE rows skipped)\n");
#endif

  std::printf("\nbench_tracking: %d stereo pairs 640x480, one thread (cv::setNumThreads(1))\n", frames - 1);
  std::printf("%-42s %10s %9s %9s %9s %10s %6s\n", "tracker", "median ms", "p95 ms", "q25 ms", "2-D px", "depth mm",
              "lost");
  for (auto& r : rows)
    std::printf("%-42s %10.3f %9.3f %9.3f %9.3f %10.3f %6d\n", r.name.c_str(), r.st.median(), r.st.p95(), r.st.q25(),
                r.st.rms2d(), r.st.rmsz(), r.st.lost);
  std::printf("(q25: on a loaded machine a step is often preempted for a ~4 ms time slice; the lower quartile shows\n"
              " the undisturbed cost)\n");
  std::printf("(2-D: RMS over left and right points, x and y; depth: RMS of Z; errors over frames reported ok)\n");
  std::printf("whole pair = remap of both images (median %.3f ms) + tracking step (median %.3f ms)\n",
              remap_only.median(), track_in_whole.median());
  std::printf("\nshare of one tracking step (sum over frames, ok frames):\n");
  for (int k2 = 0; k2 < TrackTimings::count; ++k2)
    std::printf("  %-26s %5.1f %%  (%.3f ms)\n", TrackTimings::name(k2), 100.0 * share[k2] / share_total,
                share[k2] / std::max(1, step.n));
  return 0;
}
