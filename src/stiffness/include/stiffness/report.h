#pragma once
// Machine-readable results of an analysis: points.csv and summary.json (formats in
// docs/stiffness.md). Values that are not valid are written empty (CSV) or null (JSON), never 0.

#include <stiffness/analysis.h>

#include <string>

namespace palpation::stiffness {

// point,u_px,v_px,t_contact_s,peak_force_N,d_max_mm,depth_at_target_mm,hc_K,hc_n,hc_lambda,
// hc_rmse,kv_k,kv_b,group,flag
std::string points_csv(const PalpationAnalysis& analysis);

// {points, points_grouped, status, message, contrast, feature, target_force_n, groups, test,
//  regions, rectangle, image, warnings}
std::string summary_json(const PalpationAnalysis& analysis, const std::vector<std::string>& extra_warnings = {});

// Flags of one point as written in points.csv ("ok", "too_soft|depth_extrapolated", ...).
std::string point_flags(const PointAnalysis& point);

}  // namespace palpation::stiffness
