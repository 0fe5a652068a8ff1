#include "surface/motion_analysis.h"

#include <core/numbers.h>

#include <algorithm>
#include <cmath>

namespace palpation::surface {

namespace {
using numbers::kTwoPi;

// Linear interpolation over non-finite samples (ends: nearest finite value).
std::vector<double> fill_gaps(const std::vector<double>& x, int& finite) {
  std::vector<double> y(x);
  finite = 0;
  long last = -1;
  for (std::size_t i = 0; i < y.size(); ++i) {
    if (!std::isfinite(y[i])) continue;
    ++finite;
    if (last < 0) {
      for (std::size_t j = 0; j < i; ++j) y[j] = y[i];
    } else {
      for (std::size_t j = static_cast<std::size_t>(last) + 1; j < i; ++j) {
        const double a = static_cast<double>(j - static_cast<std::size_t>(last)) / static_cast<double>(i - static_cast<std::size_t>(last));
        y[j] = (1 - a) * y[static_cast<std::size_t>(last)] + a * y[i];
      }
    }
    last = static_cast<long>(i);
  }
  if (last >= 0)
    for (std::size_t j = static_cast<std::size_t>(last) + 1; j < y.size(); ++j) y[j] = y[static_cast<std::size_t>(last)];
  return y;
}
}  // namespace

// Welch (1967): Hann-windowed segments, periodograms averaged.
Result<Spectrum> welch_psd(const std::vector<double>& signal, double rate, const WelchOptions& o) {
  using R = Result<Spectrum>;
  if (!(rate > 0.0) || !std::isfinite(rate)) return R::failure("PSD: the sample rate must be positive");
  int finite = 0;
  const std::vector<double> x = fill_gaps(signal, finite);
  if (finite < 8) return R::failure("PSD: needs at least 8 tracked samples");
  const int n = static_cast<int>(x.size());
  const int seg = std::max(8, std::min(n, static_cast<int>(std::lround(o.segment_s * rate))));
  const int hop = std::max(1, static_cast<int>(std::lround(seg * (1.0 - std::clamp(o.overlap, 0.0, 0.95)))));
  const int nfft = seg * std::max(1, o.zero_padding);
  std::vector<double> w(static_cast<std::size_t>(seg));
  double w2 = 0.0;
  for (int i = 0; i < seg; ++i) {
    w[static_cast<std::size_t>(i)] = seg > 1 ? 0.5 - 0.5 * std::cos(kTwoPi * i / (seg - 1)) : 1.0;
    w2 += w[static_cast<std::size_t>(i)] * w[static_cast<std::size_t>(i)];
  }
  const double f_max = std::min(o.max_frequency_hz, rate / 2.0);
  const int bins = std::min(nfft / 2, static_cast<int>(std::floor(f_max * nfft / rate))) + 1;
  Spectrum s;
  s.frequency_hz.resize(static_cast<std::size_t>(bins));
  s.power.assign(static_cast<std::size_t>(bins), 0.0);
  for (int k = 0; k < bins; ++k) s.frequency_hz[static_cast<std::size_t>(k)] = k * rate / nfft;
  std::vector<double> buf(static_cast<std::size_t>(seg));
  for (int start = 0; start + seg <= n; start += hop) {
    double mean = 0.0;
    for (int i = 0; i < seg; ++i) mean += x[static_cast<std::size_t>(start + i)];
    mean /= seg;
    for (int i = 0; i < seg; ++i)
      buf[static_cast<std::size_t>(i)] = (x[static_cast<std::size_t>(start + i)] - mean) * w[static_cast<std::size_t>(i)];
    // Direct DFT at the reported bins only (a few hundred of them).
    for (int k = 0; k < bins; ++k) {
      const double step = kTwoPi * k / nfft;
      double re = 0.0, im = 0.0;
      // Rotating phasor, renormalised every 64 samples against drift.
      double c = 1.0, sn = 0.0;
      const double cs = std::cos(step), ss = std::sin(step);
      for (int i = 0; i < seg; ++i) {
        re += buf[static_cast<std::size_t>(i)] * c;
        im -= buf[static_cast<std::size_t>(i)] * sn;
        const double c2 = c * cs - sn * ss;
        sn = sn * cs + c * ss;
        c = c2;
        if ((i & 63) == 63) {
          c = std::cos(step * (i + 1));
          sn = std::sin(step * (i + 1));
        }
      }
      const bool edge = k == 0 || 2 * k == nfft;
      s.power[static_cast<std::size_t>(k)] += (re * re + im * im) / (rate * w2) * (edge ? 1.0 : 2.0);
    }
    ++s.segments;
  }
  for (double& p : s.power) p /= std::max(1, s.segments);
  return s;
}

std::vector<SpectralPeak> dominant_peaks(const Spectrum& s, const PeakOptions& o) {
  std::vector<SpectralPeak> peaks;
  const std::size_t n = s.power.size();
  for (std::size_t k = 1; k + 1 < n; ++k) {
    const double p = s.power[k];
    if (s.frequency_hz[k] < o.min_frequency_hz) continue;
    if (!(p > s.power[k - 1] && p >= s.power[k + 1]) || !(p > 0.0)) continue;
    SpectralPeak pk{s.frequency_hz[k], p};
    const double a = std::log(std::max(s.power[k - 1], 1e-300)), b = std::log(p),
                 c = std::log(std::max(s.power[k + 1], 1e-300));
    const double den = a - 2 * b + c;
    if (den < 0.0) {
      const double delta = std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
      pk.frequency_hz += delta * (s.frequency_hz[k + 1] - s.frequency_hz[k]);
      pk.power = std::exp(b - 0.25 * (a - c) * delta);
    }
    peaks.push_back(pk);
  }
  std::sort(peaks.begin(), peaks.end(), [](const SpectralPeak& x, const SpectralPeak& y) { return x.power > y.power; });
  if (!peaks.empty()) {
    const double floor = peaks.front().power * o.min_relative_power;
    peaks.erase(std::remove_if(peaks.begin(), peaks.end(), [&](const SpectralPeak& p) { return p.power < floor; }),
                peaks.end());
  }
  if (static_cast<int>(peaks.size()) > o.max_peaks) peaks.resize(static_cast<std::size_t>(std::max(0, o.max_peaks)));
  return peaks;
}

MotionComponents split_components(const Spectrum& s, const std::vector<SpectralPeak>& peaks, const MotionBands& b) {
  MotionComponents c;
  for (const auto& p : peaks) {
    if (p.frequency_hz < b.respiratory_max_hz)
      c.respiratory.push_back(p);
    else if (p.frequency_hz < b.cardiac_max_hz)
      c.cardiac.push_back(p);
  }
  for (std::size_t k = 1; k < s.power.size(); ++k) {
    const double df = s.frequency_hz[k] - s.frequency_hz[k - 1];
    const double f = s.frequency_hz[k];
    if (f < b.respiratory_max_hz)
      c.respiratory_power += s.power[k] * df;
    else if (f < b.cardiac_max_hz)
      c.cardiac_power += s.power[k] * df;
  }
  return c;
}

}  // namespace palpation::surface
