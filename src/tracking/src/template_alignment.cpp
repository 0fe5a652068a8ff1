#include "tracking/template_alignment.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

const char* to_string(AlignmentStatus s) {
  switch (s) {
    case AlignmentStatus::converged: return "converged";
    case AlignmentStatus::not_converged: return "not_converged";
    case AlignmentStatus::diverged: return "diverged";
    case AlignmentStatus::left_image: return "left_image";
    case AlignmentStatus::no_reference: return "no_reference";
  }
  return "no_reference";
}

namespace {
// The mask's long axis from its second moments (the instrument's axis when it is elongated by
// at least `min_elongation`, the ratio of the principal standard deviations).
bool long_axis_of(const cv::Mat& mask, double min_elongation, double& axis_x, double& axis_y) {
  double m = 0, mx = 0, my = 0, mxx = 0, myy = 0, mxy = 0;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      const double w = mask.at<float>(y, x);
      m += w, mx += w * x, my += w * y, mxx += w * x * x, myy += w * y * y, mxy += w * x * y;
    }
  if (!(m > 0)) return false;
  const double cx = mx / m, cy = my / m;
  const double sxx = mxx / m - cx * cx, syy = myy / m - cy * cy, sxy = mxy / m - cx * cy;
  const double tr = sxx + syy, dt = std::sqrt(std::max(0.0, 0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy));
  const double l1 = 0.5 * tr + dt, l2 = 0.5 * tr - dt;
  if (!(l2 > 0 && std::sqrt(l1 / l2) >= min_elongation)) return false;
  const double a = 0.5 * std::atan2(2 * sxy, sxx - syy);
  axis_x = std::cos(a);
  axis_y = std::sin(a);
  return true;
}
}  // namespace

void TemplateAligner::set_reference(const cv::Mat& reference_patch, const cv::Mat& mask) {
  points_.clear();
  CV_Assert(reference_patch.rows == reference_patch.cols && reference_patch.channels() == 1);
  CV_Assert(mask.empty() || (mask.size() == reference_patch.size() && mask.type() == CV_32F));
  cv::Mat ref;
  reference_patch.convertTo(ref, CV_32F);
  if (options_.smoothing_sigma_px > 0)
    cv::GaussianBlur(ref, ref, cv::Size(0, 0), options_.smoothing_sigma_px, options_.smoothing_sigma_px,
                     cv::BORDER_REPLICATE);
  const int size = ref.rows;
  const double c = (size - 1) / 2.0;
  const int n = std::min(options_.template_size, size - 2);
  const double half = (n - 1) / 2.0;
  const int stride = std::max(1, options_.stride_px);
  const int first = static_cast<int>(std::ceil(c - half)), last = static_cast<int>(std::floor(c + half));
  parameters_ = options_.affine ? (options_.perspective ? 8 : 6) : 4;
  const int np = parameters_;
  cv::Matx<double, 8, 8> h = cv::Matx<double, 8, 8>::eye();  // unused parameters' block stays the identity
  for (int i = 0; i < np; ++i) h(i, i) = 0.0;
  double sw = 0.0, swv = 0.0, swvv = 0.0;
  for (int y = std::max(1, first); y <= std::min(size - 2, last); y += stride) {
    for (int x = std::max(1, first); x <= std::min(size - 2, last); x += stride) {
      const float w = mask.empty() ? 1.0f : mask.at<float>(y, x);
      if (w < options_.min_mask) continue;
      Point p;
      p.ux = static_cast<float>(x - c);
      p.uy = static_cast<float>(y - c);
      p.value = ref.at<float>(y, x);
      p.weight = w;
      const float gx = 0.5f * (ref.at<float>(y, x + 1) - ref.at<float>(y, x - 1));
      const float gy = 0.5f * (ref.at<float>(y + 1, x) - ref.at<float>(y - 1, x));
      if (options_.affine) {
        // dW/dp at the identity for W(u) = [1 + p0, p1; p2, 1 + p3] u + (p4, p5).
        p.sd[0] = gx * p.ux;
        p.sd[1] = gx * p.uy;
        p.sd[2] = gy * p.ux;
        p.sd[3] = gy * p.uy;
        p.sd[4] = gx;
        p.sd[5] = gy;
        // Homography rows (h20, h21): dx = -ux (ux, uy) . (dh20, dh21) x, likewise y.
        const float radial = gx * p.ux + gy * p.uy;
        p.sd[6] = options_.perspective ? -radial * p.ux : 0.0f;
        p.sd[7] = options_.perspective ? -radial * p.uy : 0.0f;
      } else {
        // dW/dp at the identity for W(u) = [1 + a, -b; b, 1 + a] u + t.
        p.sd[0] = gx * p.ux + gy * p.uy;
        p.sd[1] = -gx * p.uy + gy * p.ux;
        p.sd[2] = gx;
        p.sd[3] = gy;
        p.sd[4] = p.sd[5] = p.sd[6] = p.sd[7] = 0.0f;
      }
      for (int i = 0; i < np; ++i)
        for (int j = 0; j < np; ++j) h(i, j) += w * p.sd[i] * p.sd[j];
      sw += w;
      swv += w * p.value;
      swvv += w * static_cast<double>(p.value) * p.value;
      points_.push_back(p);
    }
  }
  if (points_.size() < 16 || !(sw > 0)) {
    points_.clear();
    return;
  }
  reference_mean_ = swv / sw;
  reference_std_ = std::sqrt(std::max(0.0, swvv / sw - reference_mean_ * reference_mean_));
  bool invertible = false;
  hessian_inverse_ = h.inv(cv::DECOMP_CHOLESKY, &invertible);
  if (!invertible || !(reference_std_ > 0)) points_.clear();
  samples_.resize(points_.size());
  has_axis_ = !mask.empty() && long_axis_of(mask, options_.min_axis_elongation, axis_x_, axis_y_);
}

