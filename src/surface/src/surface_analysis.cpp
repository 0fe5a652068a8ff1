#include "surface/surface_analysis.h"

#include <core/numbers.h>

#include <cmath>
#include <limits>

namespace palpation::surface {

namespace {
using numbers::kNaN;

// Prediction errors of one predictor on one axis: the predicted inter-frame displacement
// (forecast - previous measured position) against the measured one, after the warm-up.
double prediction_nrmse(const std::vector<std::vector<TemplateSample>>& frames, std::size_t i, int axis, bool bmflc,
                        int warm_up) {
  std::vector<double> predicted, measured;
  for (std::size_t k = static_cast<std::size_t>(std::max(1, warm_up + 1)); k < frames.size(); ++k) {
    const TemplateSample& prev = frames[k - 1][i];
    const TemplateSample& now = frames[k][i];
    if (!prev.has_position() || now.status != TrackStatus::ok) continue;
    const cv::Point2d f = bmflc ? now.predicted_bmflc_px : now.predicted_cv_px;
    const double p = axis == 0 ? f.x - prev.position_px.x : f.y - prev.position_px.y;
    const double m = axis == 0 ? now.position_px.x - prev.position_px.x : now.position_px.y - prev.position_px.y;
    predicted.push_back(p);
    measured.push_back(m);
  }
  return nrmse(predicted, measured);
}
}  // namespace

SurfaceReport analyze_surface(const std::vector<std::vector<TemplateSample>>& frames, double fps,
                              const std::vector<TemplatePair>& pairs, const cv::Rect2d& scan_region,
                              const SurfaceAnalysisOptions& o) {
  SurfaceReport r;
  const std::size_t count = frames.empty() ? 0 : frames.front().size();
  if (static_cast<int>(frames.size()) <= o.warm_up_frames + 2)
    r.warnings.push_back("the input has " + std::to_string(frames.size()) + " frames, not more than the predictors' " +
                         std::to_string(o.warm_up_frames) + "-frame warm-up: no prediction NRMSE");
  std::vector<std::vector<cv::Point2d>> tracks(count);
  for (std::size_t i = 0; i < count; ++i) {
    TemplateReport t;
    t.index = static_cast<int>(i);
    t.reference_px = frames.front()[i].position_px;
    std::vector<double> xs, ys;
    for (const auto& f : frames) {
      const TemplateSample& s = f[i];
      t.ok += s.status == TrackStatus::ok;
      t.lost += s.status == TrackStatus::lost;
      if (s.status == TrackStatus::lost) ++t.loss_reasons[tracking::to_string(s.reason)];
      t.reacquired += s.status == TrackStatus::reacquired;
      const bool has = s.has_position();
      tracks[i].push_back(has ? s.position_px : cv::Point2d(kNaN, kNaN));
      xs.push_back(has ? s.position_px.x - t.reference_px.x : kNaN);
      ys.push_back(has ? s.position_px.y - t.reference_px.y : kNaN);
    }
    AxisReport* axes[2] = {&t.x, &t.y};
    const std::vector<double>* series[2] = {&xs, &ys};
    t.analysed = true;
    for (int a = 0; a < 2; ++a) {
      AxisReport& ax = *axes[a];
      auto psd = welch_psd(*series[a], fps, o.welch);
      if (!psd.ok()) {
        t.analysed = false;
        continue;
      }
      ax.psd = std::move(*psd);
      ax.peaks = dominant_peaks(ax.psd, o.peaks);
      ax.components = split_components(ax.psd, ax.peaks, o.bands);
      double lo = 1e300, hi = -1e300;
      for (double v : *series[a])
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
      ax.displacement_range_px = hi >= lo ? hi - lo : kNaN;
      ax.nrmse_bmflc = prediction_nrmse(frames, i, a, true, o.warm_up_frames);
      ax.nrmse_cv = prediction_nrmse(frames, i, a, false, o.warm_up_frames);
    }
    if (!t.analysed)
      r.warnings.push_back("template " + std::to_string(i) + ": too few tracked frames for a spectrum");
    if (t.ok + t.reacquired < static_cast<int>(frames.size()) / 2)
      r.warnings.push_back("template " + std::to_string(i) + " was lost in " + std::to_string(t.lost) + " of " +
                           std::to_string(frames.size()) + " frames");
    r.templates.push_back(std::move(t));
  }
  std::vector<StrainSwing> swings;
  std::vector<cv::Point2d> mids;
  std::vector<std::vector<double>> series;
  for (const TemplatePair& p : pairs) {
    if (p.a < 0 || p.b < 0 || static_cast<std::size_t>(p.a) >= count || static_cast<std::size_t>(p.b) >= count) {
      series.emplace_back(frames.size(), kNaN);
      swings.push_back(strain_swing(series.back()));
      mids.emplace_back(kNaN, kNaN);
      continue;
    }
    series.push_back(lateral_strain(tracks[static_cast<std::size_t>(p.a)], tracks[static_cast<std::size_t>(p.b)]));
    swings.push_back(strain_swing(series.back()));
    cv::Point2d mid(kNaN, kNaN);
    for (std::size_t k = 0; k < frames.size(); ++k)
      if (std::isfinite(series.back()[k])) {
        mid = (tracks[static_cast<std::size_t>(p.a)][k] + tracks[static_cast<std::size_t>(p.b)][k]) * 0.5;
        break;
      }
    mids.push_back(mid);
  }
  const auto ranked = rank_pairs(pairs, swings, mids, o.min_strain_samples);
  for (std::size_t p = 0; p < ranked.size(); ++p) r.pairs.push_back(PairReport{ranked[p], std::move(series[p])});
  if (scan_region.area() > 0) {
    r.map = damping_map(scan_region, ranked, o.damping);
    if (!r.map->stiff.found) r.warnings.push_back("scan region: " + r.map->stiff.reason);
  }
  return r;
}

}  // namespace palpation::surface
