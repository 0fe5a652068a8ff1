// FBG peak finding on synthetic I-MON spectra with known peaks (hal/imon_peaks.h).
#include <hal/imon_peaks.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace palpation::hal::imon {
namespace {

struct ErrorPm {
  double rms = 0.0;
  double max = 0.0;
};

// Error in pm over `n` spectra with the four peaks placed at random subpixel positions.
ErrorPm fit_error_pm(int pixels, PeakMethod method, double noise_counts, int n, std::uint64_t seed) {
  const WavelengthPolynomial poly = example_polynomial(pixels);
  PeakFitOptions o;
  o.method = method;
  SyntheticSpectrumOptions s;
  s.noise_counts = noise_counts;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> offset(-2.5, 2.5);
  ErrorPm e;
  double sum2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const std::array<double, 4> truth{1530.0 + offset(rng), 1540.0 + offset(rng), 1550.0 + offset(rng), 1560.0 + offset(rng)};
    const auto counts = synthetic_spectrum(pixels, poly, truth, s, &rng);
    const PeakFit fit = find_fbg_peaks(counts, poly, o);
    EXPECT_TRUE(fit.ok) << fit.message;
    if (!fit.ok) return ErrorPm{1e9, 1e9};
    for (int i = 0; i < 4; ++i) {
      const double d = (fit.wavelength_nm[i] - truth[i]) * 1e3;
      e.max = std::max(e.max, std::abs(d));
      sum2 += d * d;
    }
  }
  e.rms = std::sqrt(sum2 / (4.0 * n));
  return e;
}

TEST(ImonPolynomial, PixelOfInvertsAt) {
  for (int pixels : {256, 512}) {
    const WavelengthPolynomial p = example_polynomial(pixels);
    ASSERT_TRUE(check_polynomial(p, pixels));
    EXPECT_NEAR(p.at(0), 1510.0, 1e-9);
    EXPECT_GT(p.at(pixels - 1), 1590.0);
    for (double px : {0.0, 17.25, 100.5, pixels - 1.0}) EXPECT_NEAR(p.pixel_of(p.at(px), pixels), px, 1e-7);
    EXPECT_TRUE(std::isnan(p.pixel_of(1400.0, pixels)));
    EXPECT_TRUE(std::isnan(p.pixel_of(std::nan(""), pixels)));
  }
  WavelengthPolynomial bad;
  bad.c = {1600.0, -0.1, 0, 0, 0, 0};  // decreasing
  EXPECT_FALSE(check_polynomial(bad, 512));
  bad.c = {1510.0, std::nan(""), 0, 0, 0, 0};
  EXPECT_FALSE(check_polynomial(bad, 512));
}

// Measured (docs/force.md, bench_imon, 8000 peaks each; 0.5 nm FWHM, 30,000-count peaks): clean
// spectra, Gaussian max 0.024 pm (512 px) / 0.60 pm (256 px), centroid max 0.26 pm / 0.10 pm; at
// 40 counts of noise on 512 px, rms 0.28 pm (Gaussian) / 0.47 pm (centroid). The bounds below
// keep a margin of about 2x over those.
TEST(ImonPeaks, CleanSpectraAreFittedWellWithinAPicometre) {
  EXPECT_LT(fit_error_pm(512, PeakMethod::Gaussian, 0.0, 200, 1).max, 0.1);
  EXPECT_LT(fit_error_pm(256, PeakMethod::Gaussian, 0.0, 200, 2).max, 1.0);
  EXPECT_LT(fit_error_pm(512, PeakMethod::Centroid, 0.0, 200, 3).max, 0.5);
  EXPECT_LT(fit_error_pm(256, PeakMethod::Centroid, 0.0, 200, 3).max, 0.5);
}

TEST(ImonPeaks, NoisySpectraStayNearAPicometre) {
  const ErrorPm g = fit_error_pm(512, PeakMethod::Gaussian, 40.0, 200, 4);
  EXPECT_LT(g.rms, 0.5);
  EXPECT_LT(g.max, 2.5);
  const ErrorPm c = fit_error_pm(512, PeakMethod::Centroid, 40.0, 200, 5);
  EXPECT_LT(c.rms, 0.9);
  EXPECT_LT(c.max, 4.0);
}

TEST(ImonPeaks, LostGratingIsRefusedNotGuessed) {
  const WavelengthPolynomial poly = example_polynomial(512);
  auto counts = synthetic_spectrum(512, poly, {1530.0, 1540.0, std::nan(""), 1560.0}, SyntheticSpectrumOptions{});
  const PeakFit fit = find_fbg_peaks(counts, poly, PeakFitOptions{});
  EXPECT_FALSE(fit.ok);
  EXPECT_NE(fit.message.find("FBG 3: no peak in 1546-1554 nm"), std::string::npos) << fit.message;
  // A flat (dark) spectrum and a too short one.
  EXPECT_FALSE(find_fbg_peaks(std::vector<std::uint16_t>(512, 1000), poly, PeakFitOptions{}).ok);
  EXPECT_FALSE(find_fbg_peaks(std::vector<std::uint16_t>(4, 1000), poly, PeakFitOptions{}).ok);
}

TEST(ImonPeaks, SaturationAndWindowEdgeAreFlagged) {
  const WavelengthPolynomial poly = example_polynomial(512);
  SyntheticSpectrumOptions s;
  s.amplitude_counts = 90000.0;  // clipped at 65535
  auto counts = synthetic_spectrum(512, poly, {1530.0, 1540.0, 1550.0, 1560.0}, s);
  PeakFit fit = find_fbg_peaks(counts, poly, PeakFitOptions{});
  ASSERT_TRUE(fit.ok) << fit.message;
  EXPECT_TRUE(fit.saturated);
  EXPECT_NEAR(fit.wavelength_nm[1], 1540.0, 0.01);  // the flanks still place it
  counts = synthetic_spectrum(512, poly, {1530.0, 1540.0, 1550.0, 1564.05}, SyntheticSpectrumOptions{});
  fit = find_fbg_peaks(counts, poly, PeakFitOptions{});
  ASSERT_TRUE(fit.ok) << fit.message;
  EXPECT_TRUE(fit.at_window_edge);
  EXPECT_FALSE(fit.saturated);
}

TEST(ImonPeaks, WindowOutsideTheSpectrometerIsRefused) {
  PeakFitOptions o;
  o.windows_nm[0] = {1400.0, 1410.0};
  const WavelengthPolynomial poly = example_polynomial(512);
  const PeakFit fit = find_fbg_peaks(std::vector<std::uint16_t>(512, 1000), poly, o);
  EXPECT_FALSE(fit.ok);
  EXPECT_NE(fit.message.find("outside the spectrometer's range"), std::string::npos) << fit.message;
  Status w = check_windows(o, poly, 512);
  ASSERT_FALSE(w);
  EXPECT_NE(w.error().find("FBG 1 window 1400-1410 nm is outside the spectrometer's range"), std::string::npos) << w.error();
  EXPECT_TRUE(check_windows(PeakFitOptions{}, poly, 512));
  EXPECT_TRUE(check_windows(PeakFitOptions{}, example_polynomial(256), 256));
  o = PeakFitOptions{};
  o.windows_nm[3] = {1552.0, 1560.0};  // overlaps FBG 3's 1546-1554
  w = check_windows(o, poly, 512);
  ASSERT_FALSE(w);
  EXPECT_NE(w.error().find("overlaps FBG 3"), std::string::npos) << w.error();
}

}  // namespace
}  // namespace palpation::hal::imon
