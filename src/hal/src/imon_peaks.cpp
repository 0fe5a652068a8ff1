// FBG peak finding on I-MON spectra (hal/imon_peaks.h).
#include <hal/imon_peaks.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <locale>
#include <sstream>

namespace palpation::hal::imon {

const char* to_string(PeakMethod m) { return m == PeakMethod::Centroid ? "centroid" : "gaussian"; }

namespace {

std::string nm_text(double v) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << v;
  return o.str();
}

// Subpixel offset from the brightest pixel (index m), or NaN: the window [x - r, x + r] moves
// with the estimate x until the centroid inside it is x.
double centroid_offset(const std::vector<std::uint16_t>& c, int m, double baseline, double r) {
  const int last = static_cast<int>(c.size()) - 1;
  double x = m;
  for (int iter = 0; iter < 20; ++iter) {
    const double a = x - r, b = x + r;
    double sw = 0.0, swx = 0.0;
    for (int i = std::max(0, static_cast<int>(std::floor(a + 0.5))); i <= std::min(last, static_cast<int>(std::ceil(b - 0.5))); ++i) {
      const double inside = std::clamp(std::min(b, i + 0.5) - std::max(a, i - 0.5), 0.0, 1.0);
      const double w = inside * (c[static_cast<std::size_t>(i)] - baseline);
      sw += w;
      swx += w * i;
    }
    if (!(sw > 0)) return std::numeric_limits<double>::quiet_NaN();
    const double next = swx / sw;
    if (std::abs(next - x) < 1e-7) return next - m;
    x = next;
  }
  return x - m;
}

double gaussian_offset(const std::vector<std::uint16_t>& c, int lo, int hi, int m, double baseline, double threshold,
                       std::uint16_t saturation) {
  // Normal equations of the weighted fit ln(y) = a + b x + c x^2, x = i - m.
  double s[5] = {0, 0, 0, 0, 0}, t[3] = {0, 0, 0};
  int used = 0;
  auto add = [&](int i) {
    const std::uint16_t raw = c[static_cast<std::size_t>(i)];
    if (raw >= saturation) return true;  // the flanks carry the shape; keep going
    const double y = raw - baseline;
    if (raw <= threshold || y <= 0) return false;
    const double w = y * y, x = i - m, ly = std::log(y);
    double xp = 1.0;
    for (int k = 0; k < 5; ++k) {
      s[k] += w * xp;
      if (k < 3) t[k] += w * xp * ly;
      xp *= x;
    }
    ++used;
    return true;
  };
  for (int i = m; i >= lo && add(i); --i) {
  }
  for (int i = m + 1; i <= hi && add(i); ++i) {
  }
  if (used < 3) return std::numeric_limits<double>::quiet_NaN();
  // Solve [[s0 s1 s2][s1 s2 s3][s2 s3 s4]] (a b c) = t by Cramer's rule (3x3, well scaled: |x| <= 8).
  const double A[3][3] = {{s[0], s[1], s[2]}, {s[1], s[2], s[3]}, {s[2], s[3], s[4]}};
  auto det3 = [](const double M[3][3]) {
    return M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
           M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
  };
  const double d = det3(A);
  if (!(std::abs(d) > 1e-300)) return std::numeric_limits<double>::quiet_NaN();
  double B[3][3], C[3][3];
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      B[r][k] = k == 1 ? t[r] : A[r][k];
      C[r][k] = k == 2 ? t[r] : A[r][k];
    }
  const double b = det3(B) / d, cc = det3(C) / d;
  if (!(cc < 0)) return std::numeric_limits<double>::quiet_NaN();
  return -b / (2.0 * cc);
}

}  // namespace

Status check_windows(const PeakFitOptions& o, const WavelengthPolynomial& poly, int pixels) {
  for (int f = 0; f < kFbgs; ++f) {
    const PeakWindow& w = o.windows_nm[static_cast<std::size_t>(f)];
    const std::string name = "FBG " + std::to_string(f + 1) + " window " + nm_text(w.min_nm) + "-" + nm_text(w.max_nm) + " nm";
    const double p0 = poly.pixel_of(std::max(w.min_nm, poly.at(0.0)), pixels);
    const double p1 = poly.pixel_of(std::min(w.max_nm, poly.at(pixels - 1.0)), pixels);
    if (!(w.max_nm > w.min_nm) || !std::isfinite(p0) || !std::isfinite(p1) || p1 - p0 < 3.0)
      return Status::failure(name + " is outside the spectrometer's range (" + nm_text(poly.at(0.0)) + "-" +
                             nm_text(poly.at(pixels - 1.0)) + " nm)");
    for (int g = 0; g < f; ++g) {
      const PeakWindow& v = o.windows_nm[static_cast<std::size_t>(g)];
      if (w.min_nm < v.max_nm && v.min_nm < w.max_nm) return Status::failure(name + " overlaps FBG " + std::to_string(g + 1) + "'s");
    }
  }
  return Status::success();
}

