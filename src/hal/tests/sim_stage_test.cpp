// Stage scenario: the 16 mm triangular depth wave (thesis fig. 2.16-2.18) and its rendering.
#include <hal/sim/sim_rig.h>

#include "sim_test_support.h"

#include <gtest/gtest.h>

using namespace palpation::hal;
using namespace palpation::hal::sim;

namespace {

std::shared_ptr<const SimRig> stage_rig(double noise = 0.0) {
  SimRigOptions o;
  o.scenario = Scenario::Stage;
  o.seconds = 8.0;
  o.stage_period_s = 4.0;
  o.image_noise_sigma = noise;
  auto r = SimRig::create(o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error());
  return r.value();
}

}  // namespace

TEST(SimStage, TriangularWaveOf16mm) {
  const auto rig = stage_rig();
  EXPECT_DOUBLE_EQ(rig->stage_displacement_mm(0.0), 0.0);
  EXPECT_NEAR(rig->stage_displacement_mm(1.0), 8.0, 1e-9);
  EXPECT_NEAR(rig->stage_displacement_mm(2.0), 16.0, 1e-9);
  EXPECT_NEAR(rig->stage_displacement_mm(3.0), 8.0, 1e-9);
  EXPECT_NEAR(rig->stage_displacement_mm(4.5), 4.0, 1e-9);
  for (double t = 0; t < 8; t += 0.037) {
    const double d = rig->stage_displacement_mm(t);
    ASSERT_GE(d, 0.0);
    ASSERT_LE(d, 16.0);
    const ToolTruth tt = rig->tool_truth(t);
    // Depth along the optical axis only: z = z0 + displacement, x and y fixed.
    EXPECT_NEAR(tt.tip_mm.z - rig->tool_truth(0).tip_mm.z, d, 1e-9);
    EXPECT_DOUBLE_EQ(tt.tip_mm.x, rig->tool_truth(0).tip_mm.x);
    EXPECT_NEAR(tt.disparity_px, rig->model().disparity_px(tt.tip_mm.z), 1e-9);
    EXPECT_NEAR(tt.scale, rig->tool_truth(0).tip_mm.z / tt.tip_mm.z, 1e-9);
    EXPECT_TRUE(tt.visible);
    EXPECT_FALSE(tt.in_contact);
  }
  EXPECT_TRUE(rig->presses().empty());
  EXPECT_TRUE(rig->stiffness_map_left().empty());
}

TEST(SimStage, TargetIsRenderedWhereTruthSays) {
  const auto rig = stage_rig();
  const std::int64_t fa = 40, fb = 41;
  cv::Mat la, ra, lb, rb;
  rig->render(fa, la, ra);
  rig->render(fb, lb, rb);
  const ToolTruth ta = rig->tool_truth(fa / 30.0), tb = rig->tool_truth(fb / 30.0);
  const cv::Mat ga = sim_test::grey(la), gb = sim_test::grey(lb), gr = sim_test::grey(ra);
  const int h = 25;
  const cv::Point ia(cvRound(ta.left_px.x), cvRound(ta.left_px.y));
  const cv::Point2d frac(ta.left_px.x - ia.x, ta.left_px.y - ia.y);
  const cv::Mat patch = ga(cv::Rect(ia.x - h, ia.y - h, 2 * h + 1, 2 * h + 1)).clone();
  const cv::Point2d found = sim_test::find_patch(gb, patch, ia, 10) + frac;
  EXPECT_LT(cv::norm(found - tb.left_px), 0.3) << found << " vs " << tb.left_px;
  const cv::Point2d found_r = sim_test::find_patch(gr, patch, cv::Point(cvRound(ta.right_px.x), ia.y), 10) + frac;
  EXPECT_LT(std::abs(found_r.x - ta.right_px.x), 0.4) << found_r << " vs " << ta.right_px;
  EXPECT_LT(std::abs(found_r.y - ta.right_px.y), 0.3);
}

TEST(SimStage, DeterministicAndNoisy) {
  const auto noisy = stage_rig(2.0);
  cv::Mat a, b, c;
  noisy->render_eye(17, SourceId::Left, a);
  noisy->render_eye(3, SourceId::Left, c);
  noisy->render_eye(17, SourceId::Left, b);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  const auto clean = stage_rig(0.0);
  clean->render_eye(17, SourceId::Left, c);
  cv::Mat d;
  cv::subtract(a, c, d, cv::noArray(), CV_32F);
  cv::Scalar m, sd;
  cv::meanStdDev(d.reshape(1), m, sd);
  EXPECT_NEAR(sd[0], 2.0, 0.2);
}
