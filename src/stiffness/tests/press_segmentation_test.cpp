#include "synthetic_palpation.h"

#include <stiffness/press_segmentation.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace palpation::stiffness;
namespace syn = palpation::stiffness::synthetic;

TEST(Segmentation, FlatLogHasNoPressesAndSaysSo) {
  PalpationLog l;
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0, 0.05);
  for (int i = 0; i < 2000; ++i) {
    l.time_s.push_back(i * 0.001);
    l.force_n.push_back(0.4 + g(rng));
    l.tool_mm.emplace_back(0, 0, 50);
    l.image_px.emplace_back(320, 240);
  }
  auto s = segment_presses(l);
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->presses.empty());
  ASSERT_EQ(s->warnings.size(), 1u);
  EXPECT_NE(s->warnings[0].find("no presses found"), std::string::npos);
  EXPECT_NEAR(s->baseline_n, 0.4, 0.01);
  EXPECT_NEAR(s->noise_sigma_n, 0.05, 0.005);
}

TEST(Segmentation, RejectsUnsortedInputInsteadOfGuessing) {
  PalpationLog l;
  for (int i = 0; i < 20; ++i) {
    l.time_s.push_back(i == 5 ? 0.0 : i * 0.01);
    l.force_n.push_back(0);
    l.tool_mm.emplace_back(0, 0, 0);
    l.image_px.emplace_back(0, 0);
  }
  EXPECT_FALSE(segment_presses(l).ok());
}

TEST(Segmentation, TaresABaselineOffsetAndFindsEveryPress) {
  syn::Options o;
  o.cols = 4;
  o.rows = 2;
  o.baseline_n = 1.7;
  const auto s = syn::generate(o);
  auto seg = segment_presses(s.log);
  ASSERT_TRUE(seg.ok());
  ASSERT_EQ(seg->presses.size(), 8u);
  EXPECT_NEAR(seg->baseline_n, 1.7, 0.02);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_NEAR(seg->presses[i].peak_force_n, s.presses[i].peak_force_n, 0.1);
    // The force onset lags the touch (F ~ x^1.5 is within the noise at first); the analysis
    // places the contact by the fit. The onset is never before the touch.
    EXPECT_GE(seg->presses[i].t_contact_s, s.presses[i].t_contact_s - 0.01);
    EXPECT_LE(seg->presses[i].t_contact_s, s.presses[i].t_contact_s + 0.3);
    EXPECT_EQ(seg->presses[i].flags, kPressOk) << i << " " << press_flags_to_string(seg->presses[i].flags);
  }
}

TEST(Segmentation, FlagsWeakTooHardTooSoftAndDoublePresses) {
  syn::Options o;
  o.cols = 5;
  o.rows = 1;
  o.peak_override_n = {2.5, 11.0, 5.5, std::nan(""), std::nan("")};
  o.double_press_index = 3;
  const auto s = syn::generate(o);
  auto seg = segment_presses(s.log);
  ASSERT_TRUE(seg.ok());
  ASSERT_EQ(seg->presses.size(), 5u);
  EXPECT_TRUE(seg->presses[0].flags & kPressWeak);
  EXPECT_TRUE(press_rejected(seg->presses[0].flags));
  EXPECT_TRUE(seg->presses[1].flags & kPressTooHard);
  EXPECT_TRUE(seg->presses[2].flags & kPressTooSoft);
  EXPECT_FALSE(press_rejected(seg->presses[2].flags));
  EXPECT_TRUE(seg->presses[3].flags & kPressDouble);
  EXPECT_EQ(seg->presses[4].flags, kPressOk);
  EXPECT_EQ(press_flags_to_string(kPressTooSoft | kPressDouble), "double_press|too_soft");
}

// Synthetic presses in one row of `cols`.
syn::Options one_row(int cols) {
  syn::Options o;
  o.cols = cols;
  o.rows = 1;
  return o;
}

// The presses of a log (none, and a failure, when it cannot be segmented).
std::vector<PressEvent> presses_of(const PalpationLog& log, const SegmentationOptions& o = {}) {
  auto seg = segment_presses(log, o);
  EXPECT_TRUE(seg.ok()) << (seg.ok() ? "" : seg.error());
  return seg.ok() ? seg->presses : std::vector<PressEvent>{};
}

