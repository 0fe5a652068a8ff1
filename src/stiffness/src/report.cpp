#include "stiffness/report.h"

#include <core/numbers.h>

#include <cmath>
#include <cstdio>
#include <locale>
#include <sstream>

namespace palpation::stiffness {
namespace {

// %.*g of the C locale ("" for no value), whatever the process locale.
std::string num(double v, int precision = 6) { return numbers::format_general(v, precision); }

std::string jnum(double v, int precision = 6) {
  const std::string s = num(v, precision);
  return s.empty() ? "null" : s;
}

std::string jstr(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    switch (c) {
      case '"': o += "\\\""; break;
      case '\\': o += "\\\\"; break;
      case '\n': o += "\\n"; break;
      case '\t': o += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", c);
          o += b;
        } else {
          o += c;
        }
    }
  }
  return o + "\"";
}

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
  std::ostringstream o;
  o.imbue(std::locale::classic());  // integers without a locale's grouping
  int grouped = 0;
  for (const auto& p : a.points) grouped += p.used() ? 1 : 0;
  o << "{\n";
  o << "  \"points\": " << a.points.size() << ",\n";
  o << "  \"points_grouped\": " << grouped << ",\n";
  o << "  \"status\": " << jstr(to_string(a.status)) << ",\n";
  o << "  \"message\": " << jstr(a.message) << ",\n";
  o << "  \"contrast\": " << (a.contrast() ? "true" : "false") << ",\n";
  o << "  \"feature\": " << jstr(to_string(a.feature)) << ",\n";
  o << "  \"target_force_n\": " << jnum(a.target_force_n) << ",\n";

  // groups: the clusters when there is contrast, else one group "none" of every grouped point.
  o << "  \"groups\": [";
  auto group = [&](const std::string& label, int cluster, bool first) {
    std::vector<double> depth, dmax, feat;
    for (const auto& p : a.points) {
      if (!p.used() || (cluster >= 0 && p.cluster != cluster)) continue;
      depth.push_back(p.depth_at_target_mm);
      dmax.push_back(p.d_max_mm);
      feat.push_back(p.feature);
    }
    o << (first ? "\n" : ",\n") << "    {\"label\": " << jstr(label) << ", \"size\": " << feat.size()
      << ", \"mean_depth_mm\": " << jnum(mean_of(depth)) << ", \"mean_d_max_mm\": " << jnum(mean_of(dmax))
      << ", \"mean_feature\": " << jnum(mean_of(feat)) << "}";
  };
  if (a.contrast()) {
    bool first = true;
    for (const auto& g : a.grouping.groups) {
      group(to_string(g.cls), g.cluster, first);
      first = false;
    }
  } else if (grouped > 0) {
    group("none", -1, true);
  }
  o << (grouped > 0 ? "\n  ],\n" : "],\n");

  o << "  \"test\": {\"ratio\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.ratio : std::nan(""))
    << ", \"p_value\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.p_value : std::nan(""))
    << ", \"bimodality_p\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.bimodality_p : std::nan(""))
    << ", \"explained\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.explained : std::nan(""))
    << ", \"gap_sd\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.gap : std::nan(""))
    << ", \"gap_p\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.gap_p : std::nan(""))
    << ", \"wide_p_value\": " << jnum(a.grouping.groups.size() >= 2 ? a.grouping.wide_p_value : std::nan("")) << "},\n";

  o << "  \"regions\": [";
  for (std::size_t r = 0; r < a.regions.regions.size(); ++r) {
    const auto& reg = a.regions.regions[r];
    o << (r ? ",\n" : "\n") << "    {\"polygon\": [";
    for (std::size_t i = 0; i < reg.polygon.size(); ++i)
      o << (i ? ", " : "") << '[' << reg.polygon[i].x << ", " << reg.polygon[i].y << ']';
    o << "], \"area_px\": " << jnum(reg.area_px) << ", \"centroid\": [" << jnum(reg.centroid.x) << ", "
      << jnum(reg.centroid.y) << "], \"supporting_points\": " << reg.supporting_points << "}";
  }
  o << (a.regions.regions.empty() ? "],\n" : "\n  ],\n");

  if (a.rectangle) {
    const auto& r = *a.rectangle;
    o << "  \"rectangle\": {\"x\": " << jnum(r.x) << ", \"y\": " << jnum(r.y) << ", \"width\": " << jnum(r.width)
      << ", \"height\": " << jnum(r.height) << "},\n";
  } else {
    o << "  \"rectangle\": null,\n";
  }
  o << "  \"image\": {\"width\": " << a.regions.image_size.width << ", \"height\": " << a.regions.image_size.height << "},\n";
  o << "  \"warnings\": [";
  std::vector<std::string> w = extra_warnings;
  w.insert(w.end(), a.warnings.begin(), a.warnings.end());
  for (std::size_t i = 0; i < w.size(); ++i) o << (i ? ", " : "") << jstr(w[i]);
  o << "]\n}\n";
  return o.str();
}

}  // namespace palpation::stiffness
