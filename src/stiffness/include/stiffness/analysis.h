#pragma once
// The whole stiffness analysis of one palpation log (thesis 2.5-2.6): presses -> per-point
// depth, d_max, depth at the target force, Hunt-Crossley and Kelvin-Voigt fits -> k-means
// grouping with a contrast decision -> stiff regions on the image and the thesis rectangle.

#include <core/result.h>
#include <stiffness/contact_model.h>
#include <stiffness/grouping.h>
#include <stiffness/palpation_log.h>
#include <stiffness/press_segmentation.h>
#include <stiffness/region.h>

#include <opencv2/core.hpp>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace palpation::stiffness {

struct AnalysisOptions {
  SegmentationOptions segmentation;  // target force lives here (segmentation.target_force_n)
  HuntCrossleyOptions hunt_crossley;
  Feature feature = Feature::ElasticDepth;  // what the points are grouped on (issue 9: independent of speed and peak)
  KMeansOptions kmeans;
  ContrastOptions contrast;          // homogeneous_cv < 0: per-feature default (depth/dmax 0.08, hc_k 0.15)
  RegionOptions region;
  double max_extrapolation_n = 1.5;  // depth at target is extrapolated (power law) from peaks at most this far below it
  bool place_contact_by_fit = true;  // depth zero = the HC fit's contact position (else the force onset)
  // ElasticDepth (issue 9): the top of the loading curve, where the tool has almost stopped and
  // the force is elastic, carried to the target force along F = K x^n. The top is the loading
  // samples (up to the deepest one) within elastic_top_band_mm of the deepest indentation; its
  // depth and force are their medians. The exact turnaround cannot be used: 30 Hz positions do
  // not pin it, and a frame after it the force has already collapsed (unloading is fast and
  // the viscous term then pulls the force down).
  double elastic_top_band_mm = 0.1;
  // Exponent of the carry: > 0 is used as given (default: the nominal exponent; the HC fit's n
  // is biased low on 30 Hz tracks, traded against its contact offset); <= 0 takes the press's
  // fit n when it converged within [elastic_n_min, elastic_n_max], else 1.5.
  double elastic_n = 1.5;
  double elastic_n_min = 1.0, elastic_n_max = 2.5;
};

enum class AnalysisStatus { Contrast, NoContrast, TooFewPoints, NoPresses };
const char* to_string(AnalysisStatus s);

struct PointAnalysis {
  PressEvent press;
  double d_max_mm = std::nan("");            // maximum indentation during the press
  double depth_at_target_mm = std::nan("");  // on the loading curve at the target force
  double top_depth_mm = std::nan("");        // the top of the loading curve (elastic_top_band_mm): median depth
  double top_force_n = std::nan("");         // ... and median smoothed force there (nearly elastic)
  double elastic_n = std::nan("");           // the exponent that carried it to the target
  double elastic_depth_mm = std::nan("");    // top_depth (target / top_force)^(1/n): elastic depth at the target
  double hc_depth_mm = std::nan("");         // (target / K)^(1/n) of the HC fit
  bool depth_extrapolated = false;           // peak fell short of the target; power-law extrapolation
  double contact_offset_mm = 0.0;            // depth zero relative to the force-onset sample
  std::vector<double> indentation_mm;        // smoothed, relative to the contact, same index as press arrays
  HuntCrossleyFit hc;
  KelvinVoigtFit kv;
  double feature = std::nan("");             // the grouped value (NaN: not grouped)
  StiffnessClass cls = StiffnessClass::None;
  int cluster = -1;
  bool used() const { return std::isfinite(feature); }
};

struct PalpationAnalysis {
  AnalysisStatus status = AnalysisStatus::NoPresses;
  std::string message;                 // one line summary of the decision
  std::vector<std::string> warnings;   // log repairs, rejected presses
  Segmentation segmentation;
  std::vector<PointAnalysis> points;   // every press found, rejected ones included (flagged, not grouped)
  Grouping grouping;                   // over `points`
  RegionEstimate regions;
  std::optional<cv::Rect2d> rectangle; // Algorithm 3, only when there is contrast
  Feature feature = Feature::ElasticDepth;
  double target_force_n = 8.0;
  bool contrast() const { return status == AnalysisStatus::Contrast; }
};

// Per-point measurements of one press (fit, depths). Exposed for tests and the benchmark.
PointAnalysis analyze_press(const PressEvent& press, const AnalysisOptions& options);

// Depth on the loading curve where the smoothed force first reaches force_n (linear
// interpolation between samples); NaN if it never does.
double depth_at_force(const std::vector<double>& force_n, const std::vector<double>& depth_mm, std::size_t begin,
                      std::size_t end, double target_n);

// Depth at target_n on the elastic curve F = K x^n through (depth_mm, force_n) (eq. 2.19 with
// xdot = 0): depth (target / force)^(1/n); NaN unless all are positive.
double elastic_depth_at(double depth_mm, double force_n, double target_n, double n);

// The options as the analysis applies them: homogeneous_cv < 0 becomes the feature's default
// (depth and d_max 0.08, hc_k 0.15).
AnalysisOptions resolved_options(const AnalysisOptions& options);

// The warning line of a flagged or ungrouped point ("press 3 at t=12.4 s: weak (not grouped)",
// "press 4: no depth value (not grouped)"); empty for a point that is fine. `press` is the
// press as segmented (the time named is its force onset), `point` its analyze_press result.
std::string point_warning(const PressEvent& press, const PointAnalysis& point, Feature feature);

// The tail of the analysis, over the points already in `analysis`: grouping of their features,
// class and cluster per point, status and message, regions and the thesis rectangle (everything
// but points, warnings and segmentation is recomputed). No points: status NoPresses. Used by
// analyze_palpation and, after every new point, by the online analysis (online_palpation.h).
// An empty image_size gives no regions (analyze_palpation refuses it before).
void group_and_map_points(PalpationAnalysis& analysis, cv::Size image_size, const AnalysisOptions& options);

// image_size: the image the regions are drawn on (positions outside it are kept, clipped by
// the region mask). The log must have passed prepare_log().
Result<PalpationAnalysis> analyze_palpation(const PalpationLog& log, cv::Size image_size,
                                            const AnalysisOptions& options = {});

}  // namespace palpation::stiffness
