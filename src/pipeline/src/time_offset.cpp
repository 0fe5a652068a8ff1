#include <pipeline/time_offset.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace palpation::pipeline {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A grid longer than this (samples) is refused: ~5.5 h at 1 ms, beyond any calibration recording.
constexpr double kMaxGridSamples = 2e7;

bool increasing_finite_times(const TimeSeries& s) {
  for (std::size_t i = 0; i < s.time_s.size(); ++i) {
    if (!std::isfinite(s.time_s[i])) return false;
    if (i > 0 && !(s.time_s[i] > s.time_s[i - 1])) return false;
  }
  return true;
}

// Linear interpolation onto t0 + i * step, i < n; NaN outside the series, across a NaN
// neighbour or across a gap wider than max_gap_s (a lost track is no measurement).
std::vector<double> resample(const TimeSeries& s, double t0, double step, std::size_t n, double max_gap_s) {
  std::vector<double> out(n, kNaN);
  std::size_t j = 0;  // s.time_s[j] <= t < s.time_s[j + 1]
  for (std::size_t i = 0; i < n; ++i) {
    const double t = t0 + static_cast<double>(i) * step;
    if (t < s.time_s.front() || t > s.time_s.back()) continue;
    while (j + 1 < s.time_s.size() && s.time_s[j + 1] <= t) ++j;
    if (j + 1 >= s.time_s.size()) {
      out[i] = s.value[j];  // t is the last sample's time
      continue;
    }
    const double ta = s.time_s[j], tb = s.time_s[j + 1];
    if (tb - ta > max_gap_s) continue;
    const double a = s.value[j], b = s.value[j + 1];
    out[i] = a + (b - a) * (t - ta) / (tb - ta);  // NaN when either is NaN
  }
  return out;
}

double interpolate_at(const TimeSeries& s, double t) {
  const auto it = std::lower_bound(s.time_s.begin(), s.time_s.end(), t);
  if (it == s.time_s.end()) return kNaN;
  const auto k = static_cast<std::size_t>(it - s.time_s.begin());
  if (s.time_s[k] == t) return s.value[k];
  if (k == 0) return kNaN;
  const double ta = s.time_s[k - 1], tb = s.time_s[k];
  return s.value[k - 1] + (s.value[k] - s.value[k - 1]) * (t - ta) / (tb - ta);
}

// Normalised cross-correlation (Pearson) of f[i] with d[i - lag] over i in [i0, i1), on the
// pairs where both are finite; NaN when fewer than half the window is usable or one side is flat.
double ncc(const std::vector<double>& f, const std::vector<double>& d, std::ptrdiff_t i0, std::ptrdiff_t i1,
           std::ptrdiff_t lag) {
  double sf = 0, sd = 0, sff = 0, sdd = 0, sfd = 0;
  std::ptrdiff_t count = 0;
  const auto n = static_cast<std::ptrdiff_t>(d.size());
  for (std::ptrdiff_t i = i0; i < i1; ++i) {
    const std::ptrdiff_t k = i - lag;
    if (k < 0 || k >= n) continue;
    const double a = f[static_cast<std::size_t>(i)], b = d[static_cast<std::size_t>(k)];
    if (!std::isfinite(a) || !std::isfinite(b)) continue;
    sf += a;
    sd += b;
    sff += a * a;
    sdd += b * b;
    sfd += a * b;
    ++count;
  }
  if (count < 3 || 2 * count < i1 - i0) return kNaN;
  const double c = static_cast<double>(count);
  const double vf = sff - sf * sf / c, vd = sdd - sd * sd / c;
  if (!(vf > 0) || !(vd > 0)) return kNaN;
  return (sfd - sf * sd / c) / std::sqrt(vf * vd);
}

