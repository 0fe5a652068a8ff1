#include "surface/strain.h"

#include <core/numbers.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace palpation::surface {

namespace {
using numbers::kNaN;
}  // namespace

Result<std::vector<TemplatePair>> parse_pairs(const std::string& text, int count) {
  using R = Result<std::vector<TemplatePair>>;
  std::vector<TemplatePair> out;
  std::set<std::pair<int, int>> seen;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, end - start);
    const std::size_t dash = item.find('-');
    std::int64_t a = 0, b = 0;
    if (dash == std::string::npos || !numbers::parse_int64(std::string_view(item).substr(0, dash), a) ||
        !numbers::parse_int64(std::string_view(item).substr(dash + 1), b))
      return R::failure("pair '" + item + "' is not A-B (template indices)");
    if (a < 0 || b < 0 || a >= count || b >= count)
      return R::failure("pair '" + item + "' names a template outside 0.." + std::to_string(count - 1));
    if (a == b) return R::failure("pair '" + item + "' pairs a template with itself");
    if (!seen.insert({std::min(a, b), std::max(a, b)}).second) return R::failure("pair '" + item + "' is repeated");
    out.push_back({static_cast<int>(a), static_cast<int>(b)});
    start = end + 1;
  }
  if (out.empty()) return R::failure("no pairs given");
  return out;
}

// eq. 3.18.
std::vector<double> lateral_strain(const std::vector<cv::Point2d>& a, const std::vector<cv::Point2d>& b) {
  const std::size_t n = std::min(a.size(), b.size());
  std::vector<double> eps(n, kNaN);
  double ds0 = kNaN;
  for (std::size_t i = 0; i < n; ++i) {
    if (!numbers::finite_point(a[i]) || !numbers::finite_point(b[i])) continue;
    const double ds = cv::norm(a[i] - b[i]);
    if (!std::isfinite(ds0)) {
      if (!(ds > 0.0)) continue;
      ds0 = ds;
    }
    eps[i] = ds / ds0 - 1.0;
  }
  return eps;
}

StrainSwing strain_swing(const std::vector<double>& strain) {
  StrainSwing s;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo, sum = 0.0, sum2 = 0.0;
  for (double v : strain) {
    if (!std::isfinite(v)) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    sum += v;
    sum2 += v * v;
    ++s.samples;
  }
  if (s.samples < 2) {
    s.peak_to_peak = s.std_dev = kNaN;
    return s;
  }
  s.peak_to_peak = hi - lo;
  const double mean = sum / s.samples;
  s.std_dev = std::sqrt(std::max(0.0, sum2 / s.samples - mean * mean));
  return s;
}

ScanLayout scan_layout(const cv::Rect2d& region, const ScanOptions& o) {
  ScanLayout l;
  const double step = o.spacing_px;
  if (!(step > 0.0) || region.width < step || region.height < step) return l;
  const int nx = static_cast<int>(std::floor(region.width / step));
  const int ny = static_cast<int>(std::floor(region.height / step));
  // Centred lattice: the leftover split on both sides.
  const double x0 = region.x + (region.width - (nx - 1) * step) / 2.0;
  const double y0 = region.y + (region.height - (ny - 1) * step) / 2.0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) l.points.emplace_back(x0 + i * step, y0 + j * step);
  const double pi = 3.14159265358979323846;
  for (double dir : o.directions_deg) {
    // Lattice neighbour nearest this direction (steps of one in x and/or y).
    const double r = dir * pi / 180.0;
    int di = static_cast<int>(std::lround(std::cos(r) * std::sqrt(2.0)));
    int dj = static_cast<int>(std::lround(std::sin(r) * std::sqrt(2.0)));
    di = std::clamp(di, -1, 1);
    dj = std::clamp(dj, -1, 1);
    if (di == 0 && dj == 0) continue;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int i2 = i + di, j2 = j + dj;
        if (i2 < 0 || j2 < 0 || i2 >= nx || j2 >= ny) continue;
        l.pairs.push_back({j * nx + i, j2 * nx + i2});
        l.pair_direction_deg.push_back(dir);
      }
  }
  return l;
}

std::vector<PairStrain> rank_pairs(const std::vector<TemplatePair>& pairs, const std::vector<StrainSwing>& swings,
                                   const std::vector<cv::Point2d>& midpoints, int min_samples) {
  std::vector<PairStrain> out(pairs.size());
  std::vector<double> valid;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    out[i].pair = static_cast<int>(i);
    out[i].templates = pairs[i];
    out[i].swing = i < swings.size() ? swings[i] : StrainSwing{kNaN, kNaN, 0};
    out[i].midpoint_px = i < midpoints.size() ? midpoints[i] : cv::Point2d(kNaN, kNaN);
    out[i].damping = kNaN;
    if (out[i].swing.samples >= min_samples && std::isfinite(out[i].swing.peak_to_peak))
      valid.push_back(out[i].swing.peak_to_peak);
  }
  if (valid.empty()) return out;
  std::vector<double> sorted = valid;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  double median = sorted[sorted.size() / 2];
  if (sorted.size() % 2 == 0) {
    const double lower = *std::max_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2));
    median = 0.5 * (median + lower);
  }
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < out.size(); ++i)
    if (out[i].swing.samples >= min_samples && std::isfinite(out[i].swing.peak_to_peak)) {
      order.push_back(i);
      out[i].damping = median > 0.0 ? 1.0 - out[i].swing.peak_to_peak / median : 0.0;
    }
  std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
    return out[x].swing.peak_to_peak < out[y].swing.peak_to_peak;
  });
  for (std::size_t r = 0; r < order.size(); ++r) out[order[r]].rank = static_cast<int>(r + 1);
  return out;
}

