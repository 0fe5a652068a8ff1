// Strain (eq. 3.18), swing, scan-line pairs, damping map; Welch PSD and its peaks.
#include <core/numbers.h>
#include <surface/motion_analysis.h>
#include <surface/strain.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace palpation::surface;

namespace {
using palpation::numbers::kPi;
}

TEST(Strain, Eq318RelativeToTheFirstTrackedFrame) {
  std::vector<cv::Point2d> a = {{NAN, NAN}, {0, 0}, {0, 0}, {0, 0}};
  std::vector<cv::Point2d> b = {{5, 0}, {10, 0}, {11, 0}, {9, 0}};
  const auto e = lateral_strain(a, b);
  EXPECT_TRUE(std::isnan(e[0]));
  EXPECT_NEAR(e[1], 0.0, 1e-12);
  EXPECT_NEAR(e[2], 0.1, 1e-12);
  EXPECT_NEAR(e[3], -0.1, 1e-12);
  const StrainSwing s = strain_swing(e);
  EXPECT_EQ(s.samples, 3);
  EXPECT_NEAR(s.peak_to_peak, 0.2, 1e-12);
  EXPECT_NEAR(s.std_dev, std::sqrt(0.02 / 3), 1e-12);
}

TEST(Strain, PairsParsedAndBadPairsRefused) {
  auto p = parse_pairs("0-1,2-3", 4);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ((*p)[1].a, 2);
  EXPECT_EQ((*p)[1].b, 3);
  auto self = parse_pairs("0-1,2-2", 4);
  ASSERT_FALSE(self.ok());
  EXPECT_NE(self.error().find("itself"), std::string::npos) << self.error();
  EXPECT_FALSE(parse_pairs("0-4", 4).ok());
  EXPECT_FALSE(parse_pairs("0-1,1-0", 4).ok());
  EXPECT_FALSE(parse_pairs("0:1", 4).ok());
  EXPECT_FALSE(parse_pairs("", 4).ok());
}

TEST(Strain, ScanLayoutPairsNeighboursInFourDirections) {
  const ScanLayout l = scan_layout(cv::Rect2d(0, 0, 150, 100), ScanOptions{50.0, {0, 90, 45, 135}});
  ASSERT_EQ(l.points.size(), 6u);  // 3 x 2 lattice
  // rows: 2 x 2, columns: 3 x 1, diagonals: 2 + 2
  EXPECT_EQ(l.pairs.size(), 4u + 3u + 2u + 2u);
  for (const auto& p : l.pairs) EXPECT_LT(cv::norm(l.points[p.a] - l.points[p.b]), 71.0);
}

TEST(Strain, DampingMapFindsTheStiffPatch) {
  // Lattice over 300x300; pairs whose midpoint is in the square [100,200]^2 stretch a third.
  const cv::Rect2d region(0, 0, 300, 300);
  const ScanLayout l = scan_layout(region, ScanOptions{30.0, {0, 90, 45, 135}});
  std::vector<StrainSwing> sw;
  std::vector<cv::Point2d> mid;
  for (std::size_t i = 0; i < l.pairs.size(); ++i) {
    const cv::Point2d m = (l.points[l.pairs[i].a] + l.points[l.pairs[i].b]) * 0.5;
    const bool in = m.x > 100 && m.x < 200 && m.y > 100 && m.y < 200;
    const double wobble = 0.004 * std::sin(static_cast<double>(i));
    sw.push_back(StrainSwing{(in ? 0.02 : 0.06) + wobble, 0.01, 100});
    mid.push_back(m);
  }
  const auto ranked = rank_pairs(l.pairs, sw, mid);
  const DampingMap map = damping_map(region, ranked, DampingMapOptions{4.0, 25.0, 0.5, 0.2});
  ASSERT_TRUE(map.stiff.found) << map.stiff.reason;
  EXPECT_NEAR(map.stiff.centre_px.x, 150, 15);
  EXPECT_NEAR(map.stiff.centre_px.y, 150, 15);
  EXPECT_GT(map.stiff.confidence, 0.95);
  // A uniform surface: no contrast, no region.
  for (auto& s : sw) s.peak_to_peak = 0.06 + 0.002 * std::cos(s.peak_to_peak * 1000);
  const DampingMap flat = damping_map(region, rank_pairs(l.pairs, sw, mid));
  EXPECT_FALSE(flat.stiff.found);
  EXPECT_NE(flat.stiff.reason.find("no stiffness contrast"), std::string::npos);
}

TEST(Psd, WelchFindsTheTonesAndSplitsTheBands) {
  const double fs = 30.0;
  std::vector<double> x;
  for (int k = 0; k < 20 * 30; ++k) {
    const double t = k / fs;
    x.push_back(10 * std::sin(2 * kPi * 0.27 * t) + 2.5 * std::sin(2 * kPi * 0.54 * t + 1) +
                2 * std::sin(2 * kPi * 1.63 * t));
  }
  x[100] = NAN;  // a lost frame
  auto s = welch_psd(x, fs);
  ASSERT_TRUE(s.ok()) << s.error();
  const auto peaks = dominant_peaks(*s);
  ASSERT_GE(peaks.size(), 3u);
  EXPECT_NEAR(peaks[0].frequency_hz, 0.27, 0.01);
  const MotionComponents c = split_components(*s, peaks);
  ASSERT_GE(c.respiratory.size(), 2u);
  ASSERT_GE(c.cardiac.size(), 1u);
  EXPECT_NEAR(c.cardiac[0].frequency_hz, 1.63, 0.01);
  EXPECT_GT(c.respiratory_power, c.cardiac_power);
  // Parseval: the band powers add up to the signal's variance (about 50 + 3.1 + 2).
  EXPECT_NEAR(c.respiratory_power + c.cardiac_power, 55.1, 55.1 * 0.15);
  EXPECT_FALSE(welch_psd({1, 2, 3}, fs).ok());
}
