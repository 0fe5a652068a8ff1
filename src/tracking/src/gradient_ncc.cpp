#include "tracking/gradient_ncc.h"

#include <algorithm>

namespace palpation::tracking {

void GradientMagnitude::compute(const cv::Mat& grey, const cv::Rect& roi, cv::Mat& out) {
  CV_Assert(grey.channels() == 1 && roi.width > 0 && roi.height > 0);
  const int m = options_.margin();
  // Expanded ROI clipped to the image; the rest of the margin is replicated.
  const cv::Rect image_rect(0, 0, grey.cols, grey.rows);
  const cv::Rect want(roi.x - m, roi.y - m, roi.width + 2 * m, roi.height + 2 * m);
  const cv::Rect have = want & image_rect;
  if (have.area() == 0) {
    out.create(roi.size(), CV_32F);
    out.setTo(0);
    return;
  }
  const int top = have.y - want.y, left = have.x - want.x;
  const int bottom = want.br().y - have.br().y, right = want.br().x - have.br().x;
  if (top == 0 && left == 0 && bottom == 0 && right == 0) {
    grey(have).convertTo(padded_, CV_32F);
  } else {
    grey(have).convertTo(magnitude_, CV_32F);
    cv::copyMakeBorder(magnitude_, padded_, top, bottom, left, right, cv::BORDER_REPLICATE);
  }
  // eq. 2.11: |grad f|.
  cv::Sobel(padded_, gx_, CV_32F, 1, 0, options_.sobel_ksize, 1.0, 0.0, cv::BORDER_REPLICATE);
  cv::Sobel(padded_, gy_, CV_32F, 0, 1, options_.sobel_ksize, 1.0, 0.0, cv::BORDER_REPLICATE);
  cv::magnitude(gx_, gy_, magnitude_);
  // eq. 2.12: Ori = G * |grad f|; the margin absorbs the blur's border, so crop after.
  cv::GaussianBlur(magnitude_, padded_, cv::Size(options_.blur_ksize, options_.blur_ksize), options_.blur_sigma_px,
                   options_.blur_sigma_px, cv::BORDER_REPLICATE);
  padded_(cv::Rect(m, m, roi.width, roi.height)).copyTo(out);
}

NccMatch match_ncc(const cv::Mat& window, const cv::Mat& templ, cv::Mat& surface, const NccOptions& options) {
  return match_ncc(window, templ, cv::Mat(), surface, options);
}

NccMatch match_ncc(const cv::Mat& window, const cv::Mat& templ, const cv::Mat& mask, cv::Mat& surface,
                   const NccOptions& options) {
  NccMatch r;
  if (window.cols < templ.cols + 2 || window.rows < templ.rows + 2) return r;  // no 3x3 neighbourhood possible
  if (mask.empty()) {
    cv::matchTemplate(window, templ, surface, options.method);  // eq. 2.13
  } else {
    cv::matchTemplate(window, templ, surface, options.method, mask);  // eq. 2.13 over the mask
    cv::patchNaNs(surface, -1.0);  // flat window under the mask: no correlation
  }
  double max_value = 0;
  cv::minMaxLoc(surface, nullptr, &max_value, nullptr, &r.peak);
  r.score = max_value;
  const SubpixelPeak p = subpixel_peak(surface, r.peak, options.subpixel);  // eq. 2.14-2.16
  r.fit = p.status;
  if (p.status != PeakFitStatus::ok) return r;
  r.found = true;
  r.position = cv::Point2d(r.peak.x + p.dx, r.peak.y + p.dy);
  return r;
}

double mean_gradient(const cv::Mat& gradient_magnitude) { return cv::mean(gradient_magnitude)[0]; }

}  // namespace palpation::tracking
