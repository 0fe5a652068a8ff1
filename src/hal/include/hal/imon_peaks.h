#pragma once
// The four FBG peaks of an I-MON spectrum with subpixel fitting, and a synthetic spectrum with
// known peaks (the emulator, the tests, the benchmark). Pure: no device, no clock.
//
// Each grating has its own wavelength window (it moves by well under a nanometre with force and
// by about 10 pm/K with temperature; the windows must not overlap). In each window: the baseline
// (the window's lower quartile), the brightest pixel, then the subpixel position from the pixels
// around it:
//  - Centroid: mean pixel weighted by (count - baseline) over a window of +/- half_width_px
//    centred on the estimate itself, edge pixels weighted by the part inside, iterated to its
//    fixed point (a fixed threshold instead biases it by several pm: the pixels crossing the
//    threshold come and go as the peak moves);
//  - Gaussian: weighted least-squares parabola through ln(count - baseline) over the pixels above
//    gaussian_floor_fraction (weights (count - baseline)^2, which offsets the log's noise
//    amplification; saturated pixels left out, the flanks still place the peak), centre = -b / 2c.
// The fractional pixel becomes a wavelength through the device's fifth-order polynomial.

#include <hal/imon_protocol.h>

#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace palpation::hal::imon {

inline constexpr int kFbgs = 4;

enum class PeakMethod { Centroid, Gaussian };
const char* to_string(PeakMethod m);

struct PeakWindow {
  double min_nm = 0.0;
  double max_nm = 0.0;
};

struct PeakFitOptions {
  PeakMethod method = PeakMethod::Gaussian;
  // Where each FBG must be (defaults: the four gratings of the emulated needle driver).
  std::array<PeakWindow, kFbgs> windows_nm{{{1526.0, 1534.0}, {1536.0, 1544.0}, {1546.0, 1554.0}, {1556.0, 1564.0}}};
  double min_height_counts = 800.0;  // a peak less than this above the baseline: "no peak" (grating lost)
  double gaussian_floor_fraction = 0.05;  // Gaussian: pixels above baseline + this x height (the y^2
                                          // weights already make the faint flanks count little)
  int half_width_px = 4;             // Gaussian: at most this many pixels each side of the brightest;
                                     // centroid: the half width of its window
  std::uint16_t saturation_counts = 65535;  // counts at or above: saturated (excluded from the Gaussian fit, flagged)
};

struct PeakFit {
  bool ok = false;
  std::string message;                       // one line when not ok ("FBG 3: no peak in 1546-1554 nm")
  std::array<double, kFbgs> wavelength_nm{};
  std::array<double, kFbgs> pixel{};         // fractional pixel of each peak
  std::array<double, kFbgs> height_counts{};
  bool saturated = false;                    // a fitted pixel at saturation_counts
  bool at_window_edge = false;               // a brightest pixel on its window's edge (the grating may be leaving it)
};

// Every window inside the spectrometer's range (at least 3 pixels wide) and no two overlapping.
Status check_windows(const PeakFitOptions& options, const WavelengthPolynomial& poly, int pixels);

// `counts.size()` pixels; the polynomial must have passed check_polynomial.
PeakFit find_fbg_peaks(const std::vector<std::uint16_t>& counts, const WavelengthPolynomial& poly,
                       const PeakFitOptions& options);

struct SyntheticSpectrumOptions {
  double baseline_counts = 1200.0;
  double amplitude_counts = 30000.0;  // peak height above the baseline
  double fwhm_nm = 0.5;               // each grating's reflection as the spectrometer sees it
  double noise_counts = 0.0;          // Gaussian noise, standard deviation
};

// Each pixel integrates the Gaussian peaks over its own wavelength span [at(i-1/2), at(i+1/2)]
// (what a detector pixel does), plus baseline and noise, rounded and clamped to 16 bits.
std::vector<std::uint16_t> synthetic_spectrum(int pixels, const WavelengthPolynomial& poly,
                                              const std::array<double, kFbgs>& peaks_nm,
                                              const SyntheticSpectrumOptions& options, std::mt19937_64* rng = nullptr);

// A plausible I-MON 512 / 256 calibration (about 1510-1595 nm), used by the emulator.
WavelengthPolynomial example_polynomial(int pixels);

}  // namespace palpation::hal::imon
