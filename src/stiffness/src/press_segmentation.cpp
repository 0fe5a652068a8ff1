#include "stiffness/press_segmentation.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {

std::string press_flags_to_string(unsigned flags) {
  if (flags == kPressOk) return "ok";
  std::string s;
  auto add = [&](unsigned f, const char* name) {
    if (flags & f) s += (s.empty() ? "" : "|") + std::string(name);
  };
  add(kPressWeak, "weak");
  add(kPressTruncated, "truncated");
  add(kPressDouble, "double_press");
  add(kPressTooHard, "too_hard");
  add(kPressTooSoft, "too_soft");
  return s;
}

PressEvent press_without_curves(const PressEvent& press) {
  PressEvent p;
  p.index = press.index;
  p.flags = press.flags;
  p.t_contact_s = press.t_contact_s;
  p.t_peak_s = press.t_peak_s;
  p.t_release_s = press.t_release_s;
  p.tare_n = press.tare_n;
  p.peak_force_n = press.peak_force_n;
  p.contact_px = press.contact_px;
  p.contact_mm = press.contact_mm;
  p.direction = press.direction;
  p.direction_spread = press.direction_spread;
  p.onset = press.onset;
  p.peak = press.peak;
  p.release = press.release;
  return p;
}

double force_baseline(const std::vector<double>& force_n, double sigma_n) {
  if (force_n.empty()) return std::nan("");
  double b = quantile_value(force_n, force_n.size() / 10);
  const double band = std::max(3.0 * sigma_n, 1e-6);
  std::vector<double> quiet;
  quiet.reserve(force_n.size());
  for (int it = 0; it < 5; ++it) {
    quiet.clear();
    for (double f : force_n)
      if (std::abs(f - b) <= band) quiet.push_back(f);
    if (quiet.empty()) break;
    const double nb = median(quiet);
    if (std::abs(nb - b) < 1e-9) break;
    b = nb;
  }
  return b;
}

cv::Vec3d principal_direction(const std::vector<cv::Point3d>& points, double* spread) {
  if (points.size() < 2) {
    if (spread) *spread = std::nan("");
    return cv::Vec3d(0, 0, 1);
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += Eigen::Vector3d(p.x, p.y, p.z);
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    Eigen::Vector3d d = Eigen::Vector3d(p.x, p.y, p.z) - mean;
    c += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(c);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0);  // ascending
  const Eigen::Vector3d v = es.eigenvectors().col(2);
  if (spread) *spread = ev(2) > 0 ? std::sqrt(ev(0) + ev(1)) / std::sqrt(ev(2)) : std::nan("");
  return cv::Vec3d(v(0), v(1), v(2));
}

namespace {

// Hysteresis threshold on the tared force: contact starts above `on`, ends below `off`.
std::vector<Contact> hysteresis_contacts(const std::vector<double>& f, double on, double off) {
  std::vector<Contact> out;
  bool in = false;
  std::size_t start = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    if (!in && f[i] > on) {
      in = true;
      // the press began where the force left the release level
      start = i;
      while (start > 0 && f[start - 1] > off) --start;
    } else if (in && f[i] < off) {
      in = false;
      out.push_back({start, i});
    }
  }
  if (in) out.push_back({start, f.size()});
  return out;
}

std::vector<Contact> merge_close(const std::vector<Contact>& c, const std::vector<double>& t, double gap_s) {
  std::vector<Contact> out;
  for (const auto& x : c) {
    if (!out.empty() && t[x.begin] - t[out.back().end - 1] < gap_s) {
      out.back().end = x.end;
    } else {
      out.push_back(x);
    }
  }
  return out;
}

// Number of force peaks with a prominence above `p` (a press that relaxes and presses again).
int count_prominent_peaks(const std::vector<double>& f, std::size_t a, std::size_t b, double p) {
  if (a >= b) return 0;
  int count = 1;
  bool rising = true;
  double hi = f[a], lo = f[a];
  for (std::size_t i = a; i < b; ++i) {
    if (rising) {
      if (f[i] > hi) hi = f[i];
      else if (f[i] < hi - p) { rising = false; lo = f[i]; }
    } else {
      if (f[i] < lo) lo = f[i];
      else if (f[i] > lo + p) { ++count; rising = true; hi = f[i]; }
    }
  }
  return count;
}

// segment_presses needs a sorted, finite log; prepare_log makes one.
Status check_log(const PalpationLog& log) {
  const std::size_t n = log.size();
  if (log.force_n.size() != n || log.tool_mm.size() != n || log.image_px.size() != n)
    return Status::failure("log columns have different lengths");
  for (std::size_t i = 1; i < n; ++i)
    if (!(log.time_s[i] > log.time_s[i - 1]))
      return Status::failure("time_s not strictly increasing at sample " + std::to_string(i) +
                             " (prepare_log sorts and de-duplicates)");
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(log.force_n[i]) || !std::isfinite(log.tool_mm[i].x) || !std::isfinite(log.tool_mm[i].y) ||
        !std::isfinite(log.tool_mm[i].z))
      return Status::failure("non-finite value at sample " + std::to_string(i) + " (prepare_log removes them)");
  return Status::success();
}

