#include <stiffness/contact_model.h>
#include <stiffness/smoothing.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

using namespace palpation::stiffness;

namespace {
// A loading phase x = A (1 - cos(pi t / T)) / 2 after `pre` samples of approach at x < 0.
struct Loading {
  std::vector<double> t, x, v, f;
};
Loading make(double k, double n, double lambda, double amp, double offset, double noise, unsigned seed) {
  Loading l;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, noise);
  const double T = 1.0, dt = 0.002;
  for (double t = -0.1; t <= T; t += dt) {
    double x = t < 0 ? 5.0 * t : amp * 0.5 * (1 - std::cos(M_PI * t / T));
    double v = t < 0 ? 5.0 : amp * 0.5 * M_PI / T * std::sin(M_PI * t / T);
    l.t.push_back(t);
    l.x.push_back(x + offset);  // measured displacement: contact at `offset`
    l.v.push_back(v);
    l.f.push_back(hunt_crossley_force(k, n, lambda, x, v) + g(rng));
  }
  return l;
}
}  // namespace

TEST(HuntCrossley, ModelIsZeroOutOfContactAndFollowsEq219) {
  EXPECT_EQ(hunt_crossley_force(1, 1.5, 0.1, -0.5, 3), 0.0);
  EXPECT_NEAR(hunt_crossley_force(0.5, 1.5, 0.1, 4.0, 2.0), 0.5 * 8 + 0.1 * 8 * 2, 1e-12);
}

TEST(HuntCrossley, RecoversParametersAndContactWithoutNoise) {
  const auto l = make(0.72, 1.5, 0.036, 5.0, 0.4, 0.0, 1);
  const auto fit = fit_hunt_crossley(l.x, l.v, l.f);
  ASSERT_TRUE(fit.ok()) << to_string(fit.status);
  EXPECT_NEAR(fit.k, 0.72, 0.72 * 0.01);
  EXPECT_NEAR(fit.n, 1.5, 0.01);
  EXPECT_NEAR(fit.lambda, 0.036, 0.036 * 0.02);
  EXPECT_NEAR(fit.contact_offset_mm, 0.4, 0.01);
  EXPECT_LT(fit.rmse_n, 1e-3);
}

TEST(HuntCrossley, WithForceNoiseErrorsStayWithinTheirStandardErrors) {
  const auto l = make(0.25, 1.5, 0.0125, 9.0, 0.0, 0.05, 2);
  const auto fit = fit_hunt_crossley(l.x, l.v, l.f);
  ASSERT_TRUE(fit.ok());
  EXPECT_NEAR(fit.rmse_n, 0.05, 0.01);
  EXPECT_GT(fit.se_k, 0.0);
  EXPECT_LT(std::abs(fit.k - 0.25), 4 * fit.se_k + 1e-6);
  EXPECT_LT(std::abs(fit.n - 1.5), 4 * fit.se_n + 1e-6);
  EXPECT_LT(std::abs(fit.k - 0.25) / 0.25, 0.15);
}

TEST(HuntCrossley, TooFewOrBadSamplesAreReportedNotFitted) {
  EXPECT_EQ(fit_hunt_crossley({1, 2}, {1, 1}, {1, 2}).status, FitStatus::TooFewSamples);
  std::vector<double> x(20, 1.0), v(20, 0.0), f(20, 1.0);
  f[3] = std::nan("");
  EXPECT_EQ(fit_hunt_crossley(x, v, f).status, FitStatus::Degenerate);
}

TEST(KelvinVoigt, RecoversLinearSpringAndDamper) {
  std::vector<double> x, v, f;
  for (int i = 0; i < 200; ++i) {
    const double t = i * 0.005;
    x.push_back(3 * t * t);
    v.push_back(6 * t);
    f.push_back(1.3 * x.back() + 0.2 * v.back());
  }
  const auto kv = fit_kelvin_voigt(x, v, f);
  ASSERT_TRUE(kv.ok());
  EXPECT_NEAR(kv.k, 1.3, 1e-9);
  EXPECT_NEAR(kv.b, 0.2, 1e-9);
}

TEST(Smoothing, DerivativeOfAQuadraticIsExactOnUnevenTimes) {
  std::vector<double> t, y;
  double tt = 0;
  for (int i = 0; i < 100; ++i) {
    tt += 0.001 + 0.001 * (i % 3);
    t.push_back(tt);
    y.push_back(2 * tt * tt - tt);
  }
  const auto s = smooth_local_polynomial(t, y, {0.01, 2});
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_NEAR(s.value[i], y[i], 1e-9);
    EXPECT_NEAR(s.derivative[i], 4 * t[i] - 1, 1e-6);
  }
}

TEST(Smoothing, RobustNoiseSigmaIgnoresASlowRamp) {
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0, 0.05);
  std::vector<double> y;
  for (int i = 0; i < 5000; ++i) y.push_back(0.001 * i + g(rng));
  EXPECT_NEAR(robust_noise_sigma(y), 0.05, 0.005);
}

// The bracketed selection of long vectors must give exactly what a plain selection gives,
// whatever the data: noise, sorted and reversed runs, heavy ties, a step, outliers.
TEST(Smoothing, MedianAndQuantileOfLongVectorsAreExact) {
  auto plain_kth = [](std::vector<double> v, std::size_t k) {
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return v[k];
  };
  auto plain_median = [&](const std::vector<double>& v) {
    const std::size_t m = v.size() / 2;
    return v.size() % 2 ? plain_kth(v, m) : 0.5 * (plain_kth(v, m - 1) + plain_kth(v, m));
  };
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 1);
  std::vector<std::vector<double>> cases;
  for (std::size_t n : {8191u, 8192u, 8193u, 60001u, 60000u}) {
    std::vector<double> noise(n), sorted(n), reversed(n), ties(n), step(n), outliers(n);
    for (std::size_t i = 0; i < n; ++i) {
      noise[i] = 0.3 + 0.05 * g(rng);
      sorted[i] = static_cast<double>(i) * 1e-3;
      reversed[i] = -sorted[i];
      ties[i] = static_cast<double>(rng() % 3);
      step[i] = i < n / 2 ? 0.0 : 8.0 + 0.01 * g(rng);
      outliers[i] = i % 2048 == 0 ? 1e6 : g(rng);  // every strided sample is an outlier
    }
    cases.insert(cases.end(), {noise, sorted, reversed, ties, step, outliers});
  }
  for (const auto& v : cases) {
    EXPECT_EQ(median(v), plain_median(v)) << v.size();
    for (std::size_t k : {std::size_t{0}, v.size() / 10, v.size() / 2, v.size() - 1})
      EXPECT_EQ(quantile_value(v, k), plain_kth(v, k)) << v.size() << " k " << k;
  }
  EXPECT_TRUE(std::isnan(quantile_value({1.0, 2.0}, 2)));
  EXPECT_TRUE(std::isnan(median({})));
}
