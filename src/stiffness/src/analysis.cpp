#include "stiffness/analysis.h"

#include "stiffness/smoothing.h"

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {

const char* to_string(AnalysisStatus s) {
  switch (s) {
    case AnalysisStatus::Contrast: return "contrast";
    case AnalysisStatus::NoContrast: return "no_contrast";
    case AnalysisStatus::TooFewPoints: return "too_few_points";
    case AnalysisStatus::NoPresses: return "no_presses";
  }
  return "?";
}

double depth_at_force(const std::vector<double>& f, const std::vector<double>& d, std::size_t begin, std::size_t end,
                      double target_n) {
  for (std::size_t k = begin; k <= end && k < f.size(); ++k) {
    if (f[k] < target_n) continue;
    if (k == begin) return d[k];
    const double a = (target_n - f[k - 1]) / (f[k] - f[k - 1]);
    return d[k - 1] + a * (d[k] - d[k - 1]);
  }
  return std::nan("");
}

namespace {

// Local power law F ~ x^m fitted to the top of the loading curve, to carry the depth from a
// peak just short of the target up to it.
double extrapolate_depth(const std::vector<double>& f, const std::vector<double>& d, std::size_t begin,
                         std::size_t peak, double target_n) {
  const double fp = f[peak], dp = d[peak];
  if (!(fp > 0) || !(dp > 0)) return std::nan("");
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int m = 0;
  for (std::size_t k = begin; k <= peak; ++k) {
    if (f[k] < 0.5 * fp || d[k] <= 0) continue;
    const double lx = std::log(d[k]), ly = std::log(f[k]);
    sx += lx; sy += ly; sxx += lx * lx; sxy += lx * ly;
    ++m;
  }
  if (m < 4 || m * sxx - sx * sx <= 1e-12) return std::nan("");
  const double slope = (m * sxy - sx * sy) / (m * sxx - sx * sx);
  if (!(slope > 0.2) || slope > 5) return std::nan("");
  return dp * std::pow(target_n / fp, 1.0 / slope);
}

}  // namespace

double elastic_depth_at(double depth_mm, double force_n, double target_n, double n) {
  if (!(depth_mm > 0) || !(force_n > 0) || !(target_n > 0) || !(n > 0)) return std::nan("");
  return depth_mm * std::pow(target_n / force_n, 1.0 / n);  // F = K x^n through (depth, force)
}

PointAnalysis analyze_press(const PressEvent& press, const AnalysisOptions& o) {
  PointAnalysis pa;
  pa.press = press;
  const auto& e = press;
  // Loading phase for the fits: the pre-contact stretch and onset .. peak.
  std::vector<double> d(e.depth_smooth_mm.begin(), e.depth_smooth_mm.begin() + static_cast<long>(e.peak) + 1);
  std::vector<double> v(e.velocity_mm_s.begin(), e.velocity_mm_s.begin() + static_cast<long>(e.peak) + 1);
  std::vector<double> f(e.force_n.begin(), e.force_n.begin() + static_cast<long>(e.peak) + 1);
  if (!press_rejected(e.flags)) {
    pa.hc = fit_hunt_crossley(d, v, f, o.hunt_crossley);
    pa.contact_offset_mm = (o.place_contact_by_fit && pa.hc.ok() && o.hunt_crossley.fit_contact_offset)
                               ? pa.hc.contact_offset_mm : 0.0;
    pa.kv = fit_kelvin_voigt(d, v, f, pa.contact_offset_mm);
  }
  pa.indentation_mm.resize(e.depth_smooth_mm.size());
  for (std::size_t i = 0; i < e.depth_smooth_mm.size(); ++i) pa.indentation_mm[i] = e.depth_smooth_mm[i] - pa.contact_offset_mm;
  if (press_rejected(e.flags)) return pa;
  // The tool touched where the indentation crosses zero, usually a little before the force
  // onset: the image position there, interpolated between samples.
  for (std::size_t k = e.onset + 1; k-- > 1;) {
    if (pa.indentation_mm[k - 1] <= 0.0 && pa.indentation_mm[k] > 0.0) {
      const double a = -pa.indentation_mm[k - 1] / (pa.indentation_mm[k] - pa.indentation_mm[k - 1]);
      pa.press.contact_px = e.image_px[k - 1] + (e.image_px[k] - e.image_px[k - 1]) * a;
      pa.press.t_contact_s = e.time_s[k - 1] + a * (e.time_s[k] - e.time_s[k - 1]);
      break;
    }
  }

  // Maximum indentation (thesis 2.5.1): robust, unlike the depth at the force peak, which
  // wanders along the flat top of the force curve with the noise.
  const auto deepest = std::max_element(pa.indentation_mm.begin() + static_cast<long>(e.onset),
                                        pa.indentation_mm.begin() + static_cast<long>(e.release) + 1);
  pa.d_max_mm = *deepest;
  const double target = o.segmentation.target_force_n;
  // The top of the loading curve (AnalysisOptions::elastic_top_band_mm): medians of depth and
  // force over the loading samples near the deepest indentation.
  {
    const std::size_t turn = static_cast<std::size_t>(deepest - pa.indentation_mm.begin());
    std::vector<double> top_d, top_f;
    for (std::size_t k = e.onset; k <= turn; ++k)
      if (pa.indentation_mm[k] >= pa.d_max_mm - o.elastic_top_band_mm) {
        top_d.push_back(pa.indentation_mm[k]);
        top_f.push_back(e.force_smooth_n[k]);
      }
    pa.top_depth_mm = median(top_d);
    pa.top_force_n = median(top_f);
  }
  pa.elastic_n = o.elastic_n > 0 ? o.elastic_n
                 : (pa.hc.ok() && pa.hc.n >= o.elastic_n_min && pa.hc.n <= o.elastic_n_max) ? pa.hc.n
                                                                                               : 1.5;
  pa.elastic_depth_mm = elastic_depth_at(pa.top_depth_mm, pa.top_force_n, target, pa.elastic_n);
  if (pa.hc.ok() && pa.hc.k > 0 && pa.hc.n > 0) pa.hc_depth_mm = std::pow(target / pa.hc.k, 1.0 / pa.hc.n);
  pa.depth_at_target_mm = depth_at_force(e.force_smooth_n, pa.indentation_mm, e.onset, e.peak, target);
  if (!std::isfinite(pa.depth_at_target_mm) && e.peak_force_n >= target - o.max_extrapolation_n) {
    pa.depth_at_target_mm = extrapolate_depth(e.force_smooth_n, pa.indentation_mm, e.onset, e.peak, target);
    pa.depth_extrapolated = std::isfinite(pa.depth_at_target_mm);
  }
  switch (o.feature) {
    case Feature::DepthAtTarget: pa.feature = pa.depth_at_target_mm; break;
    case Feature::DMax: pa.feature = pa.d_max_mm; break;
    case Feature::HcK: pa.feature = pa.hc.ok() ? pa.hc.k : std::nan(""); break;
    case Feature::ElasticDepth: pa.feature = pa.elastic_depth_mm; break;
    case Feature::HcDepth: pa.feature = pa.hc_depth_mm; break;
  }
  if (!(pa.feature > 0)) pa.feature = std::nan("");
  return pa;
}

AnalysisOptions resolved_options(const AnalysisOptions& options) {
  AnalysisOptions o = options;
  if (o.contrast.homogeneous_cv < 0) o.contrast.homogeneous_cv = o.feature == Feature::HcK ? 0.15 : 0.08;
  return o;
}

std::string point_warning(const PressEvent& press, const PointAnalysis& p, Feature feature) {
  if (press.flags != kPressOk)
    return "press " + std::to_string(press.index) + " at t=" + std::to_string(press.t_contact_s) +
           " s: " + press_flags_to_string(press.flags) + (press_rejected(press.flags) ? " (not grouped)" : "");
  if (!p.used()) return "press " + std::to_string(press.index) + ": no " + to_string(feature) + " value (not grouped)";
  return {};
}

void group_and_map_points(PalpationAnalysis& out, cv::Size image_size, const AnalysisOptions& options) {
  const AnalysisOptions o = resolved_options(options);
  out.feature = o.feature;
  out.target_force_n = o.segmentation.target_force_n;
  out.rectangle.reset();
  if (out.points.empty()) {
    out.status = AnalysisStatus::NoPresses;
    out.message = "no presses found";
    out.grouping = Grouping{};
    out.regions = RegionEstimate{};
    out.regions.image_size = image_size;
    out.regions.palpated_mask = cv::Mat::zeros(image_size, CV_8U);
    out.regions.stiff_mask = cv::Mat::zeros(image_size, CV_8U);
    return;
  }
  std::vector<double> values;
  std::vector<cv::Point2d> px;
  for (const auto& p : out.points) {
    values.push_back(p.feature);
    px.push_back(p.press.contact_px);  // the fitted contact, where the point is reported and drawn
  }
  out.grouping = group_points(values, o.feature, o.kmeans, o.contrast);
  for (std::size_t i = 0; i < out.points.size(); ++i) {
    out.points[i].cls = out.grouping.cls[i];
    out.points[i].cluster = out.grouping.cluster_of[i];
  }
  out.message = out.grouping.message;
  switch (out.grouping.status) {
    case GroupingStatus::Contrast: out.status = AnalysisStatus::Contrast; break;
    case GroupingStatus::NoContrast:
    case GroupingStatus::AllIdentical: out.status = AnalysisStatus::NoContrast; break;
    case GroupingStatus::TooFewPoints: out.status = AnalysisStatus::TooFewPoints; break;
  }
  if (image_size.width <= 0 || image_size.height <= 0) {
    out.regions = RegionEstimate{};
    out.regions.image_size = image_size;
  } else {
    out.regions = estimate_regions(px, values, out.grouping, image_size, o.region);
  }
  if (out.contrast()) out.rectangle = thesis_rectangle(px, out.grouping.cls);
}

Result<PalpationAnalysis> analyze_palpation(const PalpationLog& log, cv::Size image_size, const AnalysisOptions& options) {
  if (image_size.width <= 0 || image_size.height <= 0)
    return Result<PalpationAnalysis>::failure("image size " + std::to_string(image_size.width) + "x" +
                                              std::to_string(image_size.height) + " is empty");
  const AnalysisOptions o = resolved_options(options);
  auto seg = segment_presses(log, o.segmentation);
  if (!seg) return Result<PalpationAnalysis>::failure(seg.error());
  PalpationAnalysis out;
  out.segmentation = std::move(seg.value());
  out.warnings = out.segmentation.warnings;
  for (const auto& press : out.segmentation.presses) {
    out.points.push_back(analyze_press(press, o));
    if (auto w = point_warning(press, out.points.back(), o.feature); !w.empty()) out.warnings.push_back(std::move(w));
  }
  group_and_map_points(out, image_size, o);
  return out;
}

}  // namespace palpation::stiffness
