// The instrument's colour mask: grey steel against red-orange tissue.
#include "tracking/foreground_mask.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <random>

namespace palpation::tracking {
namespace {

// 128 px patch: mottled tissue (B, G, R around 90, 120, 190) and a grey bar with dark grooves
// from column 40 to the right edge through the centre (the jaw), noise on everything.
cv::Mat scene(bool with_bar, cv::Vec3b tissue = {90, 120, 190}) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 3.0), mottle(0.0, 12.0);
  cv::Mat p(128, 128, CV_8UC3);
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      const double m = mottle(rng) * 0.3;
      for (int c = 0; c < 3; ++c) p.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(tissue[c] + m + noise(rng));
    }
  if (with_bar)
    for (int y = 50; y < 78; ++y)
      for (int x = 40; x < 128; ++x) {
        const int v = (x % 8 < 2) ? 90 : 170;  // serration grooves
        for (int c = 0; c < 3; ++c) p.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>(v + noise(rng));
      }
  return p;
}

TEST(ToolColourMask, MarksTheGreyInstrumentNotTheTissue) {
  const ToolColourMask m = tool_colour_mask(scene(true));
  ASSERT_TRUE(m.trusted);
  EXPECT_NEAR(m.fraction, (28.0 * 56) / (64.0 * 64), 0.03);  // the bar (rows 50-77, columns 40-95) in the inner 64 x 64 (32-95)
  // Inside the bar (grooves included), and its outline kept by the grow.
  EXPECT_GT(m.mask.at<float>(64, 64), 0.95f);
  EXPECT_GT(m.mask.at<float>(64, 80), 0.95f);  // on a groove
  EXPECT_GT(m.mask.at<float>(49, 64), 0.5f);   // one pixel outside the bar's edge
  // Tissue away from the bar.
  EXPECT_LT(m.mask.at<float>(20, 64), 0.05f);
  EXPECT_LT(m.mask.at<float>(64, 20), 0.05f);
}

TEST(ToolColourMask, NotTrustedOffTheInstrumentOrWithoutBackground) {
  // The click on tissue: not an instrument.
  cv::Mat tissue_only = scene(false);
  EXPECT_FALSE(tool_colour_mask(tissue_only).trusted);
  // A grey scene (e.g. a grey plate behind the jaw): nothing to mask out.
  const cv::Mat grey = scene(true, {128, 128, 128});
  const ToolColourMask g = tool_colour_mask(grey);
  EXPECT_FALSE(g.trusted);
  // Untrusted masks are all ones, never a partial guess.
  double lo = 0.0;
  cv::minMaxLoc(g.mask, &lo);
  EXPECT_EQ(lo, 1.0);
}

}  // namespace
}  // namespace palpation::tracking
