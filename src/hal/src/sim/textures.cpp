#include "sim/textures.h"

#include "sim/counter_rng.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <mutex>
#include <utility>

namespace palpation::hal::sim {

cv::Mat smooth_noise(const cv::Size& size, double feature_px, std::uint64_t key) {
  // Random values on a lattice with spacing ~feature/2, interpolated bicubically: a band-limited field.
  const double spacing = std::max(1.0, 0.5 * feature_px);
  const int gw = static_cast<int>(std::ceil(size.width / spacing)) + 4;
  const int gh = static_cast<int>(std::ceil(size.height / spacing)) + 4;
  cv::Mat grid(gh, gw, CV_32F);
  cv::RNG rng(key | 1u);
  rng.fill(grid, cv::RNG::NORMAL, 0.0, 1.0);
  cv::Mat up;
  cv::resize(grid, up, cv::Size(static_cast<int>(gw * spacing), static_cast<int>(gh * spacing)), 0, 0, cv::INTER_CUBIC);
  cv::Mat field = up(cv::Rect(static_cast<int>(spacing), static_cast<int>(spacing), size.width, size.height)).clone();
  // A light blur removes the lattice's residual corners at the finest scales (keeps the band
  // limit honest); coarse fields are smooth enough from the bicubic interpolation.
  const double sigma = std::clamp(0.18 * feature_px, 0.6, 1.5);
  cv::GaussianBlur(field, field, cv::Size(0, 0), sigma);
  cv::Scalar mean, sd;
  cv::meanStdDev(field, mean, sd);
  field = (field - mean[0]) / std::max(1e-9, sd[0]);
  return field;
}

namespace {

cv::Mat octaves(const cv::Size& size, double texels_per_mm, std::uint64_t key, const double (*bands)[2], int n) {
  cv::Mat sum = cv::Mat::zeros(size, CV_32F);
  for (int i = 0; i < n; ++i) {
    sum += bands[i][1] * smooth_noise(size, bands[i][0] * texels_per_mm, hash_key(key, 100 + static_cast<std::uint64_t>(i)));
  }
  return sum;
}

cv::Mat to_bgr(const cv::Mat& b, const cv::Mat& g, const cv::Mat& r) {
  cv::Mat chans[3];
  b.convertTo(chans[0], CV_8U);
  g.convertTo(chans[1], CV_8U);
  r.convertTo(chans[2], CV_8U);
  cv::Mat out;
  cv::merge(chans, 3, out);
  return out;
}

}  // namespace

cv::Mat phantom_texture(const cv::Size& size, double texels_per_mm, double u0_mm, double v0_mm,
                        const std::function<double(double, double)>& tint, std::uint64_t key) {
  // feature size (mm), weight: large mottling down to fine grain for sub-pixel matching.
  static const double bands[][2] = {{10.0, 0.45}, {4.0, 0.35}, {1.6, 0.32}, {0.7, 0.30}, {0.35, 0.22}};
  const cv::Mat lum = octaves(size, texels_per_mm, key, bands, 5);
  const cv::Mat hue = smooth_noise(size, 6.0 * texels_per_mm, hash_key(key, 7));
  const cv::Mat speck = smooth_noise(size, 0.45 * texels_per_mm, hash_key(key, 8));

  // The inclusion tint varies slowly: evaluate it on a coarse grid and interpolate.
  const int step = 8;
  cv::Mat coarse((size.height + step - 1) / step + 1, (size.width + step - 1) / step + 1, CV_32F);
  for (int j = 0; j < coarse.rows; ++j) {
    for (int i = 0; i < coarse.cols; ++i) {
      coarse.at<float>(j, i) = static_cast<float>(tint(u0_mm + i * step / texels_per_mm, v0_mm + j * step / texels_per_mm));
    }
  }
  cv::Mat tint_full;
  cv::resize(coarse, tint_full, cv::Size(coarse.cols * step, coarse.rows * step), 0, 0, cv::INTER_LINEAR);
  tint_full = tint_full(cv::Rect(0, 0, size.width, size.height));

  // Whole-image arithmetic (OpenCV's vectorised kernels: cheap in Debug and sanitizer builds too).
  cv::Mat k = 1.0 + 0.11 * lum;
  cv::Mat dark = speck > 2.1f, bright = speck < -2.3f;  // pigment specks / micro-bubbles
  cv::Mat k_dark = k * 0.78, k_bright = k * 1.12;
  k_dark.copyTo(k, dark);
  k_bright.copyTo(k, bright);
  const cv::Mat tone = 1.0 - 0.035 * tint_full;  // inclusion: a barely browner silicone
  cv::Mat kt;
  cv::multiply(k, tone, kt);
  cv::Mat b, g, r, tb;
  cv::multiply(kt, 122.0 - 5.0 * hue, b);
  cv::multiply(b, 1.0 - 0.03 * tint_full, tb);
  cv::multiply(kt, 142.0 - 2.0 * hue, g);
  cv::multiply(kt, 190.0 + 6.0 * hue, r);
  b = tb;
  return to_bgr(b, g, r);
}

cv::Mat lung_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key) {
  static const double bands[][2] = {{12.0, 0.40}, {5.0, 0.40}, {2.0, 0.35}, {0.8, 0.28}, {0.4, 0.18}};
  const cv::Mat lum = octaves(size, texels_per_mm, key, bands, 5);
  // Lobular pattern: polygonal-looking darker borders from |noise| ridges.
  const cv::Mat lob = smooth_noise(size, 3.5 * texels_per_mm, hash_key(key, 11));
  const cv::Mat dots = smooth_noise(size, 0.6 * texels_per_mm, hash_key(key, 12));
  const cv::Mat purple = smooth_noise(size, 8.0 * texels_per_mm, hash_key(key, 13));

  cv::Mat b(size, CV_32F), g(size, CV_32F), r(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    const float* l = lum.ptr<float>(y);
    const float* lo = lob.ptr<float>(y);
    const float* d = dots.ptr<float>(y);
    const float* p = purple.ptr<float>(y);
    float* pb = b.ptr<float>(y);
    float* pg = g.ptr<float>(y);
    float* pr = r.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      double k = 1.0 + 0.10 * l[x];
      const double ridge = std::exp(-lo[x] * lo[x] / 0.02);  // thin lines where the lobular field crosses 0
      k *= 1.0 - 0.22 * ridge;
      double bb = 136.0 + 8.0 * p[x], gg = 138.0 - 5.0 * p[x], rr = 208.0 - 3.0 * p[x];  // pink, bluish-purple where p > 0
      if (d[x] > 2.2f) {  // anthracotic pigment: grey-black dots
        const double w = std::min(1.0, (d[x] - 2.2) * 2.0);
        bb = bb * (1 - w) + 60 * w;
        gg = gg * (1 - w) + 55 * w;
        rr = rr * (1 - w) + 60 * w;
      }
      pb[x] = static_cast<float>(std::clamp(k * bb, 0.0, 255.0));
      pg[x] = static_cast<float>(std::clamp(k * gg, 0.0, 255.0));
      pr[x] = static_cast<float>(std::clamp(k * rr, 0.0, 255.0));
    }
  }
  cv::Mat out = to_bgr(b, g, r);
  // Fine vessels: smooth random curves, dark red, anti-aliased.
  KeyedSequence rnd(hash_key(key, 14));
  const double mm = texels_per_mm;
  const int vessels = std::max(6, static_cast<int>(size.area() / (mm * mm * 250.0)));
  for (int v = 0; v < vessels; ++v) {
    cv::Point2d p(rnd.uniform(0, size.width), rnd.uniform(0, size.height));
    double heading = rnd.uniform(0, 6.283185307179586);
    const int segs = 40;
    std::vector<cv::Point> pts;
    for (int s = 0; s < segs; ++s) {
      pts.emplace_back(cvRound(p.x * 16), cvRound(p.y * 16));
      heading += rnd.normal() * 0.25;
      p += cv::Point2d(std::cos(heading), std::sin(heading)) * (0.6 * mm);
    }
    const int thick = std::max(1, static_cast<int>(std::round(rnd.uniform(0.08, 0.2) * mm)));
    cv::polylines(out, pts, false, cv::Scalar(70, 60, 140), thick, cv::LINE_AA, 4);
  }
  return out;
}

