#include "tracking/triangulation.h"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <cmath>
#include <vector>

namespace palpation::tracking {
namespace {

// Q and P1/P2 as cv::stereoRectify returns them for a 5 mm horizontal rig.
struct Rig {
  cv::Mat P1, P2, Q;
  Rig(double cx_shift) {
    const cv::Mat k1 = (cv::Mat_<double>(3, 3) << 700, 0, 320, 0, 700, 240, 0, 0, 1);
    const cv::Mat k2 = (cv::Mat_<double>(3, 3) << 700, 0, 320 + cx_shift, 0, 700, 240, 0, 0, 1);
    const cv::Mat d = cv::Mat::zeros(1, 5, CV_64F);
    const cv::Mat r = cv::Mat::eye(3, 3, CV_64F);
    const cv::Mat t = (cv::Mat_<double>(3, 1) << -5.0, 0, 0);
    cv::Mat r1, r2;
    cv::stereoRectify(k1, d, k2, d, cv::Size(640, 480), r, t, r1, r2, P1, P2, Q, 0);  // no CALIB_ZERO_DISPARITY
  }
};

TEST(Triangulation, MatchesOpenCvPerspectiveTransformThroughQ) {
  for (double cx_shift : {0.0, 12.0}) {
    const Rig rig(cx_shift);
    const auto g = geometry_from_q(rig.Q);
    ASSERT_TRUE(g.ok()) << g.error();
    EXPECT_NEAR(g->baseline, 5.0, 1e-9);
    std::vector<cv::Point3d> in = {{100, 50, 70}, {320, 240, 35}, {500.5, 400.25, 80.125}};
    std::vector<cv::Point3d> expected;
    cv::perspectiveTransform(in, expected, rig.Q);
    for (size_t i = 0; i < in.size(); ++i) {
      const TriangulatedPoint p = triangulate(*g, in[i].x, in[i].y, in[i].z);
      ASSERT_TRUE(p.valid);
      EXPECT_NEAR(p.position.x, expected[i].x, 1e-9);
      EXPECT_NEAR(p.position.y, expected[i].y, 1e-9);
      EXPECT_NEAR(p.position.z, expected[i].z, 1e-9);
      // eq. 2.17 with the principal-point offset.
      EXPECT_NEAR(p.position.z, g->focal_px * g->baseline / (in[i].z - (g->cx - g->cx_right)), 1e-9);
    }
  }
}

TEST(Triangulation, ProjectionsAndQGiveTheSameGeometry) {
  const Rig rig(8.0);
  const auto a = geometry_from_q(rig.Q);
  const auto b = geometry_from_projections(rig.P1, rig.P2);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NEAR(a->focal_px, b->focal_px, 1e-9);
  EXPECT_NEAR(a->cx, b->cx, 1e-9);
  EXPECT_NEAR(a->cy, b->cy, 1e-9);
  EXPECT_NEAR(a->cx_right, b->cx_right, 1e-9);
  EXPECT_NEAR(a->baseline, b->baseline, 1e-9);
  const cv::Matx44d q = b->q();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(q(r, c), rig.Q.at<double>(r, c), 1e-12);
  // Reprojection: the triangulated point projects back through P1 and P2.
  const TriangulatedPoint p = triangulate(*b, 400.0, 300.0, 65.0);
  const cv::Mat X = (cv::Mat_<double>(4, 1) << p.position.x, p.position.y, p.position.z, 1.0);
  const cv::Mat ul = rig.P1 * X, ur = rig.P2 * X;
  EXPECT_NEAR(ul.at<double>(0) / ul.at<double>(2), 400.0, 1e-9);
  EXPECT_NEAR(ur.at<double>(0) / ur.at<double>(2), 400.0 - 65.0, 1e-9);
}

TEST(Triangulation, NonPositiveDisparityIsNotAPoint) {
  const Rig rig(0.0);
  const auto g = geometry_from_q(rig.Q);
  ASSERT_TRUE(g.ok());
  EXPECT_FALSE(triangulate(*g, 320, 240, 0.0).valid);
  const TriangulatedPoint p = triangulate(*g, 320, 240, -3.0);
  EXPECT_FALSE(p.valid);
  EXPECT_TRUE(std::isnan(p.position.z));
}

TEST(Triangulation, BadMatricesAreErrors) {
  EXPECT_FALSE(geometry_from_q(cv::Mat()).ok());
  EXPECT_FALSE(geometry_from_q(cv::Mat::eye(4, 4, CV_64F)).ok());
  EXPECT_FALSE(geometry_from_projections(cv::Mat::eye(3, 4, CV_64F), cv::Mat::eye(3, 4, CV_64F)).ok());
}

}  // namespace
}  // namespace palpation::tracking