Segmentation too_short_log() {
  Segmentation seg;
  seg.warnings.push_back("no presses found: log too short");
  return seg;
}

}  // namespace

ForceStatistics force_statistics(const std::vector<double>& force_n, const SegmentationOptions& o) {
  ForceStatistics s;
  s.noise_sigma_n = robust_noise_sigma(force_n);
  s.baseline_n = force_baseline(force_n, s.noise_sigma_n);
  s.contact_threshold_n = std::max(o.min_contact_n, o.contact_sigma * s.noise_sigma_n);
  s.release_level_n = o.release_hysteresis * s.contact_threshold_n;
  s.onset_level_n = std::max(o.onset_sigma * s.noise_sigma_n, 0.02 * s.contact_threshold_n);
  return s;
}

std::vector<Contact> find_contacts(const std::vector<double>& time_s, const std::vector<double>& force_n,
                                   const ForceStatistics& s, const SegmentationOptions& o) {
  std::vector<double> tared(force_n.size());
  for (std::size_t i = 0; i < force_n.size(); ++i) tared[i] = force_n[i] - s.baseline_n;
  std::vector<Contact> contacts = merge_close(hysteresis_contacts(tared, s.contact_threshold_n, s.release_level_n), time_s, o.merge_gap_s);
  // A spike of a sample or a few is noise (or a glitch of the interrogator), not a contact.
  const std::size_t n = time_s.size();
  contacts.erase(std::remove_if(contacts.begin(), contacts.end(),
                                [&](const Contact& c) { return c.end < n && time_s[c.end - 1] - time_s[c.begin] < o.min_contact_s; }),
                 contacts.end());
  return contacts;
}

namespace {

// Local tare from the quiet window before the press (FBG baselines drift with temperature).
double local_tare_n(const PalpationLog& log, std::size_t begin, std::size_t prev_end, const ForceStatistics& s,
                    const SegmentationOptions& o) {
  std::vector<double> quiet;
  for (std::size_t i = begin; i-- > prev_end;) {
    if (log.time_s[begin] - log.time_s[i] > o.tare_window_s) break;
    if (log.force_n[i] - s.baseline_n < s.release_level_n) quiet.push_back(log.force_n[i]);
  }
  return quiet.size() >= 5 ? median(quiet) : s.baseline_n;
}

// Pressing direction: principal axis of the motion while loaded (samples i0..ir), pointing
// into the tissue (towards the position at the force peak); the event's depth along it.
void fill_depth(const PalpationLog& log, std::size_t i0, std::size_t ir, std::size_t a, std::size_t b,
                const SegmentationOptions& o, PressEvent& ev) {
  std::vector<cv::Point3d> loaded(log.tool_mm.begin() + static_cast<long>(i0), log.tool_mm.begin() + static_cast<long>(ir) + 1);
  ev.direction = principal_direction(loaded, &ev.direction_spread);
  const cv::Point3d d = log.tool_mm[a + ev.peak] - log.tool_mm[i0];
  if (ev.direction.dot(cv::Vec3d(d.x, d.y, d.z)) < 0) ev.direction = -ev.direction;
  for (std::size_t i = a; i <= b; ++i) {
    const cv::Point3d r = log.tool_mm[i] - log.tool_mm[i0];
    ev.depth_mm.push_back(ev.direction.dot(cv::Vec3d(r.x, r.y, r.z)));
  }
  auto sm = smooth_local_polynomial(ev.time_s, ev.depth_mm, o.depth_smoothing);
  ev.depth_smooth_mm = std::move(sm.value);
  ev.velocity_mm_s = std::move(sm.derivative);
}

// The operator's peak against the target force.
unsigned peak_force_flags(double peak_force_n, const SegmentationOptions& o) {
  if (peak_force_n < o.min_peak_fraction * o.target_force_n) return kPressWeak;
  if (peak_force_n > o.target_force_n + o.target_tolerance_n) return kPressTooHard;
  if (peak_force_n < o.target_force_n - o.target_tolerance_n) return kPressTooSoft;
  return 0;
}

}  // namespace