cv::Mat plate_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key) {
  static const double bands[][2] = {{3.0, 0.5}, {1.0, 0.5}, {0.4, 0.4}};
  const cv::Mat lum = octaves(size, texels_per_mm, key, bands, 3);
  cv::Mat grey;
  lum.convertTo(grey, CV_32F, 38.0, 150.0);
  cv::Mat out = to_bgr(grey * 0.95, grey, grey * 1.02);
  cv::rectangle(out, cv::Rect(0, 0, size.width, size.height), cv::Scalar(40, 40, 40),
                std::max(2, static_cast<int>(0.5 * texels_per_mm)));
  return out;
}

cv::Mat bench_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key) {
  static const double bands[][2] = {{20.0, 0.6}, {4.0, 0.4}, {1.0, 0.3}};
  const cv::Mat lum = octaves(size, texels_per_mm, key, bands, 3);
  cv::Mat grey;
  lum.convertTo(grey, CV_32F, 12.0, 70.0);
  return to_bgr(grey * 1.05, grey, grey * 0.92);
}

std::shared_ptr<const cv::Mat> cached_texture(std::uint64_t key, const std::function<cv::Mat()>& build) {
  static std::mutex mutex;
  static std::deque<std::pair<std::uint64_t, std::shared_ptr<const cv::Mat>>> cache;  // most recent first
  constexpr std::size_t kKeep = 4;
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& e : cache) {
      if (e.first == key) return e.second;
    }
  }
  auto made = std::make_shared<const cv::Mat>(build());
  std::lock_guard<std::mutex> lock(mutex);
  for (const auto& e : cache) {
    if (e.first == key) return e.second;  // built concurrently by another rig: keep one copy
  }
  cache.emplace_front(key, made);
  if (cache.size() > kKeep) cache.pop_back();
  return made;
}

}  // namespace palpation::hal::sim
