#pragma once
// Smoothed value and derivative of a sampled signal by local polynomial regression: a
// Savitzky-Golay filter generalised to uneven timestamps (the force and tracker clocks are
// not a perfect grid), so xdot for the Hunt-Crossley fit is not a noisy finite difference.

#include <vector>

namespace palpation::stiffness {

struct LocalPolynomialOptions {
  double half_window_s = 0.05;  // samples within +/- this of t_i enter the fit at t_i
  int degree = 2;               // 1 or 2 (2 keeps peaks from being flattened)
};

struct SmoothedSignal {
  std::vector<double> value;       // fitted value at each t_i
  std::vector<double> derivative;  // fitted first derivative at each t_i (units per second)
};

// t must be increasing and the same length as y. Windows holding fewer samples than
// degree + 1 widen to the nearest degree + 1 samples.
SmoothedSignal smooth_local_polynomial(const std::vector<double>& t, const std::vector<double>& y,
                                       const LocalPolynomialOptions& options = {});

// Robust noise level of a slowly varying signal from its first differences:
// 1.4826 * MAD(diff) / sqrt(2) (Gaussian white noise assumed). 0 for fewer than 3 samples.
double robust_noise_sigma(const std::vector<double>& y);

double median(std::vector<double> v);  // NaN for an empty vector
double quantile_value(std::vector<double> v, std::size_t k);  // the k-th smallest (0-based); NaN when k >= size

}  // namespace palpation::stiffness
