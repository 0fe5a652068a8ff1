#include "stiffness/region.h"

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace palpation::stiffness {

std::optional<cv::Rect2d> thesis_rectangle(const std::vector<cv::Point2d>& p, const std::vector<StiffnessClass>& cls) {
  double x0 = HUGE_VAL, y0 = HUGE_VAL, x1 = -HUGE_VAL, y1 = -HUGE_VAL;
  bool any = false;
  for (std::size_t i = 0; i < p.size() && i < cls.size(); ++i) {
    if (cls[i] != StiffnessClass::Stiff) continue;
    any = true;
    x0 = std::min(x0, p[i].x); x1 = std::max(x1, p[i].x);
    y0 = std::min(y0, p[i].y); y1 = std::max(y1, p[i].y);
  }
  if (!any) return std::nullopt;
  return cv::Rect2d(x0, y0, x1 - x0, y1 - y0);  // MaximalAreaSpan(x_min, y_min, x_max, y_max)
}

namespace {

// Median over the points of the distance to the nearest other point farther than `r_min`
// (coincident points never count); 0 when no point has such a neighbour.
double median_nearest_distance(const std::vector<cv::Point2d>& p, double r_min) {
  std::vector<double> nn;
  for (std::size_t i = 0; i < p.size(); ++i) {
    double best = HUGE_VAL;
    for (std::size_t j = 0; j < p.size(); ++j)
      if (j != i) {
        const double d = cv::norm(p[i] - p[j]);
        if (d > 1e-9 && d > r_min) best = std::min(best, d);
      }
    if (std::isfinite(best)) nn.push_back(best);
  }
  if (nn.empty()) return 0.0;
  std::nth_element(nn.begin(), nn.begin() + static_cast<long>(nn.size() / 2), nn.end());
  return nn[nn.size() / 2];
}

double median_spacing(const std::vector<cv::Point2d>& p) { return median_nearest_distance(p, 0.0); }

// The spacing of the pressed places, for the Gaussian field's length: the nearest-neighbour
// median not counting points nearer than a quarter of sqrt(hull area / n) — a press repeated
// at (nearly) the same place is the same place, and would otherwise shrink the length to the
// repeat's offset and the field to spikes around the points.
double place_spacing(const std::vector<cv::Point2d>& p) {
  if (p.size() < 3) return median_spacing(p);
  std::vector<cv::Point2f> pf(p.begin(), p.end()), hull;
  cv::convexHull(pf, hull);
  const double r_min = 0.25 * std::sqrt(std::max(0.0, cv::contourArea(hull)) / static_cast<double>(p.size()));
  const double spacing = median_nearest_distance(p, r_min);
  return spacing > 0 ? spacing : median_spacing(p);
}

double tps_kernel(double r2) { return r2 > 0 ? 0.5 * r2 * std::log(r2) : 0.0; }  // r^2 log r

// One interpolant: its radial kernel of the squared distance (in scaled coordinates), the
// polynomial terms beside it (3: 1, x, y; 1: the constant) and the diagonal regulariser.
struct FieldModel {
  FieldKernel kind = FieldKernel::ThinPlate;
  double inv_two_len2 = 0.0;  // Gaussian: 1 / (2 l^2)
  double smoothing = 0.0;
  int terms() const { return kind == FieldKernel::ThinPlate ? 3 : 1; }
  double operator()(double r2) const { return kind == FieldKernel::ThinPlate ? tps_kernel(r2) : std::exp(-r2 * inv_two_len2); }
};

// The nodes a field is evaluated at: every `step` pixels from a step-aligned origin, covering
// `roi` (pixels outside it are not needed by anything that reads the field).
struct FieldGrid {
  int x0 = 0, y0 = 0, step = 1, cols = 0, rows = 0;
  FieldGrid(cv::Rect roi, int s) : step(s) {
    x0 = (roi.x / s) * s;
    y0 = (roi.y / s) * s;
    cols = (roi.x + roi.width - 1 - x0) / s + 2;
    rows = (roi.y + roi.height - 1 - y0) / s + 2;
  }
  cv::Point2d node(int r, int c) const { return {static_cast<double>(x0 + c * step), static_cast<double>(y0 + r * step)}; }
};

cv::Mat idw_field(const std::vector<cv::Point2d>& p, const std::vector<double>& v, const FieldGrid& grid) {
  cv::Mat g(grid.rows, grid.cols, CV_32F);
  for (int r = 0; r < grid.rows; ++r)
    for (int c = 0; c < grid.cols; ++c) {
      const cv::Point2d q = grid.node(r, c);
      double sw = 0, sv = 0;
      bool exact = false;
      for (std::size_t i = 0; i < p.size(); ++i) {
        const double d2 = (q.x - p[i].x) * (q.x - p[i].x) + (q.y - p[i].y) * (q.y - p[i].y);
        if (d2 < 1e-12) { sv = v[i]; sw = 1; exact = true; break; }
        const double w = 1.0 / d2;
        sw += w; sv += w * v[i];
      }
      g.at<float>(r, c) = static_cast<float>(exact ? sv : sv / sw);
    }
  return g;
}

}  // namespace

cv::Mat palpated_area_mask(const std::vector<cv::Point2d>& points_px, cv::Size size, const RegionOptions& o) {
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  if (points_px.empty()) return mask;
  std::vector<cv::Point2f> pf(points_px.begin(), points_px.end());
  std::vector<cv::Point2f> hull;
  cv::convexHull(pf, hull);
  std::vector<cv::Point> poly;
  for (const auto& h : hull) poly.emplace_back(cvRound(h.x), cvRound(h.y));
  if (poly.size() >= 3) cv::fillConvexPoly(mask, poly, 255);
  const int margin = static_cast<int>(std::ceil(std::max(o.min_hull_margin_px, o.hull_margin_spacing * median_spacing(points_px))));
  // Degenerate hulls (1-2 points, collinear) still get the margin band around them.
  for (std::size_t i = 0; i + 1 < poly.size(); ++i) cv::line(mask, poly[i], poly[i + 1], 255, 1);
  for (const auto& q : poly) cv::circle(mask, q, 0, 255, -1);
  if (margin > 0) {  // dilation by a disc of radius `margin`, via the distance to the hull
    // Only around the hull: every pixel within `margin` of it lies in its bounding box grown by
    // the margin, and the box holds the whole hull, so the distances there are the same.
    const cv::Rect box = cv::boundingRect(mask);
    const cv::Rect roi = cv::Rect(box.x - margin - 1, box.y - margin - 1, box.width + 2 * margin + 2,
                                  box.height + 2 * margin + 2) & cv::Rect(0, 0, size.width, size.height);
    cv::Mat dist;
    cv::distanceTransform(mask(roi) == 0, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    cv::Mat dilated = cv::Mat::zeros(size, CV_8U);
    dilated(roi).setTo(255, dist <= margin);
    mask = dilated;
  }
  return mask;
}

namespace {

// Kernel fields through the same points for several value columns at once: the fit is linear
// in the values, so the system is factorised once and the kernel at the grid nodes evaluated
// once. Returns one grid of node values per column, or nothing when the system is singular.
std::vector<cv::Mat> kernel_grids(const std::vector<cv::Point2d>& p, const Eigen::MatrixXd& values, double scale,
                                  const FieldGrid& grid, const FieldModel& model) {
  const int n = static_cast<int>(p.size());
  const int m = model.terms();
  std::vector<cv::Mat> grids;
  if (n < m) return grids;
  // Coordinates divided by `scale` (~[0, 1]) so the system is well conditioned.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n + m, n + m);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + m, values.cols());
  for (int i = 0; i < n; ++i) {
    const cv::Point2d& pi = p[static_cast<std::size_t>(i)];
    for (int j = 0; j < n; ++j) {
      const double dx = (pi.x - p[static_cast<std::size_t>(j)].x) / scale, dy = (pi.y - p[static_cast<std::size_t>(j)].y) / scale;
      a(i, j) = model(dx * dx + dy * dy);
    }
    a(i, i) += model.smoothing;
    a(i, n) = a(n, i) = 1.0;
    if (m == 3) {
      a(i, n + 1) = a(n + 1, i) = pi.x / scale;
      a(i, n + 2) = a(n + 2, i) = pi.y / scale;
    }
    rhs.row(i) = values.row(i);
  }
  Eigen::FullPivLU<Eigen::MatrixXd> lu(a);
  if (!lu.isInvertible()) return grids;
  const Eigen::MatrixXd w = lu.solve(rhs);
  // Kernel at every node (one row per node), then all columns in one product.
  Eigen::MatrixXd basis(static_cast<Eigen::Index>(grid.rows) * grid.cols, n + m);
  for (int r = 0; r < grid.rows; ++r)
    for (int c = 0; c < grid.cols; ++c) {
      const Eigen::Index row = static_cast<Eigen::Index>(r) * grid.cols + c;
      const cv::Point2d q = grid.node(r, c);
      const double x = q.x / scale, y = q.y / scale;
      for (int i = 0; i < n; ++i) {
        const double dx = x - p[static_cast<std::size_t>(i)].x / scale, dy = y - p[static_cast<std::size_t>(i)].y / scale;
        basis(row, i) = model(dx * dx + dy * dy);
      }
      basis(row, n) = 1.0;
      if (m == 3) {
        basis(row, n + 1) = x;
        basis(row, n + 2) = y;
      }
    }
  const Eigen::MatrixXd f = basis * w;
  for (Eigen::Index k = 0; k < f.cols(); ++k) {
    cv::Mat g(grid.rows, grid.cols, CV_32F);
    for (int r = 0; r < grid.rows; ++r)
      for (int c = 0; c < grid.cols; ++c) g.at<float>(r, c) = static_cast<float>(f(static_cast<Eigen::Index>(r) * grid.cols + c, k));
    grids.push_back(g);
  }
  return grids;
}

// Bilinear between the nodes (node (r, c) exactly at its pixel) over `roi` of an image of
// `size`; 0 elsewhere (not estimated: nothing reads the field outside the palpated area).
cv::Mat upsample_grid(const cv::Mat& g, const FieldGrid& grid, cv::Rect roi, cv::Size size) {
  cv::Mat out = cv::Mat::zeros(size, CV_32F);
  const float inv = 1.0f / static_cast<float>(grid.step);
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const int ry = (y - grid.y0) / grid.step;
    const float fy = static_cast<float>(y - grid.y0 - ry * grid.step) * inv;
    const float* g0 = g.ptr<float>(ry);
    const float* g1 = g.ptr<float>(std::min(ry + 1, g.rows - 1));
    float* o = out.ptr<float>(y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const int cx = (x - grid.x0) / grid.step;
      const int cx1 = std::min(cx + 1, g.cols - 1);
      const float fx = static_cast<float>(x - grid.x0 - cx * grid.step) * inv;
      const float top = g0[cx] + (g0[cx1] - g0[cx]) * fx, bottom = g1[cx] + (g1[cx1] - g1[cx]) * fx;
      o[x] = top + (bottom - top) * fy;
    }
  }
  return out;
}

// Fields for several value columns over `roi`: the options' kernel, or inverse-distance
// weighting where its system is singular.
std::vector<cv::Mat> interpolate_fields(const std::vector<cv::Point2d>& p, const Eigen::MatrixXd& values, cv::Size size,
                                        cv::Rect roi, const RegionOptions& o) {
  const FieldGrid grid(roi, std::max(o.grid_step_px, 1));
  const double scale = std::max(1.0, static_cast<double>(std::max(size.width, size.height)));
  FieldModel model;
  model.kind = o.kernel;
  model.smoothing = o.kernel == FieldKernel::ThinPlate ? o.tps_smoothing : o.gaussian_smoothing;
  std::vector<cv::Mat> grids;
  if (o.kernel == FieldKernel::Gaussian) {
    const double len = o.kernel_length_spacing * place_spacing(p) / scale;
    if (len > 0) {
      model.inv_two_len2 = 1.0 / (2.0 * len * len);
      grids = kernel_grids(p, values, scale, grid, model);
    }
  } else {
    grids = kernel_grids(p, values, scale, grid, model);  // none for fewer than 3 points
  }
  std::vector<cv::Mat> out;
  for (int k = 0; k < values.cols(); ++k) {
    if (p.empty()) {
      out.emplace_back(size, CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
      continue;
    }
    cv::Mat g;
    if (!grids.empty()) g = grids[static_cast<std::size_t>(k)];
    else {
      const Eigen::VectorXd col = values.col(k);
      g = idw_field(p, std::vector<double>(col.data(), col.data() + col.size()), grid);
    }
    out.push_back(upsample_grid(g, grid, roi, size));
  }
  return out;
}

struct DisjointSets {
  std::vector<int> parent;
  explicit DisjointSets(std::size_t n) : parent(n) { for (std::size_t i = 0; i < n; ++i) parent[i] = static_cast<int>(i); }
  int find(int i) { while (parent[static_cast<std::size_t>(i)] != i) i = parent[static_cast<std::size_t>(i)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(i)])]; return i; }
  void join(int a, int b) { parent[static_cast<std::size_t>(find(a))] = find(b); }
};

}  // namespace