namespace {
// Bilinear sample of a float image; the caller guarantees 0 <= x < cols - 1, 0 <= y < rows - 1.
inline float bilinear(const cv::Mat& image, double x, double y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = image.ptr<float>(y0) + x0;
  const float* r1 = reinterpret_cast<const float*>(reinterpret_cast<const uchar*>(r0) + image.step[0]);
  const float top = r0[0] + fx * (r0[1] - r0[0]);
  const float bottom = r1[0] + fx * (r1[1] - r1[0]);
  return top + fy * (bottom - top);
}
}  // namespace

cv::Matx22d linear_of(double scale, double rotation_deg) {
  // Counter-clockwise on screen by theta is the y-down rotation by -theta.
  const double phi = -rotation_deg * CV_PI / 180.0;
  const double c = scale * std::cos(phi), s = scale * std::sin(phi);
  return cv::Matx22d(c, -s, s, c);
}

void similarity_of(const cv::Matx22d& m, double& scale, double& rotation_deg) {
  const double det = m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0);
  scale = det > 0 ? std::sqrt(det) : 0.0;
  rotation_deg = -std::atan2(m(1, 0) - m(0, 1), m(0, 0) + m(1, 1)) * 180.0 / CV_PI;
}

double TemplateAligner::axis_rotation_deg(const cv::Matx22d& m) const {
  // Rotation of the instrument's axis: the angle from the reference axis to its image.
  const double ax = m(0, 0) * axis_x_ + m(0, 1) * axis_y_, ay = m(1, 0) * axis_x_ + m(1, 1) * axis_y_;
  return -std::atan2(axis_x_ * ay - axis_y_ * ax, axis_x_ * ax + axis_y_ * ay) * 180.0 / CV_PI;
}

Similarity TemplateAligner::describe(cv::Point2d centre, const cv::Matx22d& linear) const {
  // Scale sqrt(det A); rotation of the instrument's axis when there is one (affine models),
  // else of A's polar decomposition (exact for a similarity).
  Similarity t;
  t.centre = centre;
  similarity_of(linear, t.scale, t.rotation_deg);
  if (options_.affine && has_axis_) t.rotation_deg = axis_rotation_deg(linear);
  return t;
}

AlignmentResult TemplateAligner::align(const cv::Mat& image, const Similarity& start) const {
  return align(image, start.centre, linear_of(start.scale, start.rotation_deg));
}