PeakFit find_fbg_peaks(const std::vector<std::uint16_t>& counts, const WavelengthPolynomial& poly,
                       const PeakFitOptions& o) {
  PeakFit out;
  const int pixels = static_cast<int>(counts.size());
  if (pixels < 8) {
    out.message = "spectrum of " + std::to_string(pixels) + " pixels is too short";
    return out;
  }
  const int half = std::clamp(o.half_width_px, 1, 16);
  std::vector<double> scratch;
  for (int f = 0; f < kFbgs; ++f) {
    const PeakWindow& w = o.windows_nm[static_cast<std::size_t>(f)];
    const std::string name = "FBG " + std::to_string(f + 1);
    const std::string where = nm_text(w.min_nm) + "-" + nm_text(w.max_nm) + " nm";
    const double p0 = poly.pixel_of(std::max(w.min_nm, poly.at(0.0)), pixels);
    const double p1 = poly.pixel_of(std::min(w.max_nm, poly.at(pixels - 1.0)), pixels);
    if (!(w.max_nm > w.min_nm) || !std::isfinite(p0) || !std::isfinite(p1) || p1 - p0 < 3.0) {
      out.message = name + ": window " + where + " is outside the spectrometer's range";
      return out;
    }
    const int lo = static_cast<int>(std::ceil(p0)), hi = static_cast<int>(std::floor(p1));
    scratch.clear();
    int m = lo;
    for (int i = lo; i <= hi; ++i) {
      scratch.push_back(counts[static_cast<std::size_t>(i)]);
      if (counts[static_cast<std::size_t>(i)] > counts[static_cast<std::size_t>(m)]) m = i;
    }
    auto q = scratch.begin() + static_cast<std::ptrdiff_t>(scratch.size() / 4);
    std::nth_element(scratch.begin(), q, scratch.end());
    const double baseline = *q;
    const double height = counts[static_cast<std::size_t>(m)] - baseline;
    if (!(height >= o.min_height_counts)) {
      out.message = name + ": no peak in " + where;
      return out;
    }
    if (m == 0 || m == pixels - 1) {
      out.message = name + ": peak on the spectrum's edge";
      return out;
    }
    if (m == lo || m == hi) out.at_window_edge = true;
    const double threshold = baseline + std::clamp(o.gaussian_floor_fraction, 0.0, 0.9) * height;
    // The fit may use pixels just outside the window (the spectrum goes on there).
    const int flo = std::max(0, m - half), fhi = std::min(pixels - 1, m + half);
    for (int i = flo; i <= fhi; ++i)
      if (counts[static_cast<std::size_t>(i)] >= o.saturation_counts) out.saturated = true;
    const double off = o.method == PeakMethod::Centroid
                           ? centroid_offset(counts, m, baseline, half)
                           : gaussian_offset(counts, flo, fhi, m, baseline, threshold, o.saturation_counts);
    if (!std::isfinite(off) || std::abs(off) > half) {
      out.message = name + ": the " + std::string(to_string(o.method)) + " fit failed near pixel " + std::to_string(m);
      return out;
    }
    const double px = m + off;
    out.pixel[static_cast<std::size_t>(f)] = px;
    out.wavelength_nm[static_cast<std::size_t>(f)] = poly.at(px);
    out.height_counts[static_cast<std::size_t>(f)] = height;
  }
  out.ok = true;
  return out;
}

std::vector<std::uint16_t> synthetic_spectrum(int pixels, const WavelengthPolynomial& poly,
                                              const std::array<double, kFbgs>& peaks_nm,
                                              const SyntheticSpectrumOptions& o, std::mt19937_64* rng) {
  std::vector<std::uint16_t> out(static_cast<std::size_t>(std::max(0, pixels)));
  const double sigma = std::max(1e-6, o.fwhm_nm / (2.0 * std::sqrt(2.0 * std::log(2.0))));
  const double k = 1.0 / (std::sqrt(2.0) * sigma);
  std::normal_distribution<double> noise(0.0, std::max(0.0, o.noise_counts));
  for (int i = 0; i < pixels; ++i) {
    const double a = poly.at(i - 0.5), b = poly.at(i + 0.5);
    double v = o.baseline_counts;
    for (double mu : peaks_nm) {
      if (!std::isfinite(mu) || std::abs(0.5 * (a + b) - mu) > 12 * sigma) continue;
      // Mean of the Gaussian over [a, b], scaled so that a pixel at the centre of a narrow
      // pixel reads amplitude_counts.
      const double integral = std::sqrt(3.14159265358979323846) / (2.0 * k) * (std::erf(k * (b - mu)) - std::erf(k * (a - mu)));
      v += o.amplitude_counts * integral / (b - a);
    }
    if (rng && o.noise_counts > 0) v += noise(*rng);
    out[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(std::clamp(std::lround(v), 0L, 65535L));
  }
  return out;
}

WavelengthPolynomial example_polynomial(int pixels) {
  // 1510 nm at pixel 0 to about 1595 nm at the last, slightly curved (as a grating spectrometer is).
  WavelengthPolynomial p;
  const double span = pixels - 1.0;
  p.c = {1510.0, 85.0 / span * 1.02, -0.02 * 85.0 / (span * span), 0.0, 0.0, 0.0};
  p.c[3] = 2e-3 * 85.0 / (span * span * span);
  p.c[4] = -1e-3 * 85.0 / std::pow(span, 4);
  p.c[5] = 5e-4 * 85.0 / std::pow(span, 5);
  return p;
}

}  // namespace palpation::hal::imon