cv::Mat interpolate_field(const std::vector<cv::Point2d>& p, const std::vector<double>& v, cv::Size size,
                          const RegionOptions& o) {
  Eigen::MatrixXd values(static_cast<Eigen::Index>(p.size()), 1);
  for (std::size_t i = 0; i < p.size(); ++i) values(static_cast<Eigen::Index>(i), 0) = v[i];
  return interpolate_fields(p, values, size, cv::Rect(0, 0, size.width, size.height), o).front();
}

bool soft_point_between(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& q) {
  // Strictly inside the circle on ab as diameter <=> the angle aqb is obtuse.
  return (a - q).dot(b - q) < 0.0;
}

std::vector<int> stiff_point_components(const std::vector<cv::Point2d>& p, const std::vector<StiffnessClass>& cls) {
  return stiff_point_components(p, cls, std::vector<bool>(p.size(), true));
}

std::vector<int> stiff_point_components(const std::vector<cv::Point2d>& p, const std::vector<StiffnessClass>& cls,
                                        const std::vector<bool>& separates) {
  const std::size_t n = std::min({p.size(), cls.size(), separates.size()});
  std::vector<int> comp(p.size(), -1);
  DisjointSets sets(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (cls[i] != StiffnessClass::Stiff) continue;
    for (std::size_t j = i + 1; j < n; ++j) {
      if (cls[j] != StiffnessClass::Stiff) continue;
      bool separated = false;
      for (std::size_t k = 0; k < n && !separated; ++k)
        separated = cls[k] != StiffnessClass::Stiff && separates[k] && soft_point_between(p[i], p[j], p[k]);
      if (!separated) sets.join(static_cast<int>(i), static_cast<int>(j));
    }
  }
  std::vector<int> id_of_root(n, -1);
  int next = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (cls[i] != StiffnessClass::Stiff) continue;
    const auto root = static_cast<std::size_t>(sets.find(static_cast<int>(i)));
    if (id_of_root[root] < 0) id_of_root[root] = next++;
    comp[i] = id_of_root[root];
  }
  return comp;
}

