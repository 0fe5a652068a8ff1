// Multi-template surface tracker on a synthetic texture moved by a known sub-pixel motion.
#include <core/numbers.h>
#include <surface/surface_tracker.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <random>

using namespace palpation::surface;

namespace {
using palpation::numbers::kPi;

cv::Mat texture(int w, int h) {
  cv::Mat base(h, w, CV_32F);
  cv::RNG rng(3);
  rng.fill(base, cv::RNG::UNIFORM, 0, 255);
  cv::Mat a, b;
  cv::GaussianBlur(base, a, cv::Size(0, 0), 2.0);
  cv::GaussianBlur(base, b, cv::Size(0, 0), 6.0);
  cv::Mat t = (a - 127) * 3 + (b - 127) * 6 + 127;
  cv::Mat out;
  t.convertTo(out, CV_8U);
  return out;
}

// The texture shifted by `shift` and stretched by (1 + strain) about the centre.
cv::Point2d motion(double t) {
  return {6.0 * std::sin(2 * kPi * 0.3 * t) + 1.5 * std::sin(2 * kPi * 1.6 * t),
          8.0 * (1 - std::cos(2 * kPi * 0.3 * t)) / 2};
}
double strain(double t) { return 0.02 * (1 - std::cos(2 * kPi * 0.3 * t)) / 2; }

cv::Point2d move(cv::Point2d p, double t, cv::Point2d centre) {
  return centre + (p - centre) * (1 + strain(t)) + motion(t);
}

cv::Mat frame(const cv::Mat& tex, double t, cv::Size size) {
  const cv::Point2d c(size.width / 2.0, size.height / 2.0);
  const double s = 1 + strain(t);
  const cv::Point2d m = motion(t);
  // dst(p) = tex(origin + (p - m - c) / s + c) with the image cut from the texture's middle.
  const cv::Point2d origin((tex.cols - size.width) / 2.0, (tex.rows - size.height) / 2.0);
  cv::Matx23d a(1 / s, 0, origin.x + c.x - (m.x + c.x) / s, 0, 1 / s, origin.y + c.y - (m.y + c.y) / s);
  cv::Mat out;
  cv::warpAffine(tex, out, a, size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT);
  return out;
}

struct TrackRun {
  std::vector<std::vector<TemplateSample>> samples;
  double rmse = 0.0;
  int ok = 0, total = 0;
};

TrackRun run(const SurfaceTrackerOptions& o, int frames) {
  const cv::Size size(320, 240);
  const cv::Mat tex = texture(420, 340);
  const std::vector<cv::Point2d> clicks = {{80, 70}, {160, 120}, {240, 90}, {110, 170}, {230, 175}};
  auto tr = SurfaceTracker::create(o);
  EXPECT_TRUE(tr.ok()) << (tr.ok() ? "" : tr.error());
  TrackRun r;
  double se = 0;
  int n = 0;
  const cv::Point2d centre(size.width / 2.0, size.height / 2.0);
  for (int k = 0; k < frames; ++k) {
    const double t = k / 30.0;
    const cv::Mat img = frame(tex, t, size);
    std::vector<TemplateSample> s;
    if (k == 0) {
      auto init = tr->initialize(img, clicks);
      EXPECT_TRUE(init.ok()) << (init.ok() ? "" : init.error());
      if (!init.ok()) return r;
      s = *init;
    } else {
      s = tr->track(img);
    }
    for (std::size_t i = 0; i < s.size(); ++i) {
      ++r.total;
      if (!s[i].has_position()) continue;
      ++r.ok;
      const cv::Point2d truth = move(clicks[i], t, centre);
      const cv::Point2d e = s[i].position_px - truth;
      se += e.dot(e);
      ++n;
    }
    r.samples.push_back(s);
  }
  r.rmse = std::sqrt(se / std::max(1, n));
  return r;
}
}  // namespace

TEST(SurfaceTracker, FollowsStretchingMovingTextureSubPixel) {
  SurfaceTrackerOptions o;
  o.threads = 1;
  const TrackRun r = run(o, 60);
  std::printf("synthetic texture, 5 templates, 60 frames: %d/%d ok, RMSE %.3f px\n", r.ok, r.total, r.rmse);
  EXPECT_EQ(r.ok, r.total);
  EXPECT_LT(r.rmse, 0.1);
}

