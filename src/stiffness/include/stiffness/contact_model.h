#pragma once
// Contact models fitted to the loading phase of one press (thesis 2.5.1):
//   Hunt-Crossley   F = K x^n + lambda x^n xdot     (eq. 2.19)
//   Kelvin-Voigt    F = k x + b xdot
// x is the indentation (mm) along the pressing direction, xdot its smoothed derivative (mm/s).
// Where the surface was touched is itself uncertain (the force is within the noise for the
// first fraction of a millimetre of a soft indentation), so the HC fit can also estimate the
// contact position: x = d - d0 with d the measured displacement and d0 a fourth parameter.

#include <string>
#include <vector>

namespace palpation::stiffness {

enum class FitStatus { Converged, NotConverged, TooFewSamples, Degenerate };
const char* to_string(FitStatus s);

struct HuntCrossleyOptions {
  bool fit_contact_offset = true;   // estimate d0 (else x = d exactly)
  double max_offset_mm = 3.0;       // |d0| is kept within this (the onset is never that far off)
  double n_min = 0.3, n_max = 4.0;  // exponent kept within physical bounds
  int max_iterations = 200;
  double relative_tolerance = 1e-10;  // stop when the cost improves by less than this fraction
};

struct HuntCrossleyFit {
  FitStatus status = FitStatus::TooFewSamples;
  double k = 0.0;              // N / mm^n
  double n = 0.0;              // exponent
  double lambda = 0.0;         // N s / mm^(n+1)
  double contact_offset_mm = 0.0;  // d0
  double se_k = 0.0, se_n = 0.0, se_lambda = 0.0, se_offset_mm = 0.0;  // standard errors (Jacobian)
  double rmse_n = 0.0;         // residual RMS
  int iterations = 0;
  std::size_t samples = 0;
  bool ok() const { return status == FitStatus::Converged; }
};

struct KelvinVoigtFit {
  FitStatus status = FitStatus::TooFewSamples;
  double k = 0.0;              // N / mm
  double b = 0.0;              // N s / mm
  double se_k = 0.0, se_b = 0.0;
  double rmse_n = 0.0;
  std::size_t samples = 0;
  bool ok() const { return status == FitStatus::Converged; }
};

// HC model value (eq. 2.19); 0 where x <= 0 (no contact).
double hunt_crossley_force(double k, double n, double lambda, double x_mm, double xdot_mm_s);

// Nonlinear least squares (Levenberg-Marquardt with analytic Jacobian) over the samples given
// (normally a short pre-contact stretch plus the loading phase). Vectors of equal length.
HuntCrossleyFit fit_hunt_crossley(const std::vector<double>& depth_mm, const std::vector<double>& velocity_mm_s,
                                  const std::vector<double>& force_n, const HuntCrossleyOptions& options = {});

// Linear least squares (the KV model is linear in k and b) over the samples with x = d - d0 > 0.
KelvinVoigtFit fit_kelvin_voigt(const std::vector<double>& depth_mm, const std::vector<double>& velocity_mm_s,
                                const std::vector<double>& force_n, double contact_offset_mm = 0.0);

}  // namespace palpation::stiffness
