#include "tracking/window_correlator.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

void WindowCorrelator::set_window(const cv::Mat& window, cv::Size template_size) {
  CV_Assert(window.type() == CV_32F);
  template_size_ = template_size;
  result_size_ = cv::Size(window.cols - template_size.width + 1, window.rows - template_size.height + 1);
  if (empty() || template_size.width <= 0 || template_size.height <= 0) {
    result_size_ = cv::Size();
    return;
  }
  // The linear (not circular) correlation needs window + template - 1 in each axis.
  dft_size_ = cv::Size(cv::getOptimalDFTSize(window.cols + template_size.width - 1),
                       cv::getOptimalDFTSize(window.rows + template_size.height - 1));
  padded_.create(dft_size_, CV_32F);
  padded_.setTo(0);
  window.copyTo(padded_(cv::Rect(0, 0, window.cols, window.rows)));
  cv::dft(padded_, window_spectrum_, 0, window.rows);
  // Per-position window sums from integral images (double: the energy is a small difference of
  // large sums).
  // (Members: fresh 1 MB buffers every frame cost more in page faults than the sums.)
  cv::Mat& sum = sum_;
  cv::Mat& sqsum = sqsum_;
  cv::integral(window, sum, sqsum, CV_64F, CV_64F);
  const double n = static_cast<double>(template_size.area());
  const int tw = template_size.width, th = template_size.height;
  window_energy_.create(result_size_, CV_64F);
  for (int y = 0; y < result_size_.height; ++y) {
    const double* s0 = sum.ptr<double>(y);
    const double* s1 = sum.ptr<double>(y + th);
    const double* q0 = sqsum.ptr<double>(y);
    const double* q1 = sqsum.ptr<double>(y + th);
    double* e = window_energy_.ptr<double>(y);
    for (int x = 0; x < result_size_.width; ++x) {
      const double s = s1[x + tw] - s1[x] - s0[x + tw] + s0[x];
      const double q = q1[x + tw] - q1[x] - q0[x + tw] + q0[x];
      e[x] = std::sqrt(std::max(q - s * s / n, 0.0));
    }
  }
}

void WindowCorrelator::surface(const cv::Mat& templ, cv::Mat& out) {
  CV_Assert(templ.type() == CV_32F && templ.size() == template_size_);
  out.create(result_size_, CV_32F);
  if (empty()) return;
  // T' and |T'|.
  const double mean = cv::mean(templ)[0];
  padded_.setTo(0);
  cv::Mat t0 = padded_(cv::Rect(0, 0, templ.cols, templ.rows));
  templ.convertTo(t0, CV_32F, 1.0, -mean);
  const double norm = cv::norm(t0, cv::NORM_L2);
  cv::dft(padded_, spectrum_, 0, templ.rows);
  // Correlation (not convolution): the window's spectrum times the template's conjugate.
  cv::mulSpectrums(window_spectrum_, spectrum_, product_, 0, true);
  cv::dft(product_, correlation_, cv::DFT_INVERSE | cv::DFT_SCALE | cv::DFT_REAL_OUTPUT, result_size_.height);
  for (int y = 0; y < result_size_.height; ++y) {
    const float* c = correlation_.ptr<float>(y);
    const double* e = window_energy_.ptr<double>(y);
    float* r = out.ptr<float>(y);
    for (int x = 0; x < result_size_.width; ++x) {
      const double num = c[x];
      const double t = e[x] * norm;
      // cv::matchTemplate's rule (templmatch.cpp, common_matchTemplate) where t is ~0.
      double v;
      if (std::abs(num) < t)
        v = num / t;
      else if (std::abs(num) < t * 1.125)
        v = num > 0 ? 1.0 : -1.0;
      else
        v = 0.0;
      r[x] = static_cast<float>(v);
    }
  }
}

WindowCorrelator::Peak WindowCorrelator::best(const cv::Mat& templ) {
  Peak p;
  if (empty()) return p;
  surface(templ, surface_scratch_);
  cv::minMaxLoc(surface_scratch_, nullptr, &p.score, nullptr, &p.at);
  p.found = true;
  return p;
}

}  // namespace palpation::tracking
