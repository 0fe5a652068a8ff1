// End-to-end accuracy of the tool-tip tracker on the simulated rig's ground truth (issue 4
// targets): phantom scenario with image noise, rotating (+/-30 deg) and scaling tool; the
// occlusion variant; the linear-stage depth validation replica (thesis fig. 2.16-2.18).
#include <hal/sim/sim_rig.h>
#include <tracking/tool_tip_tracker.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace palpation {
namespace {

using namespace palpation::tracking;
using hal::sim::Scenario;
using hal::sim::SimRig;
using hal::sim::SimRigOptions;

RectifiedGeometry geometry_of(const SimRig& rig) {
  auto g = geometry_from_q(rig.model().Q());
  EXPECT_TRUE(g.ok());
  return *g;
}

struct RunStats {
  int frames = 0, ok = 0, lost = 0, reacquired = 0;
  int false_ok = 0;      // ok while the truth says not visible
  int visible_lost = 0;  // lost although visible
  double e2d = 0, ed = 0, ez = 0, es = 0, er = 0;
  int n = 0;
  std::vector<double> z_tracked, stage_mm;  // stage scenario
  double rms2d() const { return std::sqrt(e2d / std::max(1, 4 * n) * 2); }  // per point (x,y)
  double rmsd() const { return std::sqrt(ed / std::max(1, n)); }
  double rmsz() const { return std::sqrt(ez / std::max(1, n)); }
  double rmss() const { return std::sqrt(es / std::max(1, n)); }
  double rmsr() const { return std::sqrt(er / std::max(1, n)); }
};

RunStats run(const SimRigOptions& o, int max_frames = -1) {
  auto rig_r = SimRig::create(o);
  EXPECT_TRUE(rig_r.ok()) << (rig_r.ok() ? "" : rig_r.error());
  const SimRig& rig = **rig_r;
  const RectifiedGeometry g = geometry_of(rig);
  RunStats st;
  cv::Mat lb, rb, l, r;
  ToolTipTrackerOptions to;
  if (std::getenv("TRACK_NO_REFINE")) to.refine_alignment = false;  // the thesis pipeline alone, for comparison
  ToolTipTracker tracker(to);
  const std::int64_t frames = max_frames > 0 ? std::min<std::int64_t>(max_frames, rig.frame_count()) : rig.frame_count();
  for (std::int64_t k = 0; k < frames; ++k) {
    rig.render(k, lb, rb);
    cv::cvtColor(lb, l, cv::COLOR_BGR2GRAY);
    cv::cvtColor(rb, r, cv::COLOR_BGR2GRAY);
    const double t = k / o.fps;
    const hal::sim::ToolTruth truth = rig.tool_truth(t);
    TrackSample s;
    if (k == 0) {
      auto init = tracker.initialize(l, r, truth.left_px, g, std::getenv("TRACK_GREY_INIT") ? cv::Mat() : lb);
      EXPECT_TRUE(init.ok()) << (init.ok() ? "" : init.error());
      if (!init.ok()) return st;
      s = *init;
      if (std::getenv("TRACK_VERBOSE")) std::printf("mask: %s\n", tracker.mask_source());
    } else {
      s = tracker.track(l, r, 1.0 / o.fps);
    }
    ++st.frames;
    if (std::getenv("TRACK_TRACE"))
      std::printf("trace %lld %s %s score %.3f ex %.3f ey %.3f ed %.3f eda %.3f edo %.3f s %.3f/%.3f r %.2f/%.2f\n", static_cast<long long>(k),
                  to_string(s.status), to_string(s.reason), s.score, s.left_px.x - truth.left_px.x,
                  s.left_px.y - truth.left_px.y, s.disparity_px - truth.disparity_px,
                  s.disparity_apparent_px - truth.disparity_px, s.disparity_observed_px - truth.disparity_px, s.scale,
                  truth.scale, s.rotation_deg, truth.rotation_deg);
    st.ok += s.status == TrackStatus::ok;
    st.lost += s.status == TrackStatus::lost;
    st.reacquired += s.status == TrackStatus::reacquired;
    if (s.status == TrackStatus::lost) {
      st.visible_lost += truth.visible;
      if (std::getenv("TRACK_VERBOSE")) std::printf("frame %lld lost: %s\n", static_cast<long long>(k), to_string(s.reason));
      continue;
    }
    if (!truth.visible) {
      ++st.false_ok;
      continue;
    }
    if (s.status != TrackStatus::ok) continue;
    const double ex = s.left_px.x - truth.left_px.x, ey = s.left_px.y - truth.left_px.y;
    const double exr = s.right_px.x - truth.right_px.x, eyr = s.right_px.y - truth.right_px.y;
    st.e2d += ex * ex + ey * ey + exr * exr + eyr * eyr;
    st.ed += std::pow(s.disparity_px - truth.disparity_px, 2);
    st.ez += std::pow(s.position.z - truth.tip_mm.z, 2);
    st.es += std::pow(s.scale / truth.scale - 1.0, 2);
    st.er += std::pow(s.rotation_deg - truth.rotation_deg, 2);
    ++st.n;
    if (std::getenv("TRACK_VERBOSE") && (std::abs(ex) > 0.3 || std::abs(s.disparity_px - truth.disparity_px) > 0.3))
      std::printf("frame %lld: ex %.3f ey %.3f ed %.3f s %.3f/%.3f r %.2f/%.2f score %.3f\n", static_cast<long long>(k), ex,
                  ey, s.disparity_px - truth.disparity_px, s.scale, truth.scale, s.rotation_deg, truth.rotation_deg,
                  s.score);
    if (o.scenario == Scenario::Stage) {
      st.z_tracked.push_back(s.position.z);
      st.stage_mm.push_back(rig.stage_displacement_mm(t));
    }
  }
  return st;
}

void print(const char* name, const RunStats& s) {
  std::printf(
      "%s: %d frames, %d ok, %d lost (%d while visible), %d reacquired, %d false ok | RMS 2-D %.3f px, disparity %.3f px, "
      "depth %.3f mm, scale %.2f %%, rotation %.2f deg\n",
      name, s.frames, s.ok, s.lost, s.visible_lost, s.reacquired, s.false_ok, s.rms2d(), s.rmsd(), s.rmsz(),
      100 * s.rmss(), s.rmsr());
}

// The accuracy targets on the phantom scenario (image noise 2 grey levels, tool
// turning up to +/-30 degrees and scaling 0.8-1.25, presses on tissue), with the colour frame
// given at initialisation as `palpation track` does. Seeds 1 and 4 (4 is the hardest of
// seeds 1-5: docs/tracking.md has all five). TRACK_SEED=n runs only seed n, TRACK_NOTUMOR=1
// the homogeneous phantom, TRACK_GREY_INIT=1 without the colour frame (no colour mask).
TEST(TrackSim, PhantomMeetsAccuracyTargets) {
  std::vector<unsigned long long> seeds = {1, 4};
  if (std::getenv("TRACK_SEED")) seeds = {std::strtoull(std::getenv("TRACK_SEED"), nullptr, 10)};
  for (const auto seed : seeds) {
    SimRigOptions o;
    o.scenario = Scenario::Phantom;
    o.seconds = 30.0;
    o.image_noise_sigma = 2.0;
    o.tool_rotation_deg = 30.0;
    o.seed = seed;
    if (std::getenv("TRACK_NOTUMOR")) o.tumor = hal::sim::TumorShape::None;
    const RunStats s = run(o);
    std::printf("seed %llu ", seed);
    print("phantom", s);
    EXPECT_GT(s.n, 0.95 * s.frames) << "seed " << seed;
    EXPECT_LE(s.rms2d(), 0.1) << "seed " << seed;
    EXPECT_LE(s.rmsd(), 0.1) << "seed " << seed;
    EXPECT_LE(s.rmsz(), 0.1) << "seed " << seed;
    EXPECT_LE(s.rmss(), 0.01) << "seed " << seed;
    EXPECT_LE(s.rmsr(), 0.5) << "seed " << seed;
    EXPECT_EQ(s.false_ok, 0) << "seed " << seed;
  }
}

TEST(TrackSim, StageDepthFollowsDisplacement) {
  SimRigOptions o;
  o.scenario = Scenario::Stage;
  o.seconds = 16.0;
  o.image_noise_sigma = 2.0;
  const RunStats s = run(o);
  print("stage", s);
  ASSERT_GT(s.z_tracked.size(), 100u);
  // Least squares Z = a * displacement + b.
  const size_t n = s.z_tracked.size();
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    sx += s.stage_mm[i];
    sy += s.z_tracked[i];
    sxx += s.stage_mm[i] * s.stage_mm[i];
    sxy += s.stage_mm[i] * s.z_tracked[i];
  }
  const double a = (n * sxy - sx * sy) / (n * sxx - sx * sx), b = (sy - a * sx) / n;
  double ss = 0;
  for (size_t i = 0; i < n; ++i) ss += std::pow(s.z_tracked[i] - (a * s.stage_mm[i] + b), 2);
  const double rmse = std::sqrt(ss / n);
  std::printf("stage: depth = %.4f * displacement + %.3f mm, fit RMSE %.4f mm, depth RMS error vs truth %.4f mm (%zu frames)\n",
              a, b, rmse, s.rmsz(), n);
  EXPECT_NEAR(std::abs(a), 1.0, 0.01);
  EXPECT_LE(s.rmsz(), 0.1);
  EXPECT_LE(s.rmsd(), 0.1);
  EXPECT_LE(s.rms2d(), 0.1);
  EXPECT_EQ(s.false_ok, 0);
  // Plot: tracked depth (dots) and the fit (line) against displacement, and both over time.
  const int w = 640, h = 480, m = 50;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double zmin = 1e9, zmax = -1e9;
  for (double z : s.z_tracked) zmin = std::min(zmin, z), zmax = std::max(zmax, z);
  const auto px = [&](double d) { return m + (w - 2 * m) * d / 16.0; };
  const auto py = [&](double z) { return h - m - (h - 2 * m) * (z - zmin) / std::max(1e-9, zmax - zmin); };
  cv::rectangle(img, cv::Point(m, m), cv::Point(w - m, h - m), cv::Scalar(0, 0, 0));
  for (size_t i = 0; i < n; ++i)
    cv::circle(img, cv::Point(cvRound(px(s.stage_mm[i])), cvRound(py(s.z_tracked[i]))), 2, cv::Scalar(200, 80, 0), -1);
  cv::line(img, cv::Point(cvRound(px(0)), cvRound(py(b))), cv::Point(cvRound(px(16)), cvRound(py(a * 16 + b))),
           cv::Scalar(0, 0, 220), 1, cv::LINE_AA);
  char buf[160];
  std::snprintf(buf, sizeof buf, "tracked Z vs stage displacement: slope %.4f, offset %.2f mm, RMSE %.3f mm", a, b, rmse);
  cv::putText(img, buf, cv::Point(m, 30), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  std::snprintf(buf, sizeof buf, "displacement 0..16 mm; Z %.1f..%.1f mm", zmin, zmax);
  cv::putText(img, buf, cv::Point(m, h - 15), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  if (std::getenv("PALPATION_WRITE_DOC_PLOTS"))
    cv::imwrite(std::string(PALPATION_SOURCE_DIR) + "/docs/img/tracking_stage_depth.png", img);
}

TEST(TrackSim, OccludedToolIsNeverOk) {
  SimRigOptions o;
  o.scenario = Scenario::Phantom;
  o.seconds = 20.0;
  o.occlusion = true;
  const RunStats s = run(o);
  print("phantom, occluded", s);
  EXPECT_EQ(s.false_ok, 0);
  // What is reported ok before and after the occlusion (reacquired included) is still right:
  // a reacquisition one serration period off would show here.
  EXPECT_GT(s.n, 0);
  EXPECT_LE(s.rms2d(), 0.1);
  EXPECT_LE(s.rmsz(), 0.1);
}

}  // namespace
}  // namespace palpation
