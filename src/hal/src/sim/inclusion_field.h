#pragma once
// Stiffness over the phantom plane (plane coordinates u, v in mm): stiff inclusions of a
// given shape in soft healthy tissue (thesis fig. 2.29 cases: oval, arbitrary, multiple, none).

#include <hal/sim/sim_rig.h>

#include <vector>

namespace palpation::hal::sim {

class InclusionField {
 public:
  // Shapes are placed inside the palpated region [-half_u, half_u] x [-half_v, half_v].
  InclusionField(TumorShape shape, std::uint64_t key, double half_u_mm, double half_v_mm);
  // Approximate signed distance to the inclusion boundary (mm, < 0 inside); exact zero level.
  double signed_distance_mm(double u_mm, double v_mm) const;
  // Inclusion membership 0..1 with a ~1 mm soft edge; exactly 0.5 on the boundary.
  double membership(double u_mm, double v_mm) const;
  bool inside(double u_mm, double v_mm) const { return signed_distance_mm(u_mm, v_mm) <= 0.0; }
  // HC K at a point: soft + (stiff - soft) * membership.
  double stiffness(double u_mm, double v_mm, double soft_k, double stiff_k) const;
  TumorShape shape() const { return shape_; }

 private:
  struct Lump {  // an ellipse, or a radial Fourier blob when `harmonics` is not empty
    double cu = 0, cv = 0, a = 1, b = 1, angle = 0;
    std::vector<double> amp, phase;  // r(phi) = a * (1 + sum amp_k cos(k phi + phase_k)), k = 2..
  };
  double lump_sd(const Lump& l, double u, double v) const;

  TumorShape shape_;
  std::vector<Lump> lumps_;
  double edge_mm_ = 0.25;  // logistic scale of the soft edge (10-90 % over ~1.1 mm)
};

}  // namespace palpation::hal::sim
