// Similarity alignment against known transforms of real texture (Middlebury cones).
#include "tracking/template_alignment.h"
#include "tracking_test_texture.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <random>

namespace palpation::tracking {
namespace {

using test::transformed;

// Reference patch (128 px) centred on `c` of `img`.
cv::Mat reference_at(const cv::Mat& img, cv::Point2d c) {
  cv::Mat p;
  cv::getRectSubPix(img, cv::Size(128, 128), cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)), p, CV_32F);
  return p;
}

TEST(TemplateAlignment, RecoversKnownSimilaritiesOfRealTexture) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Point2d c(225.0, 190.0);
  TemplateAligner aligner;
  aligner.set_reference(reference_at(img, c));
  ASSERT_TRUE(aligner.has_reference());
  const struct {
    double s, rot, dx, dy;
  } cases[] = {{1.0, 0.0, 0.37, -0.21}, {1.12, 8.0, -1.3, 0.8}, {0.85, -12.0, 2.1, 1.6}, {1.25, 25.0, 0.5, 0.5}};
  for (const auto& k : cases) {
    const cv::Mat moved = transformed(img, c, k.s, k.rot, {k.dx, k.dy});
    // Start off by about what NCC + Fourier-Mellin leave: 0.6 px, 2 %, 1.5 degrees.
    Similarity start{c + cv::Point2d(k.dx + 0.6, k.dy - 0.4), k.s * 1.02, k.rot - 1.5};
    const AlignmentResult r = aligner.align(moved, start);
    ASSERT_TRUE(r.usable()) << to_string(r.status) << " for s " << k.s << " rot " << k.rot;
    EXPECT_NEAR(r.transform.centre.x, c.x + k.dx, 0.02) << "s " << k.s << " rot " << k.rot;
    EXPECT_NEAR(r.transform.centre.y, c.y + k.dy, 0.02) << "s " << k.s << " rot " << k.rot;
    EXPECT_NEAR(r.transform.scale / k.s, 1.0, 0.002);
    EXPECT_NEAR(r.transform.rotation_deg, k.rot, 0.1);
    EXPECT_GT(r.zncc, 0.98);
  }
}

TEST(TemplateAlignment, GainOffsetAndNoiseDoNotBiasTheShift) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Point2d c(300.0, 250.0);
  TemplateAligner aligner;
  aligner.set_reference(reference_at(img, c));
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 2.0);
  double e2 = 0.0;
  for (int i = 0; i < 10; ++i) {
    const cv::Point2d shift(0.1 * i - 0.45, 0.37 - 0.07 * i);
    cv::Mat moved = transformed(img, c, 1.0, 3.0, shift);
    cv::Mat f;
    moved.convertTo(f, CV_32F, 0.8, 20.0);  // darker, lifted
    for (auto it = f.begin<float>(); it != f.end<float>(); ++it) *it += static_cast<float>(noise(rng));
    f.convertTo(moved, CV_8U);
    const AlignmentResult r = aligner.align(moved, Similarity{c + shift, 1.0, 3.0});
    ASSERT_TRUE(r.usable());
    e2 += std::pow(r.transform.centre.x - c.x - shift.x, 2) + std::pow(r.transform.centre.y - c.y - shift.y, 2);
  }
  EXPECT_LT(std::sqrt(e2 / 10), 0.03);
}