namespace {

// The points with a finite value, their values and classes.
struct RegionPoints {
  std::vector<cv::Point2d> px;
  std::vector<double> value;
  std::vector<StiffnessClass> cls;
};

RegionPoints finite_points(const std::vector<cv::Point2d>& points_px, const std::vector<double>& values,
                           const Grouping& grouping) {
  RegionPoints r;
  for (std::size_t i = 0; i < points_px.size() && i < values.size(); ++i) {
    if (!std::isfinite(values[i])) continue;
    r.px.push_back(points_px[i]);
    r.value.push_back(values[i]);
    r.cls.push_back(i < grouping.cls.size() ? grouping.cls[i] : StiffnessClass::None);
  }
  return r;
}

// Lumps: stiff points joined unless a soft point lies between them (stiff_point_components);
// the lump of each point, -1 for non-stiff ones.
std::vector<int> lump_of_points(const RegionPoints& q, double soft_mean, double stiff_mean, const RegionOptions& o) {
  std::vector<int> comp(q.px.size(), -1);
  if (o.separate_by_soft_points) {
    std::vector<bool> separates(q.px.size());
    for (std::size_t i = 0; i < q.px.size(); ++i)
      separates[i] = (q.value[i] - soft_mean) / (stiff_mean - soft_mean) <= o.separating_index_max;
    comp = stiff_point_components(q.px, q.cls, separates);
  } else
    for (std::size_t i = 0; i < q.px.size(); ++i) comp[i] = q.cls[i] == StiffnessClass::Stiff ? 0 : -1;
  return comp;
}

// Column 0: the field's values at all points. With several lumps, column 1 + l: the same points
// with the stiff points of the other lumps set to the soft level (one factorisation and one
// kernel evaluation for all: the spline is linear in the values).
Eigen::MatrixXd values_by_lump(const RegionPoints& q, const std::vector<int>& comp, int lumps, double soft_mean) {
  const int columns = lumps > 1 ? lumps + 1 : 1;
  Eigen::MatrixXd values(static_cast<Eigen::Index>(q.px.size()), columns);
  for (std::size_t i = 0; i < q.px.size(); ++i) {
    values(static_cast<Eigen::Index>(i), 0) = q.value[i];
    for (int l = 0; l + 1 < columns; ++l)
      values(static_cast<Eigen::Index>(i), l + 1) = (comp[i] >= 0 && comp[i] != l) ? soft_mean : q.value[i];
  }
  return values;
}

// Each connected component of the plain field above the level belongs to the lump of the
// stiff points inside it: the owning lump per pixel (-1 none), or -2 for a component that holds
// stiff points of several lumps (it bridges a gap that a soft press measured).
cv::Mat component_owners(const cv::Mat& above, const std::vector<cv::Point2d>& px, const std::vector<int>& comp,
                         cv::Mat& component, int& components) {
  const cv::Size size = above.size();
  components = cv::connectedComponents(above, component, 8, CV_32S);
  std::vector<int> lump_of_component(static_cast<std::size_t>(components), -1);  // -1 none, -2 several
  for (std::size_t i = 0; i < px.size(); ++i) {
    if (comp[i] < 0) continue;
    const int x = cvRound(px[i].x), y = cvRound(px[i].y);
    if (x < 0 || y < 0 || x >= size.width || y >= size.height) continue;
    const int c = component.at<int>(y, x);
    if (c == 0) continue;
    int& l = lump_of_component[static_cast<std::size_t>(c)];
    l = (l == -1 || l == comp[i]) ? comp[i] : -2;
  }
  cv::Mat owner(size, CV_32S, cv::Scalar(-1));
  for (int c = 1; c < components; ++c)
    if (lump_of_component[static_cast<std::size_t>(c)] != -1) owner.setTo(lump_of_component[static_cast<std::size_t>(c)], component == c);
  return owner;
}

// Inside the bridging components (owner -2) only the per-lump fields decide: each pixel goes
// to the lump whose index is largest, if that index is above the level; pixels that two lumps'
// fields both put above it are left out (the presses do not say which lump they belong to).
// The shown index there is the largest per-lump one.
void split_bridged_pixels(const std::vector<cv::Mat>& lump_indices, double level, const cv::Mat& bridged,
                          cv::Mat& owner, cv::Mat& stiffness_index) {
  const cv::Size size = owner.size();
  cv::Mat best(size, CV_32F, cv::Scalar(-HUGE_VALF)), second(size, CV_32F, cv::Scalar(-HUGE_VALF));
  cv::Mat best_lump(size, CV_32S, cv::Scalar(-1));
  for (std::size_t l = 0; l < lump_indices.size(); ++l) {
    const cv::Mat& index = lump_indices[l];
    cv::max(second, cv::min(index, best), second);
    best_lump.setTo(static_cast<int>(l), index > best);
    cv::max(best, index, best);
  }
  cv::Mat split = best_lump.clone();
  split.setTo(-1, best <= level);
  split.setTo(-1, second > level);
  split.copyTo(owner, bridged);
  best.copyTo(stiffness_index, bridged);
}

// The outlines of lump l's pixels that hold at least one of its stiff points.
void add_lump_regions(const cv::Mat& owner, int l, const RegionPoints& q, const std::vector<int>& comp,
                      const RegionOptions& o, RegionEstimate& est) {
  cv::Mat mine = owner == l;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mine, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  for (auto& c : contours) {
    const double area = cv::contourArea(c);
    if (area < o.min_area_px) continue;
    StiffRegion r;
    for (std::size_t i = 0; i < q.px.size(); ++i)
      if (comp[i] == l && cv::pointPolygonTest(c, cv::Point2f(q.px[i]), false) >= 0) ++r.supporting_points;
    if (r.supporting_points == 0) continue;  // an interpolation overshoot, not supported by any point
    const cv::Moments m = cv::moments(c);
    r.centroid = m.m00 > 0 ? cv::Point2d(m.m10 / m.m00, m.m01 / m.m00) : cv::Point2d(c[0]);
    r.area_px = area;
    r.polygon = std::move(c);
    cv::fillPoly(est.stiff_mask, std::vector<std::vector<cv::Point>>{r.polygon}, 255);
    est.regions.push_back(std::move(r));
  }
}

}  // namespace

