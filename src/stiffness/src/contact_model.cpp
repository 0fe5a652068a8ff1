#include "stiffness/contact_model.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {

const char* to_string(FitStatus s) {
  switch (s) {
    case FitStatus::Converged: return "converged";
    case FitStatus::NotConverged: return "not_converged";
    case FitStatus::TooFewSamples: return "too_few_samples";
    case FitStatus::Degenerate: return "degenerate";
  }
  return "?";
}

double hunt_crossley_force(double k, double n, double lambda, double x_mm, double xdot_mm_s) {
  if (!(x_mm > 0.0)) return 0.0;
  const double xn = std::pow(x_mm, n);
  return k * xn + lambda * xn * xdot_mm_s;  // eq. 2.19
}

namespace {

using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat4 = Eigen::Matrix<double, 4, 4>;

// Parameters p = (K, n, lambda, d0).
struct HcProblem {
  const std::vector<double>& d;
  const std::vector<double>& v;
  const std::vector<double>& f;
  bool with_offset;

  double cost(const Vec4& p) const {
    double s = 0;
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double r = f[i] - hunt_crossley_force(p(0), p(1), p(2), d[i] - p(3), v[i]);
      s += r * r;
    }
    return s;
  }
  // Normal equations J^T J and J^T r of the residual r = f - model.
  void normal_equations(const Vec4& p, Mat4& jtj, Vec4& jtr) const {
    jtj.setZero();
    jtr.setZero();
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double x = d[i] - p(3);
      Vec4 j = Vec4::Zero();
      double model = 0.0;
      if (x > 0.0) {
        const double xn = std::pow(x, p(1));
        const double c = p(0) + p(2) * v[i];
        model = c * xn;
        j(0) = xn;
        j(1) = c * xn * std::log(x);
        j(2) = xn * v[i];
        j(3) = with_offset ? -c * p(1) * xn / x : 0.0;
      }
      const double r = f[i] - model;
      jtj.noalias() += j * j.transpose();
      jtr.noalias() += j * r;
    }
    if (!with_offset) {  // freeze d0 without changing the system size
      jtj.row(3).setZero();
      jtj.col(3).setZero();
      jtj(3, 3) = 1.0;
      jtr(3) = 0.0;
    }
  }
};

// Start: power law through the upper part of the loading curve (log F = log K + n log x).
Vec4 initial_guess(const std::vector<double>& d, const std::vector<double>& f, const HuntCrossleyOptions& o) {
  double fmax = 0;
  for (double x : f) fmax = std::max(fmax, x);
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int m = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i] <= 0 || f[i] < 0.15 * fmax || f[i] > 0.98 * fmax) continue;
    const double lx = std::log(d[i]), ly = std::log(f[i]);
    sx += lx; sy += ly; sxx += lx * lx; sxy += lx * ly;
    ++m;
  }
  double n = 1.5, k = 1.0;
  if (m >= 3 && m * sxx - sx * sx > 1e-12) {
    n = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    n = std::clamp(n, o.n_min, o.n_max);
    k = std::exp((sy - n * sx) / m);
  } else {
    double dmax = 0;
    for (double x : d) dmax = std::max(dmax, x);
    if (dmax > 0) k = fmax / std::pow(dmax, n);
  }
  Vec4 p;
  p << k, n, 0.0, 0.0;
  return p;
}

void clamp_parameters(Vec4& p, const HuntCrossleyOptions& o) {
  p(1) = std::clamp(p(1), o.n_min, o.n_max);
  p(3) = std::clamp(p(3), -o.max_offset_mm, o.max_offset_mm);
}

}  // namespace

