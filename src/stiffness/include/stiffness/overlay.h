#pragma once
// What the surgeon sees (thesis 2.6, fig. 2.28): the colour-coded stiffness map alpha-blended
// on the image, palpated points marked by group, the estimated boundary, a colour legend; the
// live force with the target cue; and the force-depth plot (fig. 2.25-2.26). Plain OpenCV
// drawing on BGR images, callable from any thread on its own image.

#include <stiffness/analysis.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace palpation::stiffness {

// Everything the overlay needs, detached from the analysis (cheap to copy to the GUI thread).
struct StiffnessMap {
  struct Point {
    cv::Point2d px;
    StiffnessClass cls = StiffnessClass::None;
    bool rejected = false;  // flagged press not grouped (weak, truncated, no feature)
    int index = 0;          // 1-based press number
  };
  cv::Size image_size;                 // coordinates below are in this image
  cv::Mat stiffness_index;             // CV_32F, 1 = stiff group, 0 = soft group; empty without contrast
  cv::Mat palpated_mask;               // CV_8U
  std::vector<StiffRegion> regions;
  std::optional<cv::Rect2d> rectangle; // thesis Algorithm 3 box
  std::vector<Point> points;
  bool contrast = false;
  std::string status_text;             // e.g. "no stiffness contrast (20 points)"
  std::string legend_title;            // e.g. "depth at 8 N [mm]"
  double stiff_value = 0.0, soft_value = 0.0;  // feature at index 1 and 0 (legend ends)
};

StiffnessMap make_stiffness_map(const PalpationAnalysis& analysis);

// The same map seen in another view, e.g. the right-eye frame: points, polygons and fields
// moved by the homography (left -> right image; for a rectified pair and a roughly planar
// surface a translation by the mean disparity: [1 0 -d; 0 1 0; 0 0 1]).
StiffnessMap warp_stiffness_map(const StiffnessMap& map, const cv::Matx33d& homography, cv::Size out_size);

struct OverlayOptions {
  double alpha = 0.45;          // colour-map opacity inside the palpated area
  int colormap = cv::COLORMAP_JET;  // stiff end drawn red, soft end blue
  bool draw_field = true;
  bool draw_boundary = true;
  bool draw_points = true;
  bool draw_rectangle = false;  // the thesis box, for comparison
  bool draw_legend = true;
  bool draw_status = true;      // status line (contrast / no contrast / too few points)
};

// Draws the map onto bgr (CV_8UC3). If bgr is not map.image_size, coordinates are scaled.
void draw_stiffness_overlay(cv::Mat& bgr, const StiffnessMap& map, const OverlayOptions& options = {});

struct ForceCueOptions {
  double tolerance_n = 1.0;       // within target +/- this the cue is green
  cv::Point origin{12, 12};       // top-left corner of the cue box
  double full_scale_fraction = 1.5;  // bar length = this * target
  double safety_max_n = std::numeric_limits<double>::infinity();  // at or above: red, "OVER MAX" (workstation: 12 N)
};

// Live force and target cue, e.g. "force: 7.4 N  target 8.0 N" with a bar and a target tick.
// valid = false (no sample, lost FBG peak, NaN) draws "force: --" and an empty bar: a stale or
// invalid number is never shown as if it were current.
void draw_force_cue(cv::Mat& bgr, double force_n, double target_n, bool valid, const ForceCueOptions& options = {});

// Force (N) against indentation (mm) of every press, loading solid and unloading dashed,
// coloured by group, with axes, ticks, labels and the target force line (fig. 2.25-2.26).
cv::Mat render_force_depth_plot(const PalpationAnalysis& analysis, cv::Size size = cv::Size(900, 600));

}  // namespace palpation::stiffness
