#pragma once
// Lateral strain between tracked template pairs (thesis eq. 3.18-3.19, fig. 3.12-3.16) and the
// thesis's future work 4: pairs sampled along parallel scan lines in several directions over a
// region, a map of where the surface stretches least, and the most likely stiff region.

#include <core/result.h>

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace palpation::surface {

struct TemplatePair {
  int a = 0, b = 0;  // template indices
};

// "0-1,2-3" -> pairs; an error names the bad item (a template with itself, an index outside
// 0 .. template_count - 1, a repeated pair).
Result<std::vector<TemplatePair>> parse_pairs(const std::string& text, int template_count);

// eq. 3.18: eps(n) = ds(n) / ds(n0) - 1, ds the Euclidean distance of the two centres, n0 the
// first frame where both are tracked (finite). NaN where either is not tracked.
std::vector<double> lateral_strain(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b);

struct StrainSwing {
  double peak_to_peak = 0.0;  // max - min of the finite strain samples
  double std_dev = 0.0;       // population standard deviation
  int samples = 0;            // finite samples used (NaN figures when fewer than 2)
};
StrainSwing strain_swing(const std::vector<double>& strain);

struct ScanOptions {
  double spacing_px = 50.0;  // lattice step of the templates along each scan line
  // Scan-line directions in degrees (image x to the right, y down): 0 rows, 90 columns,
  // 45 and 135 the diagonals of the lattice.
  std::vector<double> directions_deg = {0.0, 90.0, 45.0, 135.0};
};

struct ScanLayout {
  std::vector<cv::Point2d> points;   // template centres on the lattice over the region
  std::vector<TemplatePair> pairs;   // neighbours along each direction's scan lines (indices into points)
  std::vector<double> pair_direction_deg;
};

// Template centres on a square lattice inside `region` (a margin of half a spacing from its
// edges) and the pairs of neighbours along every scan-line direction (0/90: one lattice step,
// 45/135: one diagonal step; other angles: the lattice neighbour nearest that direction).
ScanLayout scan_layout(const cv::Rect2d& region, const ScanOptions& options = {});

struct PairStrain {
  int pair = 0;  // index into the pair list
  TemplatePair templates;
  StrainSwing swing;
  cv::Point2d midpoint_px;   // at n0
  double damping = 0.0;      // 1 - swing / median swing of all pairs: > 0 stretches less than the typical pair
  int rank = 0;              // 1 = most damped (smallest peak-to-peak)
};

// Ranks pairs by peak-to-peak swing, smallest (most damped) first; pairs with fewer than
// `min_samples` strain samples are left unranked (rank 0, damping NaN).
std::vector<PairStrain> rank_pairs(const std::vector<TemplatePair>& pairs, const std::vector<StrainSwing>& swings,
                                   const std::vector<cv::Point2d>& midpoints, int min_samples = 10);

struct DampingMapOptions {
  double cell_px = 4.0;          // map resolution
  double sigma_px = 40.0;        // Gaussian weighting of the pairs' midpoints
  double region_level = 0.5;     // the stiff region: damping >= level x the map's maximum
  double min_damping = 0.2;      // below this maximum damping: no stiffness contrast, no region
};

struct StiffRegion {
  bool found = false;
  std::string reason;             // why not, when not found
  cv::Rect2d box_px;              // bounding box in image pixels
  cv::Point2d centre_px;          // damping-weighted centroid
  double peak_damping = 0.0;
  // 0..1: 2 Phi(t) - 1 of Welch's t between the peak-to-peak swings of the pairs outside and
  // inside the region (0 when the inside does not stretch less): how clearly it is damped.
  double confidence = 0.0;
  int pairs_inside = 0;
};

struct DampingMap {
  cv::Rect2d region_px;
  cv::Mat damping;  // CV_32F, one cell per cell_px, NaN where no pair weighs in
  double cell_px = 4.0;
  StiffRegion stiff;
};

DampingMap damping_map(const cv::Rect2d& region, const std::vector<PairStrain>& pairs,
                       const DampingMapOptions& options = {});

}  // namespace palpation::surface