HuntCrossleyFit fit_hunt_crossley(const std::vector<double>& depth_mm, const std::vector<double>& velocity_mm_s,
                                  const std::vector<double>& force_n, const HuntCrossleyOptions& o) {
  HuntCrossleyFit out;
  const std::size_t m = depth_mm.size();
  out.samples = m;
  if (velocity_mm_s.size() != m || force_n.size() != m || m < 8) return out;
  for (std::size_t i = 0; i < m; ++i)
    if (!std::isfinite(depth_mm[i]) || !std::isfinite(velocity_mm_s[i]) || !std::isfinite(force_n[i])) {
      out.status = FitStatus::Degenerate;
      return out;
    }

  HcProblem prob{depth_mm, velocity_mm_s, force_n, o.fit_contact_offset};
  Vec4 p = initial_guess(depth_mm, force_n, o);
  double cost = prob.cost(p);
  double mu = 1e-3;
  bool converged = false;
  Mat4 jtj;
  Vec4 jtr;
  int it = 0;
  for (; it < o.max_iterations; ++it) {
    prob.normal_equations(p, jtj, jtr);
    bool improved = false;
    for (int tries = 0; tries < 30 && !improved; ++tries) {
      Mat4 a = jtj;
      for (int q = 0; q < 4; ++q) a(q, q) += mu * std::max(jtj(q, q), 1e-12);
      const Vec4 step = a.ldlt().solve(jtr);
      Vec4 cand = p + step;
      clamp_parameters(cand, o);
      const double c = std::isfinite(step.sum()) ? prob.cost(cand) : HUGE_VAL;
      if (c < cost) {
        const double rel = (cost - c) / std::max(cost, 1e-300);
        p = cand;
        cost = c;
        mu = std::max(mu / 3.0, 1e-12);
        improved = true;
        if (rel < o.relative_tolerance) converged = true;
      } else {
        mu *= 4.0;
      }
    }
    if (!improved) converged = true;  // no step lowers the cost: at a minimum within tolerance
    if (converged) break;
  }
  out.iterations = it + 1;
  out.k = p(0);
  out.n = p(1);
  out.lambda = p(2);
  out.contact_offset_mm = p(3);
  const int np = o.fit_contact_offset ? 4 : 3;
  out.rmse_n = std::sqrt(cost / static_cast<double>(m));
  prob.normal_equations(p, jtj, jtr);
  // Covariance sigma^2 (J^T J)^-1 at the solution (Gauss-Newton approximation).
  Eigen::FullPivLU<Mat4> lu(jtj);
  if (!lu.isInvertible() || !(out.k > 0) || !std::isfinite(cost)) {
    out.status = FitStatus::Degenerate;
    return out;
  }
  const double s2 = cost / static_cast<double>(std::max<std::size_t>(m - static_cast<std::size_t>(np), 1));
  const Mat4 cov = lu.inverse() * s2;
  out.se_k = std::sqrt(std::max(cov(0, 0), 0.0));
  out.se_n = std::sqrt(std::max(cov(1, 1), 0.0));
  out.se_lambda = std::sqrt(std::max(cov(2, 2), 0.0));
  out.se_offset_mm = o.fit_contact_offset ? std::sqrt(std::max(cov(3, 3), 0.0)) : 0.0;
  out.status = converged ? FitStatus::Converged : FitStatus::NotConverged;
  return out;
}

KelvinVoigtFit fit_kelvin_voigt(const std::vector<double>& depth_mm, const std::vector<double>& velocity_mm_s,
                                const std::vector<double>& force_n, double contact_offset_mm) {
  KelvinVoigtFit out;
  const std::size_t m = depth_mm.size();
  if (velocity_mm_s.size() != m || force_n.size() != m) return out;
  Eigen::Matrix2d ata = Eigen::Matrix2d::Zero();
  Eigen::Vector2d atb = Eigen::Vector2d::Zero();
  std::size_t used = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const double x = depth_mm[i] - contact_offset_mm;
    if (!(x > 0.0) || !std::isfinite(velocity_mm_s[i]) || !std::isfinite(force_n[i])) continue;
    const Eigen::Vector2d a(x, velocity_mm_s[i]);
    ata += a * a.transpose();
    atb += a * force_n[i];
    ++used;
  }
  out.samples = used;
  if (used < 4) return out;
  Eigen::FullPivLU<Eigen::Matrix2d> lu(ata);
  if (!lu.isInvertible()) {
    out.status = FitStatus::Degenerate;
    return out;
  }
  const Eigen::Vector2d c = lu.solve(atb);
  double ssr = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const double x = depth_mm[i] - contact_offset_mm;
    if (!(x > 0.0) || !std::isfinite(velocity_mm_s[i]) || !std::isfinite(force_n[i])) continue;
    const double r = force_n[i] - (c(0) * x + c(1) * velocity_mm_s[i]);
    ssr += r * r;
  }
  out.k = c(0);
  out.b = c(1);
  out.rmse_n = std::sqrt(ssr / static_cast<double>(used));
  const Eigen::Matrix2d cov = lu.inverse() * (ssr / static_cast<double>(used - 2));
  out.se_k = std::sqrt(std::max(cov(0, 0), 0.0));
  out.se_b = std::sqrt(std::max(cov(1, 1), 0.0));
  out.status = FitStatus::Converged;
  return out;
}

}  // namespace palpation::stiffness