BuiltPress build_press(const PalpationLog& log, const Contact& c, const PressLimits& limits, const ForceStatistics& s,
                       const SegmentationOptions& o) {
  const std::size_t n = log.size();
  const std::size_t prev_end = limits.first, next_begin = limits.next_begin;
  const double onset_level = s.onset_level_n;
  BuiltPress out;
  PressEvent& ev = out.event;
  // The log cut the press: it was already in contact at the first sample, or still at the last.
  if ((c.begin == 0 && !limits.rest_before_log) || c.end >= n) ev.flags |= kPressTruncated;
  ev.tare_n = local_tare_n(log, c.begin, prev_end, s, o);

  // Onset: back from where the force left the release level to where it is within the noise.
  std::size_t i0 = c.begin;
  while (i0 > prev_end && log.force_n[i0 - 1] - ev.tare_n > onset_level) --i0;
  std::size_t ir = c.end;
  while (ir + 1 < next_begin && log.force_n[ir] - ev.tare_n > onset_level) ++ir;
  ir = std::min(ir, n - 1);

  // Stored window.
  std::size_t a = i0;
  while (a > prev_end && log.time_s[i0] - log.time_s[a - 1] <= o.pre_contact_s) --a;
  std::size_t b = ir;
  while (b + 1 < next_begin && log.time_s[b + 1] - log.time_s[ir] <= o.post_release_s) ++b;
  out.window_begin = a;
  out.window_end = b + 1;

  for (std::size_t i = a; i <= b; ++i) {
    ev.time_s.push_back(log.time_s[i]);
    ev.force_n.push_back(log.force_n[i] - ev.tare_n);
    ev.image_px.push_back(log.image_px[i]);
  }
  ev.force_smooth_n = smooth_local_polynomial(ev.time_s, ev.force_n, o.force_smoothing).value;
  ev.onset = i0 - a;
  ev.release = ir - a;
  ev.peak = ev.onset;
  for (std::size_t k = ev.onset; k <= ev.release; ++k)
    if (ev.force_smooth_n[k] > ev.force_smooth_n[ev.peak]) ev.peak = k;
  ev.peak_force_n = ev.force_smooth_n[ev.peak];
  ev.t_contact_s = ev.time_s[ev.onset];
  ev.t_peak_s = ev.time_s[ev.peak];
  ev.t_release_s = ev.time_s[ev.release];
  ev.contact_px = log.image_px[i0];
  ev.contact_mm = log.tool_mm[i0];

  // Merged contacts are a double press only if the second one is a real press (prominent
  // peak): a brief re-touch at the end of the unloading, when viscous tissue catches up with a
  // retracting tool, is not.
  if (count_prominent_peaks(ev.force_smooth_n, ev.onset, ev.release + 1,
                            std::max(o.double_press_prominence * ev.peak_force_n, 10.0 * s.noise_sigma_n)) >= 2)
    ev.flags |= kPressDouble;
  fill_depth(log, i0, ir, a, b, o, ev);
  ev.flags |= peak_force_flags(ev.peak_force_n, o);
  return out;
}

bool is_retouch(const PressEvent& press, const PressEvent& previous, const SegmentationOptions& o) {
  const double gap_s = press.t_contact_s - previous.t_release_s;
  return gap_s >= 0 && gap_s < o.retouch_window_s && press.peak_force_n < o.retouch_peak_fraction * previous.peak_force_n;
}

Result<Segmentation> segment_presses(const PalpationLog& log, const ForceStatistics& stats, const SegmentationOptions& o) {
  if (auto ok = check_log(log); !ok) return Result<Segmentation>::failure(ok.error());
  const std::size_t n = log.size();
  if (n < 3) return too_short_log();
  Segmentation seg;
  seg.noise_sigma_n = stats.noise_sigma_n;
  seg.baseline_n = stats.baseline_n;
  seg.contact_threshold_n = stats.contact_threshold_n;
  const auto contacts = find_contacts(log.time_s, log.force_n, stats, o);
  if (contacts.empty()) {
    seg.warnings.push_back("no presses found: force never rose " + std::to_string(stats.contact_threshold_n) +
                           " N above the tare");
    return seg;
  }
  std::size_t prev_end = 0;  // events never reach into the previous one
  for (std::size_t ci = 0; ci < contacts.size(); ++ci) {
    const std::size_t next_begin = ci + 1 < contacts.size() ? contacts[ci + 1].begin : n;
    BuiltPress built = build_press(log, contacts[ci], {prev_end, next_begin, false}, stats, o);
    prev_end = built.window_end;
    if (!seg.presses.empty() && is_retouch(built.event, seg.presses.back(), o)) continue;
    built.event.index = static_cast<int>(seg.presses.size()) + 1;
    seg.presses.push_back(std::move(built.event));
  }
  return seg;
}

Result<Segmentation> segment_presses(const PalpationLog& log, const SegmentationOptions& o) {
  if (auto ok = check_log(log); !ok) return Result<Segmentation>::failure(ok.error());
  if (log.size() < 3) return too_short_log();
  return segment_presses(log, force_statistics(log.force_n, o), o);
}

}  // namespace palpation::stiffness
