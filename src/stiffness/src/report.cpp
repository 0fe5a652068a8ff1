#include "stiffness/report.h"

#include <core/numbers.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <locale>
#include <sstream>

namespace palpation::stiffness {
namespace {

// %.*g of the C locale ("" for no value), whatever the process locale.
std::string num(double v, int precision = 6) { return numbers::format_general(v, precision); }

double mean_of(const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) { s += x; ++n; }
  return n ? s / n : std::nan("");
}

}  // namespace

std::string point_flags(const PointAnalysis& p) {
  std::string f = press_flags_to_string(p.press.flags);
  auto add = [&](const std::string& s) { f = (f == "ok" ? s : f + "|" + s); };
  if (p.depth_extrapolated) add("depth_extrapolated");
  if (!press_rejected(p.press.flags)) {
    if (!p.hc.ok()) add(std::string("hc_") + to_string(p.hc.status));
    if (!p.used()) add("not_grouped");
  }
  return f;
}

std::string points_csv(const PalpationAnalysis& a) {
  std::ostringstream o;
  o.imbue(std::locale::classic());  // integers without a locale's grouping
  o << "point,u_px,v_px,t_contact_s,peak_force_N,d_max_mm,depth_at_target_mm,hc_K,hc_n,hc_lambda,hc_rmse,kv_k,kv_b,group,flag,elastic_depth_mm\n";
  for (const auto& p : a.points) {
    const auto& e = p.press;
    const bool hc = p.hc.ok(), kv = p.kv.ok();
    o << e.index << ',' << num(e.contact_px.x, 7) << ',' << num(e.contact_px.y, 7) << ',' << num(e.t_contact_s, 9) << ','
      << num(e.peak_force_n) << ',' << num(p.d_max_mm) << ',' << num(p.depth_at_target_mm) << ','
      << (hc ? num(p.hc.k) : "") << ',' << (hc ? num(p.hc.n) : "") << ',' << (hc ? num(p.hc.lambda) : "") << ','
      << (hc ? num(p.hc.rmse_n) : "") << ',' << (kv ? num(p.kv.k) : "") << ',' << (kv ? num(p.kv.b) : "") << ','
      << to_string(p.cls) << ',' << point_flags(p) << ',' << num(p.elastic_depth_mm) << '\n';
  }
  return o.str();
}

std::string summary_json(const PalpationAnalysis& a, const std::vector<std::string>& extra_warnings) {
  using Json = nlohmann::ordered_json;  // keys in the documented order; NaN is written null
  const double nan = std::nan("");
  int grouped = 0;
  for (const auto& p : a.points) grouped += p.used() ? 1 : 0;
  Json j = Json::object();
  j["points"] = a.points.size();
  j["points_grouped"] = grouped;
  j["status"] = to_string(a.status);
  j["message"] = a.message;
  j["contrast"] = a.contrast();
  j["feature"] = to_string(a.feature);
  j["target_force_n"] = a.target_force_n;

  // groups: the clusters when there is contrast, else one group "none" of every grouped point.
  Json groups = Json::array();
  auto group = [&](const std::string& label, int cluster) {
    std::vector<double> depth, dmax, feat;
    for (const auto& p : a.points) {
      if (!p.used() || (cluster >= 0 && p.cluster != cluster)) continue;
      depth.push_back(p.depth_at_target_mm);
      dmax.push_back(p.d_max_mm);
      feat.push_back(p.feature);
    }
    Json g = Json::object();
    g["label"] = label;
    g["size"] = feat.size();
    g["mean_depth_mm"] = mean_of(depth);
    g["mean_d_max_mm"] = mean_of(dmax);
    g["mean_feature"] = mean_of(feat);
    groups.push_back(std::move(g));
  };
  if (a.contrast()) {
    for (const auto& g : a.grouping.groups) group(to_string(g.cls), g.cluster);
  } else if (grouped > 0) {
    group("none", -1);
  }
  j["groups"] = std::move(groups);

  const bool two = a.grouping.groups.size() >= 2;
  Json test = Json::object();
  test["ratio"] = two ? a.grouping.ratio : nan;
  test["p_value"] = two ? a.grouping.p_value : nan;
  test["bimodality_p"] = two ? a.grouping.bimodality_p : nan;
  test["explained"] = two ? a.grouping.explained : nan;
  test["gap_sd"] = two ? a.grouping.gap : nan;
  test["gap_p"] = two ? a.grouping.gap_p : nan;
  test["wide_p_value"] = two ? a.grouping.wide_p_value : nan;
  j["test"] = std::move(test);

  Json regions = Json::array();
  for (const auto& reg : a.regions.regions) {
    Json polygon = Json::array();
    for (const auto& pt : reg.polygon) polygon.push_back(Json::array({pt.x, pt.y}));
    Json r = Json::object();
    r["polygon"] = std::move(polygon);
    r["area_px"] = reg.area_px;
    r["centroid"] = Json::array({reg.centroid.x, reg.centroid.y});
    r["supporting_points"] = reg.supporting_points;
    regions.push_back(std::move(r));
  }
  j["regions"] = std::move(regions);

  if (a.rectangle) {
    const auto& r = *a.rectangle;
    j["rectangle"] = Json{{"x", r.x}, {"y", r.y}, {"width", r.width}, {"height", r.height}};
  } else {
    j["rectangle"] = nullptr;
  }
  j["image"] = Json{{"width", a.regions.image_size.width}, {"height", a.regions.image_size.height}};
  Json warnings = Json::array();
  for (const auto& w : extra_warnings) warnings.push_back(w);
  for (const auto& w : a.warnings) warnings.push_back(w);
  j["warnings"] = std::move(warnings);
  // Text that is not UTF-8 (a file name) is written with U+FFFD rather than refused.
  return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n";
}

}  // namespace palpation::stiffness