// A foreground disc that moves over a background that does not: with the disc's mask the
// alignment follows the disc, without it the static background pulls it back.
TEST(TemplateAlignment, MaskMakesItFollowTheForegroundNotTheBackground) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Point2d c(225.0, 190.0);
  const cv::Point2d fg_src(330.0, 120.0);  // the foreground's texture comes from elsewhere
  auto compose = [&](cv::Point2d fg_centre) {
    cv::Mat scene = img.clone();
    cv::Mat fg;
    cv::getRectSubPix(img, cv::Size(60, 60), cv::Point2f(static_cast<float>(fg_src.x), static_cast<float>(fg_src.y)), fg);
    cv::Mat m = cv::Mat::zeros(60, 60, CV_8U);
    cv::circle(m, {30, 30}, 24, cv::Scalar(255), -1);
    // Integer placement plus a Lanczos subpixel shift of the whole foreground.
    cv::Mat shifted, mshift;
    const cv::Point ip(static_cast<int>(std::floor(fg_centre.x)) - 30, static_cast<int>(std::floor(fg_centre.y)) - 30);
    const cv::Point2d frac(fg_centre.x - std::floor(fg_centre.x), fg_centre.y - std::floor(fg_centre.y));
    cv::Matx23d t(1, 0, frac.x, 0, 1, frac.y);
    cv::warpAffine(fg, shifted, t, fg.size(), cv::INTER_LANCZOS4, cv::BORDER_REFLECT);
    cv::warpAffine(m, mshift, t, m.size(), cv::INTER_LINEAR);
    for (int y = 0; y < 60; ++y)
      for (int x = 0; x < 60; ++x) {
        const double a = mshift.at<uchar>(y, x) / 255.0;
        uchar& s = scene.at<uchar>(ip.y + y, ip.x + x);
        s = cv::saturate_cast<uchar>(a * shifted.at<uchar>(y, x) + (1 - a) * s);
      }
    return scene;
  };
  const cv::Mat first = compose(c);
  cv::Mat mask = cv::Mat::zeros(128, 128, CV_32F);
  cv::circle(mask, {64, 64}, 20, cv::Scalar(1.0), -1);  // well inside the disc (radius 24)
  const cv::Point2d move(2.3, -1.4);
  const cv::Mat second = compose(c + move);
  TemplateAligner masked, plain;
  masked.set_reference(reference_at(first, c), mask);
  plain.set_reference(reference_at(first, c));
  const AlignmentResult rm = masked.align(second, Similarity{c + cv::Point2d(2, -1), 1.0, 0.0});
  const AlignmentResult rp = plain.align(second, Similarity{c + cv::Point2d(2, -1), 1.0, 0.0});
  ASSERT_TRUE(rm.usable()) << to_string(rm.status);
  EXPECT_NEAR(rm.transform.centre.x, c.x + move.x, 0.05);
  EXPECT_NEAR(rm.transform.centre.y, c.y + move.y, 0.05);
  // Unmasked, two thirds of the template is static background: it ends far from the disc's motion.
  if (rp.usable()) {
    EXPECT_GT(std::hypot(rp.transform.centre.x - c.x - move.x, rp.transform.centre.y - c.y - move.y), 0.3);
  }
}

TEST(TemplateAlignment, RefusesWhatItCannotAlign) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  TemplateAligner aligner;
  // Flat reference: no gradients, no reference.
  aligner.set_reference(cv::Mat(128, 128, CV_32F, cv::Scalar(100)));
  EXPECT_FALSE(aligner.has_reference());
  EXPECT_EQ(aligner.align(img, Similarity{{200, 200}, 1, 0}).status, AlignmentStatus::no_reference);
  const cv::Point2d c(225.0, 190.0);
  aligner.set_reference(reference_at(img, c));
  // Too close to the border.
  EXPECT_EQ(aligner.align(img, Similarity{{20, 20}, 1, 0}).status, AlignmentStatus::left_image);
  // Unrelated content: does not correlate, or runs away.
  const cv::Mat flipped = [&] {
    cv::Mat f;
    cv::flip(img, f, -1);
    return f;
  }();
  const AlignmentResult r = aligner.align(flipped, Similarity{c, 1, 0});
  EXPECT_FALSE(r.usable()) << "zncc " << r.zncc;
}


