#pragma once
// Motion analysis of tracked surface points (thesis 3.4, fig. 3.5-3.7): the displacement of
// each template, its Welch power spectral density and the dominant peaks, split into the
// respiratory and the cardiac band.

#include <core/result.h>

#include <vector>

namespace palpation::surface {

struct WelchOptions {
  double segment_s = 20.0;      // segment length (the whole signal when shorter); resolution 1 / segment_s
  double overlap = 0.5;         // fraction of a segment shared with the next
  int zero_padding = 4;         // DFT length = padding x segment (a finer grid for the peak fit)
  double max_frequency_hz = 5.0;  // spectrum reported up to this (and Nyquist)
};

struct Spectrum {
  std::vector<double> frequency_hz;
  std::vector<double> power;  // one-sided PSD, px^2 / Hz (Hann window, mean removed per segment)
  int segments = 0;
};

// Welch's averaged modified periodogram of a uniformly sampled signal. Non-finite samples
// (lost frames) are filled by linear interpolation between their neighbours first; an error
// for fewer than 8 finite samples or a non-positive rate.
Result<Spectrum> welch_psd(const std::vector<double>& signal, double sample_rate_hz, const WelchOptions& options = {});

struct SpectralPeak {
  double frequency_hz = 0.0;  // parabolic fit of the log power over the peak bin and its neighbours
  double power = 0.0;
};

struct PeakOptions {
  double min_frequency_hz = 0.05;  // below: drift, not motion
  double min_relative_power = 0.01;  // peaks weaker than this fraction of the strongest are dropped
  int max_peaks = 5;
};

// Local maxima of the spectrum, strongest first.
std::vector<SpectralPeak> dominant_peaks(const Spectrum& spectrum, const PeakOptions& options = {});

struct MotionBands {
  double respiratory_max_hz = 0.9;  // respiration and its harmonics below (thesis: 0.17, 0.35 Hz)
  double cardiac_max_hz = 3.0;      // cardiac band up to this (thesis: 1.64 Hz)
};

struct MotionComponents {
  std::vector<SpectralPeak> respiratory;  // strongest first
  std::vector<SpectralPeak> cardiac;
  double respiratory_power = 0.0;  // integrated PSD over each band, px^2
  double cardiac_power = 0.0;
};

MotionComponents split_components(const Spectrum& spectrum, const std::vector<SpectralPeak>& peaks,
                                  const MotionBands& bands = {});

}  // namespace palpation::surface