// The peak of a correlation curve over lags -L..L (index l + L) with a parabolic sub-step
// refinement, in steps; NaN when the maximum is at an end of the range (the true peak may lie
// beyond it), has a non-finite neighbour or is below min_peak.
double curve_peak(const std::vector<double>& curve, double min_peak, double* peak_value = nullptr) {
  std::size_t best = 0;
  double best_v = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < curve.size(); ++i)
    if (std::isfinite(curve[i]) && curve[i] > best_v) best_v = curve[i], best = i;
  if (peak_value) *peak_value = std::isfinite(best_v) ? best_v : kNaN;
  if (!std::isfinite(best_v) || best_v < min_peak || best == 0 || best + 1 >= curve.size()) return kNaN;
  const double ym = curve[best - 1], y0 = curve[best], yp = curve[best + 1];
  if (!std::isfinite(ym) || !std::isfinite(yp)) return kNaN;
  const double denom = ym - 2.0 * y0 + yp;
  const double delta = denom < 0 ? 0.5 * (ym - yp) / denom : 0.0;
  const auto lags = static_cast<double>((curve.size() - 1) / 2);
  return static_cast<double>(best) + std::clamp(delta, -0.5, 0.5) - lags;
}

// Two-sided 95 % Student t quantile for `dof` degrees of freedom.
double student_t95(int dof) {
  static const double table[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                 2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                 2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  if (dof < 1) return kNaN;
  if (dof <= 30) return table[dof - 1];
  return 1.960 + 2.4 / dof;  // within 0.002 of the exact quantile beyond 30
}

TimeOffsetResult failed(TimeOffsetStatus status, std::string message) {
  TimeOffsetResult r;
  r.status = status;
  r.message = std::move(message);
  return r;
}

}  // namespace

const char* to_string(TimeOffsetStatus s) {
  switch (s) {
    case TimeOffsetStatus::ok: return "ok";
    case TimeOffsetStatus::bad_input: return "bad input";
    case TimeOffsetStatus::not_enough_presses: return "not enough presses";
    case TimeOffsetStatus::no_clear_peak: return "no clear peak";
  }
  return "?";
}

// Press detection: hysteresis-free threshold at a fraction of the force's 99th percentile
// (robust to a single spike), intervals closer than min_press_s merged, short or weak ones dropped.
std::vector<cv::Vec2d> find_presses(const TimeSeries& force, const TimeOffsetOptions& o) {
  std::vector<cv::Vec2d> out;
  std::vector<double> finite;
  for (double v : force.value)
    if (std::isfinite(v)) finite.push_back(std::abs(v));
  if (finite.size() < 2 || force.time_s.size() != force.value.size()) return out;
  auto p99 = finite.begin() + static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(finite.size() - 1));
  std::nth_element(finite.begin(), p99, finite.end());
  const double threshold = o.press_fraction * *p99;
  if (!(*p99 >= o.min_press_force_n)) return out;
  struct Interval { double a, b, peak; };
  std::vector<Interval> raw;
  bool inside = false;
  for (std::size_t i = 0; i < force.value.size(); ++i) {
    const double v = std::abs(force.value[i]);
    const bool above = std::isfinite(v) && v > threshold;
    if (above && !inside) raw.push_back({force.time_s[i], force.time_s[i], v});
    if (above) {
      raw.back().b = force.time_s[i];
      raw.back().peak = std::max(raw.back().peak, v);
    }
    inside = above;
  }
  std::vector<Interval> merged;
  for (const auto& iv : raw) {
    if (!merged.empty() && iv.a - merged.back().b < o.min_press_s) {
      merged.back().b = iv.b;
      merged.back().peak = std::max(merged.back().peak, iv.peak);
    } else {
      merged.push_back(iv);
    }
  }
  for (const auto& iv : merged)
    if (iv.b - iv.a >= o.min_press_s && iv.peak >= o.min_press_force_n) out.emplace_back(iv.a, iv.b);
  return out;
}