TEST(SurfaceTracker, ParallelEqualsSerial) {
  SurfaceTrackerOptions o;
  o.threads = 1;
  const TrackRun a = run(o, 20);
  o.threads = 2;
  const TrackRun b = run(o, 20);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t k = 0; k < a.samples.size(); ++k)
    for (std::size_t i = 0; i < a.samples[k].size(); ++i) {
      const auto& x = a.samples[k][i];
      const auto& y = b.samples[k][i];
      EXPECT_EQ(x.status, y.status);
      // Bit-identical numbers, not merely close.
      EXPECT_EQ(x.position_px.x, y.position_px.x);
      EXPECT_EQ(x.position_px.y, y.position_px.y);
      EXPECT_EQ(x.predicted_px.x, y.predicted_px.x);
      EXPECT_EQ(x.score, y.score);
    }
}

TEST(SurfaceTracker, ThesisPipelineWithoutRefinementStillTracks) {
  SurfaceTrackerOptions o;
  o.refine_alignment = false;  // gradient NCC + quadratic peak + Fourier-Mellin only
  const TrackRun r = run(o, 40);
  std::printf("without the alignment refinement: %d/%d ok, RMSE %.3f px\n", r.ok, r.total, r.rmse);
  EXPECT_EQ(r.ok, r.total);
  EXPECT_LT(r.rmse, 0.6);
}

TEST(SurfaceTracker, BadClicksAreRefusedWithTheirReason) {
  auto tr = SurfaceTracker::create({});
  ASSERT_TRUE(tr.ok());
  const cv::Mat img = texture(320, 240);
  auto border = tr->initialize(img, {{100, 100}, {10, 120}});
  ASSERT_FALSE(border.ok());
  EXPECT_NE(border.error().find("template 1"), std::string::npos) << border.error();
  EXPECT_NE(border.error().find("border"), std::string::npos) << border.error();
  auto same = tr->initialize(img, {{100, 100}, {150, 100}, {100.5, 100}});
  ASSERT_FALSE(same.ok());
  EXPECT_NE(same.error().find("identical"), std::string::npos) << same.error();
  cv::Mat flat = img.clone();
  flat(cv::Rect(150, 80, 100, 100)).setTo(90);
  auto f = tr->initialize(flat, {{200, 130}});
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.error().find("texture"), std::string::npos) << f.error();
  cv::Mat shiny = img.clone();
  cv::Mat roi = shiny(cv::Rect(170, 100, 60, 60));
  roi.setTo(255, roi > 60);  // a highlight over most of the template, texture left in between
  auto sp = tr->initialize(shiny, {{200, 130}});
  ASSERT_FALSE(sp.ok());
  EXPECT_NE(sp.error().find("specular"), std::string::npos) << sp.error();
  EXPECT_FALSE(tr->initialize(img, {}).ok());
}

TEST(SurfaceTracker, LostOnOcclusionThenReacquired) {
  SurfaceTrackerOptions o;
  auto tr = SurfaceTracker::create(o);
  ASSERT_TRUE(tr.ok());
  const cv::Mat img = texture(320, 240);
  ASSERT_TRUE(tr->initialize(img, {{160, 120}}).ok());
  cv::Mat covered = img.clone();
  covered(cv::Rect(100, 60, 120, 120)).setTo(80);
  const auto lost = tr->track(covered);
  EXPECT_EQ(lost[0].status, TrackStatus::lost);
  EXPECT_NE(lost[0].reason, LossReason::none);
  EXPECT_TRUE(lost[0].widened);
  const auto back = tr->track(img);
  EXPECT_EQ(back[0].status, TrackStatus::reacquired);
  EXPECT_NEAR(back[0].position_px.x, 160, 0.1);
  EXPECT_EQ(tr->track(img)[0].status, TrackStatus::ok);
}

TEST(SurfaceTracker, BadOptionsRefused) {
  SurfaceTrackerOptions o;
  o.window_px = 40;
  EXPECT_FALSE(SurfaceTracker::create(o).ok());
  o = SurfaceTrackerOptions{};
  o.bmflc.frame_rate_hz = 2.0;
  auto r = SurfaceTracker::create(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("Nyquist"), std::string::npos);
}
