#include "stiffness/overlay.h"

#include <core/numbers.h>

#include <algorithm>
#include <cmath>

namespace palpation::stiffness {
namespace {

const cv::Scalar kStiff(40, 40, 230);    // red (BGR)
const cv::Scalar kSoft(230, 120, 30);    // blue
const cv::Scalar kNone(170, 170, 170);   // grey
const cv::Scalar kWhite(255, 255, 255), kBlack(0, 0, 0);

cv::Scalar class_colour(StiffnessClass c) {
  switch (c) {
    case StiffnessClass::Stiff: return kStiff;
    case StiffnessClass::Soft: return kSoft;
    case StiffnessClass::None: break;
  }
  return kNone;
}

// printf("%.*f") text with the C locale's '.', whatever the process locale ("nan", "inf" as printf).
std::string fixed(double v, int digits) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v < 0 ? "-inf" : "inf";
  return numbers::format_fixed(v, digits);
}

void outlined_text(cv::Mat& img, const std::string& s, cv::Point at, double scale, const cv::Scalar& colour, int thick = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, kBlack, thick + 2, cv::LINE_AA);
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv::LINE_AA);
}

void draw_legend(cv::Mat& img, const StiffnessMap& m, const OverlayOptions& o) {
  const int h = std::min(160, img.rows / 3), w = 14;
  const cv::Point tl(img.cols - w - 70, img.rows - h - 20);
  cv::Mat ramp(h, 1, CV_8U), bar;
  for (int y = 0; y < h; ++y) ramp.at<uchar>(y) = cv::saturate_cast<uchar>(255.0 * (1.0 - static_cast<double>(y) / (h - 1)));
  cv::applyColorMap(ramp, bar, o.colormap);
  cv::resize(bar, bar, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
  const cv::Rect dst = cv::Rect(tl.x, tl.y, w, h) & cv::Rect(0, 0, img.cols, img.rows);
  if (dst.area() == w * h) bar.copyTo(img(dst));
  cv::rectangle(img, cv::Rect(tl.x, tl.y, w + 1, h), kWhite, 1);
  outlined_text(img, fixed(m.stiff_value, 2), {tl.x + w + 4, tl.y + 10}, 0.4, kWhite);
  outlined_text(img, "stiff", {tl.x + w + 4, tl.y + 26}, 0.4, kWhite);
  outlined_text(img, fixed(m.soft_value, 2), {tl.x + w + 4, tl.y + h}, 0.4, kWhite);
  outlined_text(img, "soft", {tl.x + w + 4, tl.y + h - 14}, 0.4, kWhite);
  int base = 0;
  const cv::Size ts = cv::getTextSize(m.legend_title, cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
  outlined_text(img, m.legend_title, {std::max(2, img.cols - ts.width - 6), tl.y - 8}, 0.4, kWhite);
}

}  // namespace

StiffnessMap make_stiffness_map(const PalpationAnalysis& a) {
  StiffnessMap m;
  m.image_size = a.regions.image_size;
  m.palpated_mask = a.regions.palpated_mask;
  m.contrast = a.contrast();
  if (m.contrast) {
    m.stiffness_index = a.regions.stiffness_index;
    m.regions = a.regions.regions;
    m.rectangle = a.rectangle;
    m.soft_value = a.grouping.soft_level;
    m.stiff_value = a.grouping.stiff_level;
  }
  for (const auto& p : a.points)
    m.points.push_back({p.press.contact_px, p.cls, !p.used(), p.press.index});
  switch (a.feature) {
    case Feature::DepthAtTarget: m.legend_title = "depth at " + fixed(a.target_force_n, 1) + " N [mm]"; break;
    case Feature::DMax: m.legend_title = "max depth [mm]"; break;
    case Feature::HcK: m.legend_title = "HC K [N/mm^n]"; break;
    case Feature::ElasticDepth: m.legend_title = "elastic depth at " + fixed(a.target_force_n, 1) + " N [mm]"; break;
    case Feature::HcDepth: m.legend_title = "HC depth at " + fixed(a.target_force_n, 1) + " N [mm]"; break;
  }
  const int used = static_cast<int>(std::count_if(a.points.begin(), a.points.end(), [](const PointAnalysis& p) { return p.used(); }));
  switch (a.status) {
    case AnalysisStatus::Contrast:
      m.status_text = std::to_string(m.regions.size()) + (m.regions.size() == 1 ? " stiff region" : " stiff regions") +
                      " (" + std::to_string(used) + " points)";
      break;
    case AnalysisStatus::NoContrast: m.status_text = "no stiffness contrast (" + std::to_string(used) + " points)"; break;
    case AnalysisStatus::TooFewPoints:
      m.status_text = std::to_string(used) + (used == 1 ? " point" : " points") + ": no grouping";
      break;
    case AnalysisStatus::NoPresses: m.status_text = "no presses found"; break;
  }
  return m;
}

StiffnessMap warp_stiffness_map(const StiffnessMap& m, const cv::Matx33d& h, cv::Size out_size) {
  StiffnessMap w = m;
  // The copy shares the images' buffers: detach them, or warpPerspective would write into `m`.
  w.stiffness_index.release();
  w.palpated_mask.release();
  w.image_size = out_size;
  auto move = [&](cv::Point2d p) {
    const cv::Vec3d q = h * cv::Vec3d(p.x, p.y, 1.0);
    return cv::Point2d(q[0] / q[2], q[1] / q[2]);
  };
  for (auto& p : w.points) p.px = move(p.px);
  for (auto& r : w.regions) {
    for (auto& q : r.polygon) q = cv::Point(move(cv::Point2d(q)));
    r.centroid = move(r.centroid);
  }
  if (m.rectangle) {
    const cv::Point2d a = move(m.rectangle->tl()), b = move(m.rectangle->br());
    w.rectangle = cv::Rect2d(a, b);
  }
  if (!m.stiffness_index.empty())
    cv::warpPerspective(m.stiffness_index, w.stiffness_index, cv::Mat(h), out_size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  if (!m.palpated_mask.empty())
    cv::warpPerspective(m.palpated_mask, w.palpated_mask, cv::Mat(h), out_size, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  return w;
}

void draw_stiffness_overlay(cv::Mat& bgr, const StiffnessMap& m, const OverlayOptions& o) {
  if (bgr.empty() || bgr.type() != CV_8UC3 || m.image_size.width <= 0 || m.image_size.height <= 0) return;
  const double sx = static_cast<double>(bgr.cols) / m.image_size.width, sy = static_cast<double>(bgr.rows) / m.image_size.height;
  auto to_img = [&](cv::Point2d p) { return cv::Point(cvRound(p.x * sx), cvRound(p.y * sy)); };
  if (o.draw_field && m.contrast && !m.stiffness_index.empty()) {
    cv::Mat index = m.stiffness_index, mask = m.palpated_mask;
    if (index.size() != bgr.size()) {
      cv::resize(index, index, bgr.size(), 0, 0, cv::INTER_LINEAR);
      cv::resize(mask, mask, bgr.size(), 0, 0, cv::INTER_NEAREST);
    }
    // Only the palpated area's bounding box is coloured and blended.
    const cv::Rect roi = cv::boundingRect(mask) & cv::Rect(0, 0, bgr.cols, bgr.rows);
    if (roi.area() > 0) {
      cv::Mat idx8, colour, blended;
      index(roi).convertTo(idx8, CV_8U, 255.0);  // saturates: below 0 -> soft end, above 1 -> stiff end
      cv::applyColorMap(idx8, colour, o.colormap);
      cv::addWeighted(bgr(roi), 1.0 - o.alpha, colour, o.alpha, 0.0, blended);
      blended.copyTo(bgr(roi), mask(roi));
    }
  }
  if (o.draw_rectangle && m.rectangle) {
    const cv::Rect2d& r = *m.rectangle;
    cv::rectangle(bgr, to_img(r.tl()), to_img(r.br()), cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
  }
  if (o.draw_boundary) {
    for (const auto& reg : m.regions) {
      std::vector<cv::Point> poly;
      for (const auto& q : reg.polygon) poly.push_back(to_img(cv::Point2d(q)));
      cv::polylines(bgr, std::vector<std::vector<cv::Point>>{poly}, true, kBlack, 3, cv::LINE_AA);
      cv::polylines(bgr, std::vector<std::vector<cv::Point>>{poly}, true, kWhite, 1, cv::LINE_AA);
    }
  }
  if (o.draw_points) {
    for (const auto& p : m.points) {
      const cv::Point c = to_img(p.px);
      if (p.rejected) {
        cv::drawMarker(bgr, c, kNone, cv::MARKER_TILTED_CROSS, 10, 2, cv::LINE_AA);
      } else {
        cv::circle(bgr, c, 5, class_colour(p.cls), -1, cv::LINE_AA);
        cv::circle(bgr, c, 5, kWhite, 1, cv::LINE_AA);
      }
    }
  }
  if (o.draw_legend && m.contrast) draw_legend(bgr, m, o);
  if (o.draw_status && !m.status_text.empty())
    outlined_text(bgr, m.status_text, {10, bgr.rows - 12}, 0.5, m.contrast ? kWhite : cv::Scalar(0, 220, 255));
}

void draw_force_cue(cv::Mat& bgr, double force_n, double target_n, bool valid, const ForceCueOptions& o) {
  if (bgr.empty() || bgr.type() != CV_8UC3) return;
  valid = valid && std::isfinite(force_n);
  const cv::Rect box(o.origin.x, o.origin.y, 250, 54);
  cv::Mat roi = bgr(box & cv::Rect(0, 0, bgr.cols, bgr.rows));
  roi *= 0.4;  // darken behind the text so it reads on any tissue
  cv::Scalar colour = kNone;
  std::string text = "force: --";
  if (valid) {
    text = "force: " + fixed(force_n, 1) + " N";
    if (std::isfinite(target_n)) {
      const double err = force_n - target_n;
      colour = std::abs(err) <= o.tolerance_n ? cv::Scalar(60, 220, 60) : (err > 0 ? kStiff : cv::Scalar(0, 200, 255));
    } else {
      colour = kWhite;
    }
  }
  const bool over_max = valid && force_n >= o.safety_max_n;
  if (over_max) {
    colour = cv::Scalar(0, 0, 255);
    cv::rectangle(bgr, box, colour, 3);  // a frame the surgeon cannot miss
    outlined_text(bgr, "OVER MAX " + fixed(o.safety_max_n, 0) + " N", {box.x + 8, box.y + box.height + 18}, 0.6, colour, 2);
  }
  outlined_text(bgr, text, {box.x + 8, box.y + 20}, 0.55, colour, 1);
  if (std::isfinite(target_n)) outlined_text(bgr, "target " + fixed(target_n, 1) + " N", {box.x + 148, box.y + 20}, 0.42, kWhite);
  const cv::Rect bar(box.x + 8, box.y + 30, box.width - 16, 14);
  cv::rectangle(bgr, bar, kWhite, 1);
  double full = std::isfinite(target_n) && target_n > 0 ? o.full_scale_fraction * target_n : 12.0;
  if (std::isfinite(o.safety_max_n) && o.safety_max_n > 0) full = std::max(full, o.safety_max_n);
  if (valid) {
    const int w = static_cast<int>(std::clamp(force_n / full, 0.0, 1.0) * (bar.width - 2));
    if (w > 0) cv::rectangle(bgr, cv::Rect(bar.x + 1, bar.y + 1, w, bar.height - 2), colour, -1);
  }
  if (std::isfinite(target_n) && target_n > 0) {
    const int x = bar.x + static_cast<int>(std::clamp(target_n / full, 0.0, 1.0) * (bar.width - 1));
    cv::line(bgr, {x, bar.y - 3}, {x, bar.y + bar.height + 2}, kWhite, 2);
  }
  if (std::isfinite(o.safety_max_n) && o.safety_max_n > 0) {  // the safety maximum, a red tick
    const int x = bar.x + static_cast<int>(std::clamp(o.safety_max_n / full, 0.0, 1.0) * (bar.width - 1));
    cv::line(bgr, {x, bar.y - 3}, {x, bar.y + bar.height + 2}, cv::Scalar(0, 0, 255), 2);
  }
}

namespace {

double nice_step(double range, int target_ticks) {
  const double raw = range / std::max(target_ticks, 1);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

// Dashes of 6 px continuing across consecutive segments (phase carries the length drawn so far).
void dashed_line(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& c, int thick, double& phase) {
  const double dash = 6.0, len = cv::norm(b - a);
  double s = 0;
  while (s < len) {
    const double pos = phase + s;
    const double e = std::min(len, s + (std::floor(pos / dash) + 1) * dash - pos);
    if (static_cast<long>(std::floor(pos / dash)) % 2 == 0)
      cv::line(img, a + (b - a) * (s / len), a + (b - a) * (e / len), c, thick, cv::LINE_AA);
    s = e;
  }
  phase += len;
}

}  // namespace

cv::Mat render_force_depth_plot(const PalpationAnalysis& a, cv::Size size) {
  cv::Mat img(size, CV_8UC3, kWhite);
  const int left = 70, right = 20, top = 40, bottom = 60;
  const cv::Rect plot(left, top, size.width - left - right, size.height - top - bottom);
  double xmax = 1.0, ymax = std::max(1.0, a.target_force_n * 1.1);
  for (const auto& p : a.points) {
    const auto& e = p.press;
    for (std::size_t k = e.onset; k <= e.release && k < p.indentation_mm.size(); ++k) {
      xmax = std::max(xmax, p.indentation_mm[k]);
      ymax = std::max(ymax, e.force_smooth_n[k]);
    }
  }
  const double xs = nice_step(xmax, 8), ys = nice_step(ymax, 6);
  xmax = std::ceil(xmax / xs) * xs;
  ymax = std::ceil(ymax / ys) * ys;
  auto to_px = [&](double x, double y) {
    return cv::Point(plot.x + cvRound(std::clamp(x / xmax, -0.02, 1.0) * plot.width),
                     plot.y + plot.height - cvRound(std::clamp(y / ymax, -0.02, 1.0) * plot.height));
  };
  // grid, ticks and labels
  for (double x = 0; x <= xmax + 1e-9; x += xs) {
    cv::line(img, to_px(x, 0), to_px(x, ymax), cv::Scalar(230, 230, 230), 1);
    cv::line(img, to_px(x, 0), to_px(x, 0) + cv::Point(0, 5), kBlack, 1);
    const std::string s = fixed(x, xs < 1 ? 1 : 0);
    cv::putText(img, s, to_px(x, 0) + cv::Point(-8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.45, kBlack, 1, cv::LINE_AA);
  }
  for (double y = 0; y <= ymax + 1e-9; y += ys) {
    cv::line(img, to_px(0, y), to_px(xmax, y), cv::Scalar(230, 230, 230), 1);
    cv::line(img, to_px(0, y), to_px(0, y) - cv::Point(5, 0), kBlack, 1);
    const std::string s = fixed(y, ys < 1 ? 1 : 0);
    cv::putText(img, s, to_px(0, y) + cv::Point(-40, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, kBlack, 1, cv::LINE_AA);
  }
  cv::rectangle(img, plot, kBlack, 1);
  cv::putText(img, "indentation [mm]", {plot.x + plot.width / 2 - 70, size.height - 18}, cv::FONT_HERSHEY_SIMPLEX, 0.55, kBlack, 1, cv::LINE_AA);
  {
    cv::Mat label(24, 120, CV_8UC3, kWhite);
    cv::putText(label, "force [N]", {4, 17}, cv::FONT_HERSHEY_SIMPLEX, 0.55, kBlack, 1, cv::LINE_AA);
    cv::rotate(label, label, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y0 = std::max(0, plot.y + plot.height / 2 - 60);
    if (y0 + label.rows <= img.rows) label.copyTo(img(cv::Rect(4, y0, label.cols, label.rows)));
  }
  // target force line
  if (a.target_force_n > 0 && a.target_force_n <= ymax) {
    double phase = 0;
    dashed_line(img, to_px(0, a.target_force_n), to_px(xmax, a.target_force_n), cv::Scalar(0, 150, 0), 1, phase);
    cv::putText(img, "target " + fixed(a.target_force_n, 1) + " N", to_px(0, a.target_force_n) + cv::Point(6, -6),
                cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 150, 0), 1, cv::LINE_AA);
  }
  // curves
  for (const auto& p : a.points) {
    const auto& e = p.press;
    const cv::Scalar c = p.used() ? class_colour(p.cls) : cv::Scalar(200, 200, 200);
    for (std::size_t k = e.onset + 1; k <= e.peak && k < p.indentation_mm.size(); ++k)
      cv::line(img, to_px(p.indentation_mm[k - 1], e.force_smooth_n[k - 1]), to_px(p.indentation_mm[k], e.force_smooth_n[k]), c, 2, cv::LINE_AA);
    double phase = 0;
    for (std::size_t k = e.peak + 1; k <= e.release && k < p.indentation_mm.size(); ++k)
      dashed_line(img, to_px(p.indentation_mm[k - 1], e.force_smooth_n[k - 1]), to_px(p.indentation_mm[k], e.force_smooth_n[k]), c, 1, phase);
  }
  // legend and title
  const char* feature = to_string(a.feature);
  cv::putText(img, std::string("force-depth curves, ") + std::to_string(a.points.size()) + " presses, grouped on " + feature,
              {plot.x, 24}, cv::FONT_HERSHEY_SIMPLEX, 0.55, kBlack, 1, cv::LINE_AA);
  int ly = plot.y + 18;
  auto entry = [&](const cv::Scalar& c, const std::string& s, bool dashed) {
    const cv::Point a0(plot.x + 12, ly - 4), a1(plot.x + 42, ly - 4);
    if (dashed) { double phase = 0; dashed_line(img, a0, a1, c, 1, phase); }
    else cv::line(img, a0, a1, c, 2, cv::LINE_AA);
    cv::putText(img, s, {plot.x + 50, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.45, kBlack, 1, cv::LINE_AA);
    ly += 18;
  };
  if (a.contrast()) {
    entry(kStiff, "stiff (loading)", false);
    entry(kSoft, "soft (loading)", false);
  } else {
    entry(kNone, std::string(to_string(a.status)) + " (loading)", false);
  }
  entry(kBlack, "unloading", true);
  return img;
}

}  // namespace palpation::stiffness
