#include "sim/inclusion_field.h"

#include "sim/counter_rng.h"

#include <cmath>
#include <limits>

namespace palpation::hal::sim {

InclusionField::InclusionField(TumorShape shape, std::uint64_t key, double half_u_mm, double half_v_mm) : shape_(shape) {
  KeyedSequence rnd(key);
  switch (shape) {
    case TumorShape::Oval: {
      Lump l;
      l.cu = rnd.uniform(-0.15, 0.15) * half_u_mm;
      l.cv = rnd.uniform(-0.15, 0.15) * half_v_mm;
      l.a = rnd.uniform(0.48, 0.58) * half_u_mm;
      l.b = rnd.uniform(0.55, 0.65) * half_v_mm;
      l.angle = rnd.uniform(-0.35, 0.35);
      lumps_.push_back(l);
      break;
    }
    case TumorShape::Arbitrary: {
      Lump l;
      l.cu = rnd.uniform(-0.1, 0.1) * half_u_mm;
      l.cv = rnd.uniform(-0.1, 0.1) * half_v_mm;
      l.a = 0.62 * half_v_mm;
      l.b = l.a;
      l.angle = rnd.uniform(0, 2 * M_PI);
      // Second harmonic elongates, third makes a kidney/bean; amp2 * 4 > 1 guarantees non-convexity.
      l.amp = {0.0, 0.0, rnd.uniform(0.30, 0.35), rnd.uniform(0.16, 0.22), rnd.uniform(0.05, 0.08)};
      l.phase = {0.0, 0.0, 0.0, rnd.uniform(0, 2 * M_PI), rnd.uniform(0, 2 * M_PI)};
      lumps_.push_back(l);
      break;
    }
    case TumorShape::Multi: {
      const int n = rnd.uniform() < 0.5 ? 2 : 3;
      const double phi0 = rnd.uniform(0, 2 * M_PI);
      for (int i = 0; i < n; ++i) {
        Lump l;
        const double phi = phi0 + 2 * M_PI * i / n;
        // On an ellipse of 60 % of the region: separated by more than their diameters.
        l.cu = 0.62 * half_u_mm * std::cos(phi);
        l.cv = 0.55 * half_v_mm * std::sin(phi);
        l.a = rnd.uniform(0.32, 0.38) * half_v_mm;
        l.b = l.a * rnd.uniform(0.85, 1.0);
        l.angle = rnd.uniform(0, M_PI);
        lumps_.push_back(l);
      }
      break;
    }
    case TumorShape::None:
      break;
  }
}

double InclusionField::lump_sd(const Lump& l, double u, double v) const {
  const double du = u - l.cu, dv = v - l.cv;
  const double c = std::cos(l.angle), s = std::sin(l.angle);
  const double x = c * du + s * dv, y = -s * du + c * dv;  // lump frame
  if (l.amp.empty()) {
    // Ellipse: f / |grad f| with f = rho - 1 (first-order distance, exact on the boundary).
    const double rho = std::hypot(x / l.a, y / l.b);
    if (rho < 1e-12) return -std::min(l.a, l.b);
    const double gx = x / (l.a * l.a * rho), gy = y / (l.b * l.b * rho);
    return (rho - 1.0) / std::hypot(gx, gy);
  }
  const double r = std::hypot(x, y);
  const double phi = std::atan2(y, x);
  double rb = 1.0, drb = 0.0;  // boundary radius / a and its derivative in phi
  for (std::size_t k = 2; k < l.amp.size(); ++k) {
    rb += l.amp[k] * std::cos(static_cast<double>(k) * phi + l.phase[k]);
    drb -= static_cast<double>(k) * l.amp[k] * std::sin(static_cast<double>(k) * phi + l.phase[k]);
  }
  rb *= l.a;
  drb *= l.a;
  const double rr = std::max(r, 1e-9);
  return (r - rb) / std::sqrt(1.0 + (drb / rr) * (drb / rr));
}

double InclusionField::signed_distance_mm(double u_mm, double v_mm) const {
  double sd = std::numeric_limits<double>::infinity();
  for (const Lump& l : lumps_) sd = std::min(sd, lump_sd(l, u_mm, v_mm));
  return sd;
}

double InclusionField::membership(double u_mm, double v_mm) const {
  const double sd = signed_distance_mm(u_mm, v_mm);
  if (!std::isfinite(sd)) return 0.0;
  return 1.0 / (1.0 + std::exp(sd / edge_mm_));
}

double InclusionField::stiffness(double u_mm, double v_mm, double soft_k, double stiff_k) const {
  return soft_k + (stiff_k - soft_k) * membership(u_mm, v_mm);
}

}  // namespace palpation::hal::sim
