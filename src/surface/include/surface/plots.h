#pragma once
// PNG-ready plots of a surface run (plain OpenCV drawing, BGR): displacement, PSD and strain
// line plots (thesis fig. 3.5-3.7, 3.14), and the damping map over an image.

#include "surface/strain.h"

#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace palpation::surface {

struct PlotSeries {
  std::string name;
  std::vector<double> y;  // NaN: a gap
};

struct PlotOptions {
  cv::Size size{900, 500};
  std::string title, x_label, y_label;
  bool log_y = false;  // log10 of the values (PSD)
};

// Line plot of the series over a shared x (same length as each series).
cv::Mat line_plot(const std::vector<double>& x, const std::vector<PlotSeries>& series, const PlotOptions& options);

// The damping map (applyColorMap, alpha-blended) over `bgr` inside its region, the stiff
// region's box and the template centres; red = stretches least.
cv::Mat damping_overlay(const cv::Mat& bgr, const DampingMap& map, const std::vector<cv::Point2d>& templates,
                        double alpha = 0.45);

}  // namespace palpation::surface
