#pragma once
// The analysis of a whole surface-tracking run (what `palpation surface` and the workstation
// report): per template the displacement, its Welch PSD with the respiratory and cardiac
// peaks, and both predictors' NRMSE (thesis fig. 3.5-3.11); per pair the strain series and
// swing, ranked (fig. 3.14, 3.16); over a scan region the damping map and the stiff region.

#include "surface/motion_analysis.h"
#include "surface/strain.h"
#include "surface/surface_tracker.h"

#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace palpation::surface {

struct SurfaceAnalysisOptions {
  // Frames left out of the prediction NRMSE at the start (the filters converge): 2 s at 30 fps.
  int warm_up_frames = 60;
  WelchOptions welch;
  PeakOptions peaks;
  MotionBands bands;
  DampingMapOptions damping;
  int min_strain_samples = 10;
};

struct AxisReport {
  Spectrum psd;                     // of the displacement (lost frames interpolated)
  std::vector<SpectralPeak> peaks;  // strongest first
  MotionComponents components;
  double nrmse_bmflc = std::numeric_limits<double>::quiet_NaN();  // inter-frame displacement prediction (NaN: too short)
  double nrmse_cv = std::numeric_limits<double>::quiet_NaN();
  double displacement_range_px = std::numeric_limits<double>::quiet_NaN();
};

struct TemplateReport {
  int index = 0;
  cv::Point2d reference_px;
  int ok = 0, lost = 0, reacquired = 0;
  std::map<std::string, int> loss_reasons;  // lost frames per reason (tracking::to_string(LossReason))
  AxisReport x, y;
  bool analysed = false;  // false when too few tracked frames for a spectrum
};

struct PairReport {
  PairStrain strain;             // swing, damping, rank
  std::vector<double> series;    // eq. 3.18 per frame (NaN where either template is lost)
};

struct SurfaceReport {
  std::vector<TemplateReport> templates;
  std::vector<PairReport> pairs;
  std::optional<DampingMap> map;  // when a scan region was given
  std::vector<std::string> warnings;
};

// frames[k][i]: template i's sample in frame k (frame 0 = initialisation), frame rate fps.
// scan_region: the region the damping map covers (empty: no map).
SurfaceReport analyze_surface(const std::vector<std::vector<TemplateSample>>& frames, double fps,
                              const std::vector<TemplatePair>& pairs, const cv::Rect2d& scan_region,
                              const SurfaceAnalysisOptions& options = {});

}  // namespace palpation::surface