// Fast unloading of viscous tissue: the force drops to zero before the tool is out, then comes
// back for a moment (0.13-0.47 s after the release on the variable-operator bench, <= 0.2 N).
// That is the press's tail, not a weak press of its own; a weak contact later still is one.
TEST(Segmentation, AReTouchAfterTheReleaseIsNotAPress) {
  const auto s = syn::generate(one_row(3));
  const auto clean = presses_of(s.log);
  ASSERT_EQ(clean.size(), 3u);
  PalpationLog log = s.log;
  for (int k = 0; k < 2; ++k) log = syn::with_force_bump(log, clean[static_cast<std::size_t>(k)].t_release_s + 0.25, 0.5, 0.12);
  const auto seg = presses_of(log);
  ASSERT_EQ(seg.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(seg[i].index, static_cast<int>(i) + 1);
    EXPECT_EQ(seg[i].flags, kPressOk) << i << " " << press_flags_to_string(seg[i].flags);
    EXPECT_NEAR(seg[i].t_release_s, clean[i].t_release_s, 0.01);
  }
  // Without the rule each bump is a weak press of its own.
  SegmentationOptions no_rule;
  no_rule.retouch_window_s = 0.0;
  const auto plain = presses_of(log, no_rule);
  ASSERT_EQ(plain.size(), 5u);
  EXPECT_TRUE(plain[1].flags & kPressWeak);
  EXPECT_TRUE(plain[3].flags & kPressWeak);
  // A weak contact beyond the window is still reported, and so is a strong one inside it.
  const PalpationLog late = syn::with_force_bump(s.log, clean[0].t_release_s + 0.9, 0.5, 0.12);
  const auto seg_late = presses_of(late);
  ASSERT_EQ(seg_late.size(), 4u);
  EXPECT_TRUE(seg_late[1].flags & kPressWeak);
  const PalpationLog strong = syn::with_force_bump(s.log, clean[0].t_release_s + 0.25, 2.0, 0.3);
  const auto seg_strong = presses_of(strong);
  ASSERT_EQ(seg_strong.size(), 4u);
  EXPECT_TRUE(seg_strong[1].flags & kPressWeak);
}

// A single-sample excursion (noise far in the tail, an interrogator glitch) is not a contact.
TEST(Segmentation, ASpikeOfOneSampleIsNotAPress) {
  const auto s = syn::generate(one_row(2));
  const auto clean = presses_of(s.log);
  ASSERT_EQ(clean.size(), 2u);
  PalpationLog log = s.log;
  const double t_spike = s.log.time_s.back() - 0.2;  // in the rest after the last press
  std::size_t i = 0;
  while (log.time_s[i] < t_spike) ++i;
  log.force_n[i] += 1.0;
  const auto seg = presses_of(log);
  ASSERT_EQ(seg.size(), 2u);
  EXPECT_EQ(seg[1].flags, kPressOk);
  SegmentationOptions no_rule;
  no_rule.min_contact_s = 0.0;
  const auto plain = presses_of(log, no_rule);
  ASSERT_EQ(plain.size(), 3u);
  EXPECT_TRUE(plain[2].flags & kPressWeak);
}

TEST(Segmentation, PressCutByTheEndOfTheLogIsTruncated) {
  auto s = syn::generate(one_row(2));
  // cut the log in the middle of the second press's loading
  const double cut = s.presses[1].t_contact_s + 0.5;
  PalpationLog l;
  for (std::size_t i = 0; i < s.log.size() && s.log.time_s[i] < cut; ++i) {
    l.time_s.push_back(s.log.time_s[i]);
    l.force_n.push_back(s.log.force_n[i]);
    l.tool_mm.push_back(s.log.tool_mm[i]);
    l.image_px.push_back(s.log.image_px[i]);
  }
  auto seg = segment_presses(l);
  ASSERT_TRUE(seg.ok());
  ASSERT_EQ(seg->presses.size(), 2u);
  EXPECT_FALSE(seg->presses[0].flags & kPressTruncated);
  EXPECT_TRUE(seg->presses[1].flags & kPressTruncated);
}

TEST(Segmentation, PressingDirectionIsThePlaneNormalNotTheCameraAxis) {
  syn::Options o;
  o.cols = 3;
  o.rows = 1;
  o.plane_tilt_deg = 40;
  const auto s = syn::generate(o);
  auto seg = segment_presses(s.log);
  ASSERT_TRUE(seg.ok());
  for (const auto& p : seg->presses) {
    EXPECT_GT(p.direction.dot(s.normal_in), std::cos(2.0 * CV_PI / 180));
    EXPECT_LT(p.direction.dot(cv::Vec3d(0, 0, 1)), std::cos(35.0 * CV_PI / 180));
  }
}
