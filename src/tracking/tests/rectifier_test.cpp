// StereoRectifier: size checks, no per-frame allocation, rectified geometry.
#include "calibration_render.h"

#include <tracking/calibration_io.h>
#include <tracking/rectifier.h>

#include <gtest/gtest.h>

namespace palpation::tracking {
namespace {

StereoCalibration rig_calibration() {
  testing::SyntheticRig rig;
  StereoCalibration c;
  c.image_size = rig.size;
  c.K1 = rig.K1, c.D1 = rig.D1, c.K2 = rig.K2, c.D2 = rig.D2, c.R = rig.R, c.T = rig.T;
  EXPECT_TRUE(compute_rectification(c, 0.0).ok());
  return c;
}

TEST(StereoRectifier, RefusesACameraOfAnotherSize) {
  auto r = StereoRectifier::create(rig_calibration(), {1280, 1024});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("640x480"), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("1280x1024"), std::string::npos) << r.error();
}

TEST(StereoRectifier, RefusesAnIncompleteCalibration) {
  StereoCalibration c = rig_calibration();
  c.Q = cv::Mat();
  EXPECT_FALSE(StereoRectifier::create(c, {640, 480}).ok());
  StereoRectifier empty;
  cv::Mat a(480, 640, CV_8U, cv::Scalar(0)), b = a.clone(), oa, ob;
  EXPECT_FALSE(empty.rectify(a, b, oa, ob).ok());  // not ready: an error, not a pass-through
}

TEST(StereoRectifier, RejectsFramesOfTheWrongSize) {
  auto r = StereoRectifier::create(rig_calibration(), {640, 480});
  ASSERT_TRUE(r.ok()) << r.error();
  cv::Mat small(240, 320, CV_8U, cv::Scalar(0)), ok(480, 640, CV_8U, cv::Scalar(0)), oa, ob;
  auto st = r->rectify(ok, small, oa, ob);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().find("right image is 320x240"), std::string::npos) << st.error();
  EXPECT_FALSE(r->rectify(ok, ok, ok, ob).ok());  // in place
}

TEST(StereoRectifier, ReusesTheOutputBuffersGreyAndBgr) {
  auto r = StereoRectifier::create(rig_calibration(), {640, 480});
  ASSERT_TRUE(r.ok());
  for (int type : {CV_8UC1, CV_8UC3}) {
    cv::Mat l(480, 640, type, cv::Scalar::all(100)), rr(480, 640, type, cv::Scalar::all(50)), ol, orr;
    ASSERT_TRUE(r->rectify(l, rr, ol, orr).ok());
    EXPECT_EQ(ol.type(), type);
    EXPECT_EQ(ol.size(), cv::Size(640, 480));
    const uchar* pl = ol.data;
    const uchar* pr = orr.data;
    for (int k = 0; k < 3; ++k) ASSERT_TRUE(r->rectify(l, rr, ol, orr).ok());
    EXPECT_EQ(ol.data, pl);  // same buffer: nothing allocated per frame
    EXPECT_EQ(orr.data, pr);
    // alpha = 0: the centre of the rectified image comes from inside the source.
    EXPECT_EQ(ol.at<uchar>(240, 320 * ol.channels()), 100);
  }
}

TEST(StereoRectifier, MapsAgreeWithPointRectification) {
  // A bright dot rendered in the raw left image lands where rectify_points says.
  StereoCalibration c = rig_calibration();
  auto r = StereoRectifier::create(c, {640, 480});
  ASSERT_TRUE(r.ok());
  for (cv::Point2f raw : {cv::Point2f(320, 240), cv::Point2f(150, 120), cv::Point2f(480, 380)}) {
    cv::Mat img(480, 640, CV_32F, cv::Scalar(0));
    cv::circle(img, cv::Point(cvRound(raw.x * 16), cvRound(raw.y * 16)), 3 * 16, cv::Scalar(1), cv::FILLED,
               cv::LINE_AA, 4);
    cv::Mat other = img.clone(), out, out2;
    ASSERT_TRUE(r->rectify(img, other, out, out2).ok());
    const cv::Moments m = cv::moments(out);
    const cv::Point2f centroid(static_cast<float>(m.m10 / m.m00), static_cast<float>(m.m01 / m.m00));
    const cv::Moments m0 = cv::moments(img);  // the drawn dot's own centroid (drawing has its own bias)
    const cv::Point2f raw_centroid(static_cast<float>(m0.m10 / m0.m00), static_cast<float>(m0.m01 / m0.m00));
    const auto expected = r->rectify_points(0, {raw_centroid});
    ASSERT_EQ(expected.size(), 1u);
    // 0.1 px: a 6 px dot is near-linear under the local warp; the maps are quantised to 1/32 px.
    EXPECT_LT(cv::norm(centroid - expected[0]), 0.1) << raw;
  }
}

}  // namespace
}  // namespace palpation::tracking