namespace {
// H = [A + c g^T, c; g^T, 1]: x = centre + A u / (1 + g . u) in homogeneous coordinates.
cv::Matx33d homography_of(cv::Point2d centre, const cv::Matx22d& linear, const cv::Vec2d& g) {
  return cv::Matx33d(linear(0, 0) + centre.x * g[0], linear(0, 1) + centre.x * g[1], centre.x,
                     linear(1, 0) + centre.y * g[0], linear(1, 1) + centre.y * g[1], centre.y,  //
                     g[0], g[1], 1.0);
}

// Image positions of the template's corners (reference offsets +/-half) under H; false when a
// corner is behind the horizon of the homography.
bool warped_corners(const cv::Matx33d& m, double half, cv::Point2d out[4]) {
  const double us[4][2] = {{-half, -half}, {half, -half}, {half, half}, {-half, half}};
  for (int k = 0; k < 4; ++k) {
    const double w = m(2, 0) * us[k][0] + m(2, 1) * us[k][1] + m(2, 2);
    if (!(w > 0.2)) return false;
    out[k] = cv::Point2d((m(0, 0) * us[k][0] + m(0, 1) * us[k][1] + m(0, 2)) / w,
                         (m(1, 0) * us[k][0] + m(1, 1) * us[k][1] + m(1, 2)) / w);
  }
  return true;
}

// The parameter update dp as a homography D (similarity: [1 + a, -b; b, 1 + a] u + t).
cv::Matx33d update_homography(const cv::Vec<double, 8>& dp, bool affine, bool projective) {
  if (affine)
    return cv::Matx33d(1.0 + dp[0], dp[1], dp[4], dp[2], 1.0 + dp[3], dp[5], projective ? dp[6] : 0.0,
                       projective ? dp[7] : 0.0, 1.0);
  return cv::Matx33d(1.0 + dp[0], -dp[1], dp[2], dp[1], 1.0 + dp[0], dp[3], 0.0, 0.0, 1.0);
}

// How far an update D moves the template's corners (an upper bound), px.
double corner_motion_px(const cv::Matx33d& d, double half) {
  return std::hypot(d(0, 2), d(1, 2)) +
         (std::abs(d(0, 0) - 1.0) + std::abs(d(0, 1)) + std::abs(d(1, 0)) + std::abs(d(1, 1) - 1.0)) * half +
         (std::abs(d(2, 0)) + std::abs(d(2, 1))) * half * half;
}

// The Jacobian at the reference point: A of x = c + A u / (1 + g . u).
cv::Matx22d jacobian_at_centre(const cv::Matx33d& hm) {
  const double cx = hm(0, 2), cy = hm(1, 2);
  return cv::Matx22d(hm(0, 0) - cx * hm(2, 0), hm(0, 1) - cx * hm(2, 1),  //
                     hm(1, 0) - cy * hm(2, 0), hm(1, 1) - cy * hm(2, 1));
}
}  // namespace

bool TemplateAligner::smooth_reachable_region(const cv::Mat& image, cv::Point2d centre, double corner_reach_px,
                                              Region& out) const {
  // The current image is smoothed like the reference (the same blur on both sides keeps the
  // fit unbiased, and bilinear interpolation of a band-limited image does not pixel-lock),
  // over the region the template can reach: its corners, grown for the allowed scale and
  // turn and shift.
  const double reach = 1.1 * corner_reach_px * std::exp(options_.max_log_scale_change) + options_.max_shift_px + 4;
  const cv::Rect image_rect(0, 0, image.cols, image.rows);
  const cv::Rect region = cv::Rect(static_cast<int>(std::floor(centre.x - reach)),
                                   static_cast<int>(std::floor(centre.y - reach)),
                                   static_cast<int>(2 * reach) + 2, static_cast<int>(2 * reach) + 2) & image_rect;
  if (region.width < 8 || region.height < 8) return false;
  // A view into a buffer that only grows: no allocation per frame in the steady state.
  if (region_buffer_.rows < region.height || region_buffer_.cols < region.width)
    region_buffer_.create(std::max(region_buffer_.rows, region.height), std::max(region_buffer_.cols, region.width), CV_32F);
  region_ = region_buffer_(cv::Rect(0, 0, region.width, region.height));
  image(region).convertTo(region_, CV_32F);
  if (options_.smoothing_sigma_px > 0)
    cv::GaussianBlur(region_, region_, cv::Size(0, 0), options_.smoothing_sigma_px, options_.smoothing_sigma_px,
                     cv::BORDER_REPLICATE);
  // Positions inside the region; the blur near a region edge that is not the image's edge is
  // only approximate, so stay 3 px inside it (the image's own edges are real borders anyway).
  out.rect = region;
  out.lo_x = region.x + (region.x > 0 ? 3.0 : 0.0);
  out.lo_y = region.y + (region.y > 0 ? 3.0 : 0.0);
  out.hi_x = region.br().x - 1.001 - (region.br().x < image.cols ? 3.0 : 0.0);
  out.hi_y = region.br().y - 1.001 - (region.br().y < image.rows ? 3.0 : 0.0);
  return true;
}