// Foreshortening (a surface tilting out of the image plane) is affine, not a similarity.
TEST(TemplateAlignment, AffineModelFollowsForeshortening) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Point2d c(225.0, 190.0);
  // 12 % shorter along a direction at 30 degrees, turned 5 degrees, shifted.
  const double a = 30.0 * CV_PI / 180.0, k = 0.88;
  const cv::Matx22d rot(std::cos(a), -std::sin(a), std::sin(a), std::cos(a));
  const cv::Matx22d squash = rot * cv::Matx22d(k, 0, 0, 1) * rot.t();
  const double t = -5.0 * CV_PI / 180.0;  // 5 degrees counter-clockwise on screen (y down)
  const cv::Matx22d lin = cv::Matx22d(std::cos(t), -std::sin(t), std::sin(t), std::cos(t)) * squash;
  const cv::Point2d shift(0.8, -0.45);
  const cv::Vec2d off = cv::Vec2d(c.x, c.y) - lin * cv::Vec2d(c.x, c.y);
  cv::Matx23d m(lin(0, 0), lin(0, 1), off[0] + shift.x, lin(1, 0), lin(1, 1), off[1] + shift.y);
  cv::Mat moved;
  cv::warpAffine(img, moved, m, img.size(), cv::INTER_LANCZOS4, cv::BORDER_REFLECT);
  const cv::Mat ref = reference_at(img, c);
  TemplateAlignmentOptions o;
  o.affine = true;
  TemplateAlignmentOptions os;
  os.affine = false;
  TemplateAligner affine(o), similarity(os);
  affine.set_reference(ref);
  similarity.set_reference(ref);
  const Similarity start{c + shift + cv::Point2d(0.5, 0.3), 0.95, 4.0};
  const AlignmentResult ra = affine.align(moved, start);
  ASSERT_TRUE(ra.usable()) << to_string(ra.status);
  EXPECT_NEAR(ra.transform.centre.x, c.x + shift.x, 0.02);
  EXPECT_NEAR(ra.transform.centre.y, c.y + shift.y, 0.02);
  EXPECT_NEAR(ra.transform.scale, std::sqrt(k), 0.002);
  EXPECT_NEAR(ra.transform.rotation_deg, 5.0, 0.2);
  EXPECT_GT(ra.zncc, 0.98);
  // The similarity cannot match as well.
  const AlignmentResult rs = similarity.align(moved, start);
  if (rs.usable()) {
    EXPECT_LT(rs.zncc, ra.zncc);
  }
}


// A foreground square covering most of the template moves over a static background: without
// a mask, the Tukey-weighted fit follows the majority (the foreground), the plain fit is pulled.
TEST(TemplateAlignment, RobustFitFollowsTheMajorityMotionWithoutAMask) {
  PALPATION_REQUIRE_IMAGE(img, "middlebury2003_cones/im2.png");
  const cv::Point2d c(225.0, 190.0);
  const cv::Point2d fg_src(330.0, 120.0);
  auto compose = [&](cv::Point2d shift) {
    cv::Mat scene = img.clone();
    cv::Mat fg;  // 52 x 52 foreground texture, placed centred on c + shift (subpixel by getRectSubPix)
    cv::getRectSubPix(img, cv::Size(52, 52),
                      cv::Point2f(static_cast<float>(fg_src.x - (shift.x - std::floor(shift.x))),
                                  static_cast<float>(fg_src.y - (shift.y - std::floor(shift.y)))),
                      fg);
    const cv::Point tl(static_cast<int>(c.x + std::floor(shift.x)) - 26, static_cast<int>(c.y + std::floor(shift.y)) - 26);
    fg.copyTo(scene(cv::Rect(tl, cv::Size(52, 52))));
    return scene;
  };
  const cv::Mat first = compose({0.0, 0.0});
  const cv::Point2d move(1.4, -0.6);
  const cv::Mat second = compose(move);
  const cv::Mat ref = reference_at(first, c);
  TemplateAlignmentOptions ro;
  ro.robust = true;
  TemplateAligner robust(ro), plain;
  robust.set_reference(ref);
  plain.set_reference(ref);
  const Similarity start{c + cv::Point2d(1.0, -0.3), 1.0, 0.0};
  const AlignmentResult rr = robust.align(second, start);
  const AlignmentResult rp = plain.align(second, start);
  ASSERT_TRUE(rr.usable()) << to_string(rr.status);
  ASSERT_TRUE(rp.usable()) << to_string(rp.status);
  const double err_robust = std::hypot(rr.transform.centre.x - c.x - move.x, rr.transform.centre.y - c.y - move.y);
  const double err_plain = std::hypot(rp.transform.centre.x - c.x - move.x, rp.transform.centre.y - c.y - move.y);
  EXPECT_LT(err_robust, 0.2);  // (the foreground's own edges, half of them on moving background, cost some)
  EXPECT_GT(err_plain, 2.0 * err_robust);
}

}  // namespace
}  // namespace palpation::tracking