// Principal axis (largest eigenvalue of the covariance) of the press-centred positions in each
// press's core: its force interval shrunk by the search range, so whatever the offset the
// positions used are in contact, where the tool moves only along the tissue normal.
TimeSeries press_depth_mm(const std::vector<double>& time_s, const std::vector<cv::Point3d>& mm,
                          const TimeSeries& force, const TimeOffsetOptions& o) {
  TimeSeries out;
  out.time_s = time_s;
  if (time_s.size() != mm.size()) return out;
  const auto presses = find_presses(force, o);
  cv::Matx33d cov = cv::Matx33d::zeros();
  std::vector<std::pair<cv::Vec3d, double>> core;  // centred position, force there
  for (const auto& p : presses) {
    const double m = std::min(o.max_offset_s, 0.25 * (p[1] - p[0]));
    std::vector<std::size_t> rows;
    cv::Vec3d mean(0, 0, 0);
    for (std::size_t i = 0; i < time_s.size(); ++i) {
      const cv::Point3d& q = mm[i];
      if (time_s[i] < p[0] + m || time_s[i] > p[1] - m || !std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.z))
        continue;
      rows.push_back(i);
      mean += cv::Vec3d(q.x, q.y, q.z);
    }
    if (rows.size() < 3) continue;
    mean *= 1.0 / static_cast<double>(rows.size());
    for (std::size_t i : rows) {
      const cv::Vec3d d = cv::Vec3d(mm[i].x, mm[i].y, mm[i].z) - mean;
      cov += d * d.t();
      core.emplace_back(d, interpolate_at(force, time_s[i]));
    }
  }
  if (core.size() < 3) return out;
  cv::Mat values, vectors;
  cv::eigen(cv::Mat(cov), values, vectors);  // descending eigenvalues
  cv::Vec3d axis(vectors.at<double>(0, 0), vectors.at<double>(0, 1), vectors.at<double>(0, 2));
  // Sign: deeper = larger, i.e. the depth rises with the force inside the presses.
  double fmean = 0;
  int nf = 0;
  for (const auto& c : core)
    if (std::isfinite(c.second)) fmean += c.second, ++nf;
  fmean = nf > 0 ? fmean / nf : 0.0;
  double s = 0;
  for (const auto& c : core)
    if (std::isfinite(c.second)) s += c.first.dot(axis) * (std::abs(c.second) - fmean);
  if (s < 0) axis = -axis;
  out.value.reserve(mm.size());
  for (const auto& q : mm) out.value.push_back(q.x * axis[0] + q.y * axis[1] + q.z * axis[2]);
  return out;
}