bool TemplateAligner::sample_warped(const cv::Matx33d& hm, const cv::Rect& region, SampleMoments& out) const {
  double sw = 0.0, swv = 0.0, swvv = 0.0, swvr = 0.0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Point& p = points_[i];
    const double w = hm(2, 0) * p.ux + hm(2, 1) * p.uy + 1.0;
    const double x = (hm(0, 0) * p.ux + hm(0, 1) * p.uy + hm(0, 2)) / w;
    const double y = (hm(1, 0) * p.ux + hm(1, 1) * p.uy + hm(1, 2)) / w;
    const float v = bilinear(region_, x - region.x, y - region.y);
    samples_[i] = v;
    sw += p.weight;
    swv += p.weight * v;
    swvv += p.weight * static_cast<double>(v) * v;
    swvr += p.weight * static_cast<double>(v) * p.value;
  }
  out.mean = swv / sw;
  const double var = std::max(0.0, swvv / sw - out.mean * out.mean);
  if (!(var > 1e-9)) return false;
  out.sd = std::sqrt(var);
  out.zncc = (swvr / sw - out.mean * reference_mean_) / (out.sd * reference_std_);
  return true;
}

cv::Vec<double, 8> TemplateAligner::gauss_newton_step(double mean, double gain) const {
  cv::Vec<double, 8> b = cv::Vec<double, 8>::all(0.0);
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Point& p = points_[i];
    const double e = p.weight * ((samples_[i] - mean) * gain + reference_mean_ - p.value);
    for (int k = 0; k < parameters_; ++k) b[k] += p.sd[k] * e;
  }
  return hessian_inverse_ * b;
}

bool TemplateAligner::robust_gauss_newton_step(double mean, double gain, cv::Vec<double, 8>& dp) const {
  // Iteratively reweighted (Tukey's biweight): pixels that do not follow the warp (a
  // background at another depth) lose their weight; the Gauss-Newton matrix is then
  // rebuilt each iteration. Redescending, so it needs a start near the answer (it has one).
  residuals_.resize(points_.size());
  for (std::size_t i = 0; i < points_.size(); ++i)
    residuals_[i] = static_cast<float>((samples_[i] - mean) * gain + reference_mean_ - points_[i].value);
  abs_residuals_.assign(residuals_.begin(), residuals_.end());
  for (auto& a : abs_residuals_) a = std::abs(a);
  std::nth_element(abs_residuals_.begin(), abs_residuals_.begin() + abs_residuals_.size() / 2, abs_residuals_.end());
  const double sigma = std::max(1e-3, 1.4826 * abs_residuals_[abs_residuals_.size() / 2]);
  const double k_tukey = options_.tukey_c * sigma;
  cv::Vec<double, 8> b = cv::Vec<double, 8>::all(0.0);
  cv::Matx<double, 8, 8> h = cv::Matx<double, 8, 8>::eye();
  for (int i = 0; i < parameters_; ++i) h(i, i) = 0.0;
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const Point& p = points_[i];
    const double e = residuals_[i];
    const double q = e / k_tukey;
    const double w = std::abs(q) < 1.0 ? p.weight * (1.0 - q * q) * (1.0 - q * q) : 0.0;
    for (int r2 = 0; r2 < parameters_; ++r2) {
      b[r2] += w * p.sd[r2] * e;
      for (int c2 = 0; c2 <= r2; ++c2) h(r2, c2) += w * p.sd[r2] * p.sd[c2];
    }
  }
  for (int r2 = 0; r2 < parameters_; ++r2)
    for (int c2 = 0; c2 < r2; ++c2) h(c2, r2) = h(r2, c2);
  bool ok = false;
  const cv::Matx<double, 8, 8> hi = h.inv(cv::DECOMP_CHOLESKY, &ok);
  if (!ok) return false;
  dp = hi * b;
  return true;
}

