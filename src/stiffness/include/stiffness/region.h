#pragma once
// Where the stiff tissue is on the image (thesis 2.5.2, Algorithm 3, fig. 2.28-2.29).
//  - thesis_rectangle: the box spanned by the stiff points (Algorithm 3), kept for comparison;
//  - estimate_regions: the per-point feature interpolated over the palpated area (a Gaussian
//    kernel field a little shorter than the press spacing, or the thin-plate spline),
//    thresholded half-way between the stiff and soft group means; each connected
//    component is a region with polygon, area, centroid and supporting points. Stiff points
//    with a soft point between them are separate lumps: a component that bridges several is
//    re-divided with one field per lump (the others' stiff points counted as soft), so that no
//    region spans a soft gap that a press measured.

#include <stiffness/grouping.h>

#include <opencv2/core.hpp>

#include <optional>
#include <vector>

namespace palpation::stiffness {

// The interpolant of the stiffness field between the presses.
//  - Gaussian: kernel regression with a Gaussian covariance of length kernel_length_spacing x
//    the median spacing of the pressed places and a fitted constant mean (ordinary kriging with
//    a nugget). Each press acts within about one spacing; beyond the last stiff press the field
//    falls back to the mean.
//  - ThinPlate: the minimum-bending spline with a linear trend (the previous boundary). Its
//    bumps spill over the stiff presses: on the variable-operator bench its regions came out
//    12-30 % larger than the lumps (docs/stiffness.md, "Field kernel").
enum class FieldKernel { Gaussian, ThinPlate };
const char* to_string(FieldKernel k);

struct RegionOptions {
  FieldKernel kernel = FieldKernel::Gaussian;
  double kernel_length_spacing = 0.7;  // Gaussian length scale = this * median spacing of the pressed places
                                       // (repeated presses at one place count once)
  double gaussian_smoothing = 0.1;     // Gaussian nugget: tissue-scatter variance / field variance

  double hull_margin_spacing = 0.5;  // palpated area = convex hull dilated by this * median point spacing
  double min_hull_margin_px = 4.0;   // ... and at least this
  int grid_step_px = 4;              // the field is evaluated every this many pixels, then up-sampled bilinearly
  double tps_smoothing = 1e-3;       // thin-plate regulariser (relative to the kernel scale); 0 = exact interpolation
  double min_area_px = 12.0;         // smaller components are dropped
  double level = 0.5;                // the boundary: this fraction of the way from the soft to the stiff level
  bool separate_by_soft_points = true;  // stiff points with a soft point between them are separate lumps (false: one field)
  // A soft point separates lumps only when its stiffness index (0 = soft level, 1 = stiff level)
  // is at most this; one nearer the boundary level (an edge press, half on the lump) would then
  // not split one lump in two. 0.5: every soft point separates. Measured (issue 9, variable
  // operator): 0.25 changed nothing for single lumps and merged separate lumps in 2-5 % more
  // multi-lump sessions, so the default keeps every soft point separating.
  double separating_index_max = 0.5;
};

struct StiffRegion {
  std::vector<cv::Point> polygon;  // image pixels, outer boundary
  double area_px = 0.0;
  cv::Point2d centroid;
  int supporting_points = 0;       // stiff points inside: the region's confidence
};

struct RegionEstimate {
  cv::Size image_size;
  // CV_32F, 1 = stiff group mean, 0 = soft group mean (not clamped); empty when no contrast.
  // Evaluated over the bounding box of palpated_mask only (0 outside it: not estimated).
  cv::Mat stiffness_index;
  cv::Mat palpated_mask;    // CV_8U, 255 inside the palpated area
  cv::Mat stiff_mask;       // CV_8U, 255 in the estimated stiff regions
  std::vector<StiffRegion> regions;
  double threshold_value = 0.0;  // the feature value of the iso-contour
};

// Algorithm 3: min/max of the stiff points' image coordinates. Empty without stiff points.
std::optional<cv::Rect2d> thesis_rectangle(const std::vector<cv::Point2d>& points_px, const std::vector<StiffnessClass>& cls);

// The convex hull of the points dilated by the margin (CV_8U, 255 inside).
cv::Mat palpated_area_mask(const std::vector<cv::Point2d>& points_px, cv::Size size, const RegionOptions& options = {});

// The options' kernel field through (points, values) evaluated on the image (CV_32F; at the
// nodes of a grid_step_px grid, bilinear between them); with zero smoothing it passes through
// the values. Falls back to inverse-distance weighting when the system is singular (thin plate:
// collinear or coincident points; Gaussian: coincident points without smoothing).
cv::Mat interpolate_field(const std::vector<cv::Point2d>& points_px, const std::vector<double>& values, cv::Size size,
                          const RegionOptions& options = {});

// True when q lies strictly inside the circle that has the segment ab as diameter: then some
// point of ab is nearer to q than to a and to b, so the straight path from a to b crosses
// tissue that q measured (the Gabriel-graph test).
bool soft_point_between(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& q);

// Lumps as the palpation resolves them: two stiff points belong to the same lump when no
// non-stiff point lies between them (soft_point_between), transitively. Returns a lump index
// 0..m-1 per stiff point (numbered in order of first appearance), -1 for the others.
std::vector<int> stiff_point_components(const std::vector<cv::Point2d>& points_px, const std::vector<StiffnessClass>& cls);
// The same where only the non-stiff points with separates[k] true can separate.
std::vector<int> stiff_point_components(const std::vector<cv::Point2d>& points_px, const std::vector<StiffnessClass>& cls,
                                        const std::vector<bool>& separates);

// Regions of the stiff class. Needs grouping.contrast(); otherwise returns an estimate with
// no regions (never a fabricated one). values/points_px/grouping.cls index the same points;
// NaN values are ignored.
RegionEstimate estimate_regions(const std::vector<cv::Point2d>& points_px, const std::vector<double>& values,
                                const Grouping& grouping, cv::Size size, const RegionOptions& options = {});

// Dice coefficient 2|A&B| / (|A|+|B|) of two CV_8U masks (non-zero = inside); 1 when both empty.
double dice(const cv::Mat& a, const cv::Mat& b);

}  // namespace palpation::stiffness
