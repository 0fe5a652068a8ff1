#include "surface/plots.h"

#include <core/numbers.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::surface {

namespace {
const cv::Scalar kColours[] = {{200, 80, 30}, {40, 150, 40}, {30, 30, 210}, {180, 40, 180}, {30, 160, 200},
                               {120, 120, 0}, {0, 90, 160},  {100, 100, 100}};

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.45, cv::Scalar c = {0, 0, 0}) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, c, 1, cv::LINE_AA);
}
}  // namespace

cv::Mat line_plot(const std::vector<double>& x, const std::vector<PlotSeries>& series, const PlotOptions& o) {
  cv::Mat img(o.size, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 30, bottom = 45;
  const cv::Rect area(left, top, o.size.width - left - right, o.size.height - top - bottom);
  const auto val = [&](double v) { return o.log_y ? (v > 0 ? std::log10(v) : NAN) : v; };
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (double v : x)
    if (std::isfinite(v)) x0 = std::min(x0, v), x1 = std::max(x1, v);
  for (const auto& s : series)
    for (double v : s.y) {
      const double w = val(v);
      if (std::isfinite(w)) y0 = std::min(y0, w), y1 = std::max(y1, w);
    }
  text(img, o.title, {left, 20}, 0.55);
  cv::rectangle(img, area, cv::Scalar(0, 0, 0));
  if (!(x1 > x0) || !(y1 >= y0)) {
    text(img, "no data", {area.x + 20, area.y + 40});
    return img;
  }
  if (y1 == y0) y0 -= 0.5, y1 += 0.5;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad, y1 += pad;
  const auto px = [&](double vx, double vy) {
    return cv::Point(area.x + static_cast<int>(std::lround((vx - x0) / (x1 - x0) * area.width)),
                     area.y + area.height - static_cast<int>(std::lround((vy - y0) / (y1 - y0) * area.height)));
  };
  for (int k = 0; k <= 4; ++k) {
    const double vx = x0 + (x1 - x0) * k / 4, vy = y0 + (y1 - y0) * k / 4;
    const cv::Point bx = px(vx, y0), by = px(x0, vy);
    cv::line(img, bx, bx + cv::Point(0, 5), cv::Scalar(0, 0, 0));
    text(img, numbers::format_general(vx, 3), bx + cv::Point(-12, 20), 0.4);
    cv::line(img, by, by - cv::Point(5, 0), cv::Scalar(0, 0, 0));
    text(img, o.log_y ? "1e" + numbers::format_general(vy, 2) : numbers::format_general(vy, 3), by + cv::Point(-65, 4),
         0.4);
  }
  text(img, o.x_label, {area.x + area.width / 2 - 40, o.size.height - 8});
  text(img, o.y_label, {5, top - 8}, 0.4);
  for (std::size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar c = kColours[s % (sizeof kColours / sizeof kColours[0])];
    cv::Point prev;
    bool has_prev = false;
    const auto& y = series[s].y;
    for (std::size_t k = 0; k < std::min(x.size(), y.size()); ++k) {
      const double w = val(y[k]);
      if (!std::isfinite(w) || !std::isfinite(x[k])) {
        has_prev = false;
        continue;
      }
      const cv::Point p = px(x[k], w);
      if (has_prev) cv::line(img, prev, p, c, 1, cv::LINE_AA);
      prev = p;
      has_prev = true;
    }
    text(img, series[s].name, {area.x + area.width - 150, area.y + 18 + 16 * static_cast<int>(s)}, 0.42, c);
  }
  return img;
}

cv::Mat damping_overlay(const cv::Mat& bgr, const DampingMap& map, const std::vector<cv::Point2d>& templates,
                        double alpha) {
  cv::Mat out = bgr.clone();
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  const cv::Rect region = cv::Rect(map.region_px) & cv::Rect(0, 0, out.cols, out.rows);
  if (region.area() > 0 && !map.damping.empty()) {
    // Damping -1..1 -> 0..255 (0 = stretches as much as the typical pair or more).
    cv::Mat d8(map.damping.size(), CV_8U);
    for (int y = 0; y < d8.rows; ++y)
      for (int x = 0; x < d8.cols; ++x) {
        const float v = map.damping.at<float>(y, x);
        d8.at<uchar>(y, x) = std::isfinite(v) ? cv::saturate_cast<uchar>(std::clamp(v, 0.0f, 1.0f) * 255.0f) : 0;
      }
    cv::Mat up, colour;
    cv::resize(d8, up, cv::Size(static_cast<int>(std::lround(map.damping.cols * map.cell_px)),
                                static_cast<int>(std::lround(map.damping.rows * map.cell_px))),
               0, 0, cv::INTER_LINEAR);
    cv::applyColorMap(up, colour, cv::COLORMAP_JET);
    const cv::Rect src_rect(static_cast<int>(region.x - map.region_px.x), static_cast<int>(region.y - map.region_px.y),
                            region.width, region.height);
    const cv::Rect ok = src_rect & cv::Rect(0, 0, colour.cols, colour.rows);
    const cv::Rect dst(region.x + ok.x - src_rect.x, region.y + ok.y - src_rect.y, ok.width, ok.height);
    cv::Mat roi = out(dst);
    cv::addWeighted(roi, 1.0 - alpha, colour(ok), alpha, 0.0, roi);
    cv::rectangle(out, region, cv::Scalar(255, 255, 255), 1);
  }
  for (const auto& p : templates)
    if (std::isfinite(p.x)) cv::circle(out, cv::Point(cvRound(p.x), cvRound(p.y)), 3, cv::Scalar(255, 255, 255), -1);
  if (map.stiff.found) {
    cv::rectangle(out, cv::Rect(map.stiff.box_px), cv::Scalar(0, 0, 255), 2);
    text(out, "stiff? confidence " + numbers::format_fixed(map.stiff.confidence, 2),
         cv::Point(cvRound(map.stiff.box_px.x), cvRound(map.stiff.box_px.y) - 6), 0.5, cv::Scalar(0, 0, 255));
  }
  return out;
}

}  // namespace palpation::surface
