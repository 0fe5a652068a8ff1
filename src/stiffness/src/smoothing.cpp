#include "stiffness/smoothing.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {

namespace {

// The k-th smallest value of v (0-based) and, when k > 0 and `below` is given, the (k-1)-th,
// exactly. Long vectors (the live analysis takes medians of 60 000 force samples at every
// press): the k-th is bracketed by two order statistics of a strided sample of ~2000 values,
// and one pass keeps the values inside the bracket, so the selection runs on a few per cent of
// the data. When the bracket misses (it cannot for a fair sample, but the data may be
// anything) the whole vector is selected as before. Either way the values are the same.
double kth_smallest(std::vector<double>& v, std::size_t k, double* below) {
  const std::size_t n = v.size();
  constexpr std::size_t kBracketFrom = 8192, kSample = 2048;
  if (n >= kBracketFrom) {
    const std::size_t stride = n / kSample;
    std::vector<double> sample;
    sample.reserve(n / stride + 1);
    for (std::size_t i = 0; i < n; i += stride) sample.push_back(v[i]);
    const std::size_t s = sample.size();
    const std::size_t r = k * s / n, spread = 4 * static_cast<std::size_t>(std::sqrt(static_cast<double>(s)));
    const std::size_t ia = r > spread ? r - spread : 0, ib = std::min(s - 1, r + spread);
    std::nth_element(sample.begin(), sample.begin() + static_cast<long>(ib), sample.end());
    const double hi_bound = sample[ib];
    std::nth_element(sample.begin(), sample.begin() + static_cast<long>(ia), sample.begin() + static_cast<long>(ib));
    const double lo_bound = ia < ib ? sample[ia] : hi_bound;
    // Branch-free: about half the values fall on each side of a test, which a branch would
    // mispredict (the pass then cost as much as the selection it replaces).
    std::size_t less = 0, kept = 0;
    std::vector<double> inside(n);
    for (double x : v) {
      less += x < lo_bound;
      inside[kept] = x;
      kept += (x >= lo_bound) & (x <= hi_bound);
    }
    inside.resize(kept);
    // Every value below the bracket is smaller than every value in it: rank k is inside iff
    // less <= k < less + inside.size() (and k - 1 too, when asked for).
    const bool need_below = below && k > 0;
    if (k >= less + (need_below ? 1 : 0) && k < less + inside.size()) {
      const std::size_t j = k - less;
      std::nth_element(inside.begin(), inside.begin() + static_cast<long>(j), inside.end());
      if (need_below) *below = *std::max_element(inside.begin(), inside.begin() + static_cast<long>(j));
      return inside[j];
    }
  }
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  if (below && k > 0) *below = *std::max_element(v.begin(), v.begin() + static_cast<long>(k));
  return v[k];
}

}  // namespace

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const std::size_t m = v.size() / 2;
  double lo = 0.0;
  const double hi = kth_smallest(v, m, v.size() % 2 ? nullptr : &lo);
  return v.size() % 2 ? hi : 0.5 * (lo + hi);
}

double quantile_value(std::vector<double> v, std::size_t k) {
  if (k >= v.size()) return std::nan("");
  return kth_smallest(v, k, nullptr);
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