RegionEstimate estimate_regions(const std::vector<cv::Point2d>& points_px, const std::vector<double>& values,
                                const Grouping& grouping, cv::Size size, const RegionOptions& o) {
  RegionEstimate est;
  est.image_size = size;
  const RegionPoints q = finite_points(points_px, values, grouping);
  est.palpated_mask = palpated_area_mask(q.px, size, o);
  est.stiff_mask = cv::Mat::zeros(size, CV_8U);
  if (!grouping.contrast() || grouping.groups.size() < 2 || q.px.size() < 2) return est;

  // Iso-contour half-way between the soft tissue and the nearest stiff group.
  const double soft_mean = grouping.soft_level;
  const double stiff_mean = grouping.stiff_level;
  est.threshold_value = soft_mean + o.level * (stiff_mean - soft_mean);
  const std::vector<int> comp = lump_of_points(q, soft_mean, stiff_mean, o);
  const int lumps = comp.empty() ? 0 : std::max(0, *std::max_element(comp.begin(), comp.end()) + 1);
  if (lumps == 0) return est;

  // The field is read only inside the palpated area: evaluated over its bounding box.
  const cv::Rect roi = cv::boundingRect(est.palpated_mask);
  const std::vector<cv::Mat> fields = interpolate_fields(q.px, values_by_lump(q, comp, lumps, soft_mean), size, roi, o);
  // Index: 0 at the soft mean, 1 at the stiff mean, whichever direction the feature runs.
  auto index_of = [&](const cv::Mat& field) -> cv::Mat { return (field - soft_mean) / (stiff_mean - soft_mean); };
  est.stiffness_index = index_of(fields.front());
  cv::Mat above = est.stiffness_index > o.level;
  above.setTo(0, est.palpated_mask == 0);
  cv::Mat component;
  int components = 0;
  cv::Mat owner = component_owners(above, q.px, comp, component, components);
  if (lumps > 1) {
    const cv::Mat bridged = owner == -2;
    if (cv::countNonZero(bridged) > 0) {
      std::vector<cv::Mat> lump_indices;
      for (int l = 0; l < lumps; ++l) lump_indices.push_back(index_of(fields[static_cast<std::size_t>(l + 1)]));
      split_bridged_pixels(lump_indices, o.level, bridged, owner, est.stiffness_index);
    }
  }
  for (int l = 0; l < lumps; ++l) add_lump_regions(owner, l, q, comp, o, est);
  std::sort(est.regions.begin(), est.regions.end(), [](const StiffRegion& a, const StiffRegion& b) { return a.area_px > b.area_px; });
  return est;
}

double dice(const cv::Mat& a, const cv::Mat& b) {
  CV_Assert(a.size() == b.size());
  const int na = cv::countNonZero(a), nb = cv::countNonZero(b);
  if (na + nb == 0) return 1.0;
  cv::Mat both;
  cv::bitwise_and(a != 0, b != 0, both);
  return 2.0 * cv::countNonZero(both) / static_cast<double>(na + nb);
}

const char* to_string(FieldKernel k) { return k == FieldKernel::Gaussian ? "gaussian" : "thin_plate"; }

}  // namespace palpation::stiffness
