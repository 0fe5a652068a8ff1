#include "surface/scan_templates.h"

namespace palpation::surface {

ScanTemplates add_scan_templates(const SurfaceTracker& tracker, const cv::Mat& grey, const cv::Rect2d& region,
                                 std::vector<cv::Point2d>& templates, std::vector<TemplatePair>& pairs,
                                 const ScanOptions& options) {
  ScanTemplates out;
  const ScanLayout layout = scan_layout(region, options);
  out.lattice_points = static_cast<int>(layout.points.size());
  const std::size_t given = templates.size();
  std::vector<int> index(layout.points.size(), -1);
  for (std::size_t i = 0; i < layout.points.size(); ++i) {
    bool near_given = false;
    for (std::size_t c = 0; c < given; ++c)
      near_given |= cv::norm(templates[c] - layout.points[i]) < tracker.options().min_separation_px;
    if (near_given || !tracker.check_template(grey, layout.points[i])) {
      ++out.skipped;
      continue;
    }
    index[i] = static_cast<int>(templates.size());
    templates.push_back(layout.points[i]);
  }
  for (const auto& p : layout.pairs) {
    const int a = index[static_cast<std::size_t>(p.a)], b = index[static_cast<std::size_t>(p.b)];
    if (a < 0 || b < 0) continue;
    pairs.push_back({a, b});
    ++out.pairs_added;
  }
  return out;
}

}  // namespace palpation::surface
