#include <hal/sim/calibration_recording.h>

#include "sim/counter_rng.h"
#include "sim/fbg_simulator.h"

#include <cmath>

namespace palpation::hal::sim {
namespace {

// Lateral force at t: a press of 1.5 s every 2 s (sin^2 profile), direction turning by the golden angle.
Eigen::Vector2d calibration_force(double t, double peak_n) {
  const double period = 2.0, press = 1.5;
  const double k = std::floor(t / period);
  const double u = t - k * period;
  if (u >= press || t < 0) return Eigen::Vector2d::Zero();
  const double a = peak_n * std::pow(std::sin(M_PI * u / press), 2);
  const double dir = k * 137.5 * M_PI / 180.0;
  return {a * std::cos(dir), a * std::sin(dir)};
}

}  // namespace

CalibrationRecording simulate_calibration_recording(const CalibrationRecordingOptions& o) {
  CalibrationRecording rec;
  const FbgSimulator fbg(o.seed, o.seconds, o.fbg_noise_n);
  rec.truth = fbg.calibration();
  const auto n = static_cast<std::uint64_t>(std::floor(o.seconds * o.fbg_rate_hz));
  rec.fbg.reserve(n);
  for (std::uint64_t s = 0; s < n; ++s) {
    const double t = static_cast<double>(s) / o.fbg_rate_hz;
    rec.fbg.push_back(fbg.sample_lateral(s, t, calibration_force(t, o.peak_force_n)));
  }
  const std::uint64_t key = stream_key(o.seed, RngStream::ForceNoise) ^ 0x5eed0fca11b7a7e5ull;
  const auto m = static_cast<std::uint64_t>(std::floor(o.seconds * o.reference_rate_hz));
  for (std::uint64_t j = 0; j < m; ++j) {
    const double t_ref = static_cast<double>(j) / o.reference_rate_hz;
    const Eigen::Vector2d f = calibration_force(t_ref + o.reference_offset_s, o.peak_force_n);
    rec.reference.time_s.push_back(t_ref);
    rec.reference.fx_n.push_back(f.x() + o.reference_noise_n * standard_normal(hash_key(key, j, 0)));
    rec.reference.fy_n.push_back(f.y() + o.reference_noise_n * standard_normal(hash_key(key, j, 1)));
  }
  return rec;
}

FbgRecording fbg_recording_from_samples(const std::vector<ForceSample>& samples) {
  FbgRecording r;
  for (const auto& s : samples) {
    r.time_s.push_back(s.time_s);
    r.wavelength_nm.push_back(s.wavelength_nm);
  }
  return r;
}

}  // namespace palpation::hal::sim