DampingMap damping_map(const cv::Rect2d& region, const std::vector<PairStrain>& pairs, const DampingMapOptions& o) {
  DampingMap m;
  m.region_px = region;
  m.cell_px = o.cell_px;
  const int w = std::max(1, static_cast<int>(std::ceil(region.width / o.cell_px)));
  const int h = std::max(1, static_cast<int>(std::ceil(region.height / o.cell_px)));
  m.damping.create(h, w, CV_32F);
  std::vector<const PairStrain*> used;
  for (const auto& p : pairs)
    if (p.rank > 0 && std::isfinite(p.damping) && std::isfinite(p.midpoint_px.x)) used.push_back(&p);
  if (used.empty()) {
    m.damping.setTo(kNaN);
    m.stiff.reason = "no pair with a strain swing";
    return m;
  }
  // Gaussian-weighted mean of the pairs' damping at each cell (Nadaraya-Watson).
  const double inv2s2 = 1.0 / (2.0 * o.sigma_px * o.sigma_px);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Point2d c(region.x + (x + 0.5) * o.cell_px, region.y + (y + 0.5) * o.cell_px);
      double sw = 0.0, sd = 0.0;
      for (const PairStrain* p : used) {
        const cv::Point2d d = c - p->midpoint_px;
        const double wt = std::exp(-(d.x * d.x + d.y * d.y) * inv2s2);
        sw += wt;
        sd += wt * p->damping;
      }
      m.damping.at<float>(y, x) = sw > 1e-6 ? static_cast<float>(sd / sw) : std::numeric_limits<float>::quiet_NaN();
    }
  // The stiff region: the connected cells around the maximum above level x maximum.
  double peak = -1e300;
  cv::Point peak_cell(-1, -1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = m.damping.at<float>(y, x);
      if (std::isfinite(v) && v > peak) peak = v, peak_cell = {x, y};
    }
  StiffRegion& s = m.stiff;
  s.peak_damping = peak;
  if (peak_cell.x < 0 || peak < o.min_damping) {
    s.reason = "no stiffness contrast: the most damped place stretches only " +
               numbers::format_fixed(std::max(0.0, peak) * 100.0, 0) + " % less than the typical pair";
    return m;
  }
  cv::Mat above = cv::Mat::zeros(h, w, CV_8U);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float v = m.damping.at<float>(y, x);
      if (std::isfinite(v) && v >= o.region_level * peak) above.at<uchar>(y, x) = 255;
    }
  cv::Mat labels;
  cv::connectedComponents(above, labels, 8, CV_32S);
  const int label = labels.at<int>(peak_cell);
  double sw = 0.0, sx = 0.0, sy = 0.0;
  int x0 = w, y0 = h, x1 = -1, y1 = -1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (labels.at<int>(y, x) != label) continue;
      const double v = m.damping.at<float>(y, x);
      sw += v;
      sx += v * x;
      sy += v * y;
      x0 = std::min(x0, x), y0 = std::min(y0, y), x1 = std::max(x1, x), y1 = std::max(y1, y);
    }
  s.found = true;
  s.box_px = cv::Rect2d(region.x + x0 * o.cell_px, region.y + y0 * o.cell_px, (x1 - x0 + 1) * o.cell_px,
                        (y1 - y0 + 1) * o.cell_px);
  s.centre_px = cv::Point2d(region.x + (sx / sw + 0.5) * o.cell_px, region.y + (sy / sw + 0.5) * o.cell_px);
  // Confidence: Welch's t of the swings inside vs outside the region.
  std::vector<double> in, out;
  for (const PairStrain* p : used) {
    const int cx = static_cast<int>((p->midpoint_px.x - region.x) / o.cell_px);
    const int cy = static_cast<int>((p->midpoint_px.y - region.y) / o.cell_px);
    const bool inside = cx >= 0 && cy >= 0 && cx < w && cy < h && labels.at<int>(cy, cx) == label;
    (inside ? in : out).push_back(p->swing.peak_to_peak);
  }
  s.pairs_inside = static_cast<int>(in.size());
  const auto stats = [](const std::vector<double>& v, double& mean, double& var) {
    mean = 0.0;
    for (double x : v) mean += x / static_cast<double>(v.size());
    var = 0.0;
    for (double x : v) var += (x - mean) * (x - mean) / std::max<double>(1.0, static_cast<double>(v.size()) - 1.0);
  };
  if (in.empty() || out.size() < 2) {
    s.confidence = 0.0;
    return m;
  }
  double mi, vi, mo, vo;
  stats(in, mi, vi);
  stats(out, mo, vo);
  // One inside pair: its variance is taken as the outside pairs'.
  if (in.size() < 2) vi = vo;
  const double se = std::sqrt(vi / static_cast<double>(in.size()) + vo / static_cast<double>(out.size()));
  const double t = se > 0.0 ? (mo - mi) / se : (mo > mi ? 1e9 : 0.0);
  s.confidence = t > 0.0 ? std::erf(t / std::sqrt(2.0)) : 0.0;
  return m;
}

}  // namespace palpation::surface
