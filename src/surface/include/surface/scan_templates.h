#pragma once
// The templates of a scan region (thesis future work 4): the lattice points of scan_layout()
// that can be tracked become templates after the clicked ones, and the lattice's neighbour
// pairs between them become strain pairs. Shared by `palpation surface --scan-region` and the
// workstation's surface panel.

#include "surface/strain.h"
#include "surface/surface_tracker.h"

#include <opencv2/core.hpp>

#include <vector>

namespace palpation::surface {

struct ScanTemplates {
  int lattice_points = 0;  // points scan_layout() put in the region
  int skipped = 0;         // left out: at a click, at the border, no texture or a highlight
  int pairs_added = 0;
};

// Appends the trackable lattice points of `region` to `templates` (after what is there) and
// their neighbour pairs to `pairs` (indices into `templates`). `grey`: the first frame.
ScanTemplates add_scan_templates(const SurfaceTracker& tracker, const cv::Mat& grey, const cv::Rect2d& region,
                                 std::vector<cv::Point2d>& templates, std::vector<TemplatePair>& pairs,
                                 const ScanOptions& options = {});

}  // namespace palpation::surface