bool TemplateAligner::plausible(const Similarity& t, const Similarity& start, double zncc) const {
  const double moved = std::hypot(t.centre.x - start.centre.x, t.centre.y - start.centre.y);
  double turned = std::abs(t.rotation_deg - start.rotation_deg);
  turned = std::min(turned, 360.0 - turned);
  // Written as the negation of "diverged" so that a NaN anywhere makes it implausible.
  return !(!(t.scale > 0) || moved > options_.max_shift_px ||
           std::abs(std::log(t.scale / start.scale)) > options_.max_log_scale_change ||
           turned > options_.max_rotation_change_deg || !(zncc >= options_.min_zncc));
}

AlignmentResult TemplateAligner::align(const cv::Mat& image, cv::Point2d centre, const cv::Matx22d& linear,
                                         const cv::Vec2d& perspective) const {
  AlignmentResult r;
  const Similarity start = describe(centre, linear);
  r.transform = start;
  r.linear = linear;
  r.perspective = perspective;
  if (points_.empty() || !(start.scale > 0)) return r;
  CV_Assert(image.type() == CV_8UC1);
  const bool projective = options_.affine && options_.perspective;
  cv::Matx33d hm = homography_of(centre, linear, projective ? perspective : cv::Vec2d(0.0, 0.0));
  const double half = (options_.template_size - 1) / 2.0 + 1.0;
  cv::Point2d c4[4];
  if (!warped_corners(hm, half, c4)) {
    r.status = AlignmentStatus::diverged;
    return r;
  }
  double corner_reach = 0.0;
  for (const auto& q : c4) corner_reach = std::max(corner_reach, std::hypot(q.x - centre.x, q.y - centre.y));
  Region region;
  if (!smooth_reachable_region(image, start.centre, corner_reach, region)) {
    r.status = AlignmentStatus::left_image;
    return r;
  }
  bool converged = false;
  int it = 0;
  double zncc = 0.0;
  for (; it < options_.max_iterations; ++it) {
    // The warped template must stay inside the region (its corners bound every point: the
    // image of a square under a homography with positive w is a convex quadrilateral).
    bool inside = warped_corners(hm, half, c4);
    for (int k = 0; k < 4 && inside; ++k)
      inside = c4[k].x >= region.lo_x && c4[k].x <= region.hi_x && c4[k].y >= region.lo_y && c4[k].y <= region.hi_y;
    if (!inside) {
      r.status = AlignmentStatus::left_image;
      r.transform = start;
      r.iterations = it;
      return r;
    }
    SampleMoments m;
    if (!sample_warped(hm, region.rect, m)) break;
    zncc = m.zncc;
    // Intensities normalised to the reference's mean and spread (gain and offset removed).
    const double gain = reference_std_ / m.sd;
    cv::Vec<double, 8> dp;
    if (!options_.robust)
      dp = gauss_newton_step(m.mean, gain);
    else if (!robust_gauss_newton_step(m.mean, gain, dp))
      break;
    // Inverse composition: H <- H D^-1, normalised to H22 = 1.
    const cv::Matx33d d = update_homography(dp, options_.affine, projective);
    bool invertible = false;
    const cv::Matx33d di = d.inv(cv::DECOMP_LU, &invertible);
    if (!invertible) break;
    hm = hm * di;
    if (!(std::abs(hm(2, 2)) > 1e-9)) break;
    hm *= 1.0 / hm(2, 2);
    if (corner_motion_px(d, half) < options_.converged_shift_px) {
      converged = true;
      ++it;
      break;
    }
  }
  r.iterations = it;
  r.zncc = zncc;
  const cv::Matx22d a_end = jacobian_at_centre(hm);
  const Similarity t = describe(cv::Point2d(hm(0, 2), hm(1, 2)), a_end);
  if (!plausible(t, start, zncc)) {
    r.status = AlignmentStatus::diverged;
    return r;
  }
  r.transform = t;
  r.linear = a_end;
  r.perspective = cv::Vec2d(hm(2, 0), hm(2, 1));
  r.status = converged ? AlignmentStatus::converged : AlignmentStatus::not_converged;
  return r;
}

}  // namespace palpation::tracking
