#include <tracking/instrument_end.h>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>

namespace palpation::tracking {
namespace {

// A jaw 20 px wide with a rounded end at `end`, running off the patch along `dir`.
cv::Mat jaw_mask(cv::Size size, cv::Point2d end, double angle_deg) {
  cv::Mat m = cv::Mat::zeros(size, CV_32F);
  const cv::Point2d dir(std::cos(angle_deg * CV_PI / 180.0), std::sin(angle_deg * CV_PI / 180.0));
  const cv::Point2d centre = end + 10.0 * dir;  // the end's half-disc centre
  const cv::Point2d far = centre + 400.0 * dir;
  cv::line(m, cv::Point(cvRound(centre.x), cvRound(centre.y)), cv::Point(cvRound(far.x), cvRound(far.y)), cv::Scalar(1.0),
           20);
  cv::circle(m, cv::Point(cvRound(centre.x), cvRound(centre.y)), 10, cv::Scalar(1.0), -1);
  cv::GaussianBlur(m, m, cv::Size(0, 0), 1.5);
  return m;
}

TEST(InstrumentEnd, IsTheRoundedEndOfAJawThatRunsOffThePatch) {
  for (double angle : {0.0, 30.0, 90.0, 160.0, -120.0}) {
    const cv::Point2d end(50.0, 60.0);
    const auto e = instrument_end_in_mask(jaw_mask(cv::Size(128, 128), end, angle), 6.0);
    ASSERT_TRUE(e.has_value()) << angle;
    EXPECT_LT(cv::norm(*e - end), 1.5) << angle << " deg: " << e->x << ", " << e->y;
  }
}

TEST(InstrumentEnd, NoneWhenTheInstrumentCrossesThePatchOrIsAbsent) {
  // The end lies outside the patch: both extremes are on its border.
  EXPECT_FALSE(instrument_end_in_mask(jaw_mask(cv::Size(128, 128), cv::Point2d(-40.0, 64.0), 0.0), 6.0).has_value());
  // Nearer the border than the margin: no end inside either.
  EXPECT_FALSE(instrument_end_in_mask(jaw_mask(cv::Size(128, 128), cv::Point2d(3.0, 64.0), 0.0), 6.0).has_value());
  EXPECT_FALSE(instrument_end_in_mask(cv::Mat::zeros(128, 128, CV_32F), 6.0).has_value());
  // A blob wholly inside: two ends, none to tell apart.
  cv::Mat blob = cv::Mat::zeros(128, 128, CV_32F);
  cv::ellipse(blob, cv::Point(64, 64), cv::Size(30, 10), 20.0, 0.0, 360.0, cv::Scalar(1.0), -1);
  EXPECT_FALSE(instrument_end_in_mask(blob, 6.0).has_value());
}

}  // namespace
}  // namespace palpation::tracking