// Method: both series linearly resampled on one grid; for every press the Pearson
// correlation of |F|^(1/n) over its interval with the depth shifted by each lag in
// the search range; the offset is the parabolic-refined peak of the presses' mean curve.
//
// Uncertainty: the spread of the per-press peaks, as the half-width of the 95 % Student-t
// interval of their mean (with a camera-phase floor and the grid's quantisation, step /
// sqrt(12), in quadrature).
// Chosen over the mean curve's peak curvature because the curvature only says how sharp a
// press's shape is, not how well the camera's 33 ms sampling, the tracker's noise and each
// press's own dynamics pin its timing; the per-press estimates are independent measurements
// of all of that, and a bootstrap over 3-10 presses would reproduce the same spread less stably.
TimeOffsetResult estimate_time_offset(const TimeSeries& depth, const TimeSeries& force, const TimeOffsetOptions& o) {
  using S = TimeOffsetStatus;
  if (!(o.grid_step_s > 0) || !(o.max_offset_s >= 2 * o.grid_step_s) || !(o.max_gap_s > 0) || o.min_presses < 2 ||
      !(o.force_exponent >= 0.5 && o.force_exponent <= 3.0) || !(o.window_pad_s >= 0))
    return failed(S::bad_input, "options: need grid_step_s > 0, max_offset_s >= 2 steps, max_gap_s > 0, "
                                "min_presses >= 2, force_exponent in [0.5, 3], window_pad_s >= 0");
  if (depth.time_s.size() != depth.value.size() || depth.time_s.size() < 2)
    return failed(S::bad_input, "depth: needs at least 2 samples with one value per time");
  if (force.time_s.size() != force.value.size() || force.time_s.size() < 2)
    return failed(S::bad_input, "force: needs at least 2 samples with one value per time");
  if (!increasing_finite_times(depth)) return failed(S::bad_input, "depth: times are not finite and increasing");
  if (!increasing_finite_times(force)) return failed(S::bad_input, "force: times are not finite and increasing");

  TimeOffsetResult r;
  const auto presses = find_presses(force, o);
  r.presses_found = static_cast<int>(presses.size());
  if (r.presses_found < o.min_presses) {
    r.status = S::not_enough_presses;
    r.message = "not enough presses: found " + std::to_string(r.presses_found) + " in the force, need at least " +
                std::to_string(o.min_presses);
    return r;
  }
  const double t0 = std::min(depth.time_s.front(), force.time_s.front()) - o.max_offset_s;
  const double t1 = std::max(depth.time_s.back(), force.time_s.back()) + o.max_offset_s;
  const double samples = std::floor((t1 - t0) / o.grid_step_s) + 1;
  if (!(samples <= kMaxGridSamples))
    return failed(S::bad_input, "the recording is too long for a " + std::to_string(o.grid_step_s * 1e3) + " ms grid");
  const auto n = static_cast<std::size_t>(samples);
  const std::vector<double> f = resample(force, t0, o.grid_step_s, n, o.max_gap_s);
  const std::vector<double> d = resample(depth, t0, o.grid_step_s, n, o.max_gap_s);
  std::vector<double> fa(f.size());
  const double power = 1.0 / o.force_exponent;
  std::transform(f.begin(), f.end(), fa.begin(), [power](double v) { return std::pow(std::abs(v), power); });

  const auto lags = static_cast<std::ptrdiff_t>(std::lround(o.max_offset_s / o.grid_step_s));
  const auto index_of = [&](double t) {
    return std::clamp<std::ptrdiff_t>(static_cast<std::ptrdiff_t>(std::lround((t - t0) / o.grid_step_s)), 0,
                                      static_cast<std::ptrdiff_t>(n));
  };
  std::vector<double> mean_curve(static_cast<std::size_t>(2 * lags + 1), 0.0);
  std::vector<double> used;
  r.press_offset_s.assign(presses.size(), kNaN);
  for (std::size_t p = 0; p < presses.size(); ++p) {
    const std::ptrdiff_t i0 = index_of(presses[p][0] - o.window_pad_s), i1 = index_of(presses[p][1] + o.window_pad_s);
    std::vector<double> curve(mean_curve.size());
    for (std::ptrdiff_t l = -lags; l <= lags; ++l) curve[static_cast<std::size_t>(l + lags)] = ncc(fa, d, i0, i1, l);
    const double peak = curve_peak(curve, o.min_peak_ncc);
    if (!std::isfinite(peak) || std::any_of(curve.begin(), curve.end(), [](double v) { return !std::isfinite(v); }))
      continue;
    r.press_offset_s[p] = peak * o.grid_step_s;
    used.push_back(r.press_offset_s[p]);
    for (std::size_t k = 0; k < curve.size(); ++k) mean_curve[k] += curve[k];
  }
  r.presses_used = static_cast<int>(used.size());
  if (r.presses_used < o.min_presses) {
    r.status = S::no_clear_peak;
    r.message = "no clear peak: " + std::to_string(r.presses_used) + " of " + std::to_string(r.presses_found) +
                " presses correlate with the depth (peak >= " + std::to_string(o.min_peak_ncc).substr(0, 4) +
                " inside +/-" + std::to_string(o.max_offset_s).substr(0, 5) + " s), need " + std::to_string(o.min_presses);
    return r;
  }
  for (double& v : mean_curve) v /= static_cast<double>(used.size());
  const double peak = curve_peak(mean_curve, o.min_peak_ncc, &r.peak_ncc);
  if (!std::isfinite(peak)) {
    r.status = S::no_clear_peak;
    r.message = "no clear peak: the presses' mean correlation peaks at the edge of +/-" +
                std::to_string(o.max_offset_s).substr(0, 5) + " s or below " + std::to_string(o.min_peak_ncc).substr(0, 4);
    return r;
  }
  r.offset_s = peak * o.grid_step_s;
  double mean = 0;
  for (double v : used) mean += v;
  mean /= static_cast<double>(used.size());
  double ss = 0;
  for (double v : used) ss += (v - mean) * (v - mean);
  const double se = std::sqrt(ss / static_cast<double>(used.size() - 1) / static_cast<double>(used.size()));
  const double half_width = student_t95(r.presses_used - 1) * se;
  // A floor the spread cannot show: presses sampled at the same camera phase (a steady
  // operator pressing every whole number of frames, as the simulator's does) share the error
  // of interpolating the depth between frames. Over all phases of a frame it stays below 0.01
  // of the frame interval on the simulator (time_offset_test, CameraPhase); the floor is 5x that.
  std::vector<double> dt;
  for (std::size_t i = 1; i < depth.time_s.size(); ++i) dt.push_back(depth.time_s[i] - depth.time_s[i - 1]);
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const double phase_floor = 0.05 * dt[dt.size() / 2];
  r.uncertainty_s = std::sqrt(half_width * half_width + phase_floor * phase_floor +
                              o.grid_step_s * o.grid_step_s / 12.0);
  r.status = S::ok;
  return r;
}

}  // namespace palpation::pipeline
