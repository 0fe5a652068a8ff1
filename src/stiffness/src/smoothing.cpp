#include "stiffness/smoothing.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(m), v.end());
  double hi = v[m];
  if (v.size() % 2) return hi;
  double lo = *std::max_element(v.begin(), v.begin() + static_cast<long>(m));
  return 0.5 * (lo + hi);
}

double robust_noise_sigma(const std::vector<double>& y) {
  if (y.size() < 3) return 0.0;
  std::vector<double> d(y.size() - 1);
  for (std::size_t i = 1; i < y.size(); ++i) d[i - 1] = y[i] - y[i - 1];
  const double med = median(d);
  for (double& x : d) x = std::abs(x - med);
  return 1.4826 * median(d) / std::sqrt(2.0);
}

SmoothedSignal smooth_local_polynomial(const std::vector<double>& t, const std::vector<double>& y,
                                       const LocalPolynomialOptions& options) {
  const std::size_t n = t.size();
  SmoothedSignal out;
  out.value.assign(n, std::nan(""));
  out.derivative.assign(n, std::nan(""));
  const int deg = std::clamp(options.degree, 1, 2);
  const std::size_t need = static_cast<std::size_t>(deg) + 1;
  if (n < need) {
    if (n == 1) { out.value[0] = y[0]; out.derivative[0] = 0.0; }
    if (n == 2) {
      const double s = (y[1] - y[0]) / (t[1] - t[0]);
      out.value = y;
      out.derivative = {s, s};
    }
    return out;
  }
  std::size_t lo = 0, hi = 0;  // window [lo, hi)
  for (std::size_t i = 0; i < n; ++i) {
    while (lo < i && t[i] - t[lo] > options.half_window_s) ++lo;
    if (hi < i + 1) hi = i + 1;
    while (hi < n && t[hi] - t[i] <= options.half_window_s) ++hi;
    std::size_t a = lo, b = hi;
    while (b - a < need) {  // too few samples: widen towards the nearer side
      if (a == 0) ++b;
      else if (b == n) --a;
      else if (t[i] - t[a - 1] < t[b] - t[i]) --a;
      else ++b;
    }
    // Normal equations of y ~ c0 + c1 (t - t_i) + c2 (t - t_i)^2, time scaled by the window
    // so the 3x3 system stays well conditioned.
    const double scale = std::max(options.half_window_s, 1e-9);
    // Power sums (plain scalars: this loop is the hot path of the segmentation).
    double s[5] = {0, 0, 0, 0, 0}, r[3] = {0, 0, 0};
    for (std::size_t j = a; j < b; ++j) {
      const double u = (t[j] - t[i]) / scale, u2 = u * u;
      s[0] += 1; s[1] += u; s[2] += u2; s[3] += u2 * u; s[4] += u2 * u2;
      r[0] += y[j]; r[1] += u * y[j]; r[2] += u2 * y[j];
    }
    if (deg == 1) {
      const double det = s[0] * s[2] - s[1] * s[1];
      out.value[i] = (r[0] * s[2] - r[1] * s[1]) / det;
      out.derivative[i] = (s[0] * r[1] - s[1] * r[0]) / det / scale;
    } else {
      Eigen::Matrix3d A;
      A << s[0], s[1], s[2], s[1], s[2], s[3], s[2], s[3], s[4];
      const Eigen::Vector3d c = A.ldlt().solve(Eigen::Vector3d(r[0], r[1], r[2]));
      out.value[i] = c(0);
      out.derivative[i] = c(1) / scale;
    }
  }
  return out;
}

}  // namespace palpation::stiffness
