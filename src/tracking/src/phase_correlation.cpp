#include "tracking/phase_correlation.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

double gaussian_peak_offset(double left, double centre, double right) {
  double l = left, c = centre, r = right;
  if (left > 0.0 && centre > 0.0 && right > 0.0) {
    l = std::log(left);
    c = std::log(centre);
    r = std::log(right);
  }
  const double denom = l - 2.0 * c + r;
  if (!(denom < 0.0)) return 0.0;
  return std::clamp(0.5 * (l - r) / denom, -1.0, 1.0);
}

PhaseCorrelator::PhaseCorrelator(cv::Size size, const PhaseCorrelationOptions& options)
    : size_(size), options_(options) {
  CV_Assert(size.width >= 4 && size.height >= 4);
  if (options.hann_window)
    cv::createHanningWindow(window_, size, CV_32F);
  else
    window_ = cv::Mat::ones(size, CV_32F);
  // Gaussian low-pass: exp(-w^2 s^2 / 2) with w = 2 pi k / N turns the phase ramp into a
  // sampled Gaussian of width s in the correlation surface.
  weight_.create(size, CV_32F);
  const double s = options.peak_sigma_px;
  for (int y = 0; y < size.height; ++y) {
    const int ky = y <= size.height / 2 ? y : y - size.height;
    const double wy = 2.0 * CV_PI * ky / size.height;
    for (int x = 0; x < size.width; ++x) {
      const int kx = x <= size.width / 2 ? x : x - size.width;
      const double wx = 2.0 * CV_PI * kx / size.width;
      weight_.at<float>(y, x) = static_cast<float>(std::exp(-0.5 * s * s * (wx * wx + wy * wy)));
    }
  }
  work_.create(size, CV_32F);
  spec_a_.create(size, CV_32FC2);
  spec_b_.create(size, CV_32FC2);
  spec_ref_.create(size, CV_32FC2);
  cross_.create(size, CV_32FC2);
  surface_.create(size, CV_32F);
}

void PhaseCorrelator::forward(const cv::Mat& in, cv::Mat& spectrum, const cv::Mat& weight) {
  CV_Assert(in.size() == size_ && in.channels() == 1);
  in.convertTo(work_, CV_32F);
  const cv::Mat* w = &window_;
  if (!weight.empty()) {
    CV_Assert(weight.size() == size_ && weight.type() == CV_32F);
    cv::multiply(window_, weight, weight_work_);
    w = &weight_work_;
  }
  // Remove the (weighted) mean before tapering, so the window itself does not become the
  // dominant, shift-free structure.
  const double wsum = cv::sum(*w)[0];
  const double mean = wsum > 0 ? work_.dot(*w) / wsum : 0.0;
  work_ -= mean;
  cv::multiply(work_, *w, work_);
  cv::dft(work_, spectrum, cv::DFT_COMPLEX_OUTPUT);
}

PhaseShift PhaseCorrelator::correlate_spectra(const cv::Mat& spec_a, const cv::Mat& spec_b) {
  // eq. 2.7: B conj(A) / |B conj(A)|, then the low-pass weighting.
  cv::mulSpectrums(spec_b, spec_a, cross_, 0, true);
  for (int y = 0; y < size_.height; ++y) {
    auto* c = cross_.ptr<cv::Vec2f>(y);
    const float* w = weight_.ptr<float>(y);
    for (int x = 0; x < size_.width; ++x) {
      const float mag = std::sqrt(c[x][0] * c[x][0] + c[x][1] * c[x][1]);
      const float k = mag > 1e-20f ? w[x] / mag : 0.0f;
      c[x][0] *= k;
      c[x][1] *= k;
    }
  }
  // eq. 2.8: inverse transform; its maximum is the shift.
  cv::idft(cross_, surface_, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  const double weight_sum = cv::sum(weight_)[0] / (static_cast<double>(size_.area()));
  const int max_x = std::max(1, static_cast<int>(options_.max_shift_fraction_x * size_.width));
  const int max_y = std::max(1, static_cast<int>(options_.max_shift_fraction_y * size_.height));
  float best = -1e30f;
  int bx = 0, by = 0;
  for (int y = 0; y < size_.height; ++y) {
    const int sy = y <= size_.height / 2 ? y : y - size_.height;
    if (std::abs(sy) > max_y) continue;
    const float* row = surface_.ptr<float>(y);
    for (int x = 0; x < size_.width; ++x) {
      const int sx = x <= size_.width / 2 ? x : x - size_.width;
      if (std::abs(sx) > max_x) continue;
      if (row[x] > best) {
        best = row[x];
        bx = x;
        by = y;
      }
    }
  }
  const auto at = [&](int y, int x) {
    return static_cast<double>(surface_.at<float>((y + size_.height) % size_.height, (x + size_.width) % size_.width));
  };
  const double c = at(by, bx);
  const double dx = gaussian_peak_offset(at(by, bx - 1), c, at(by, bx + 1));
  const double dy = gaussian_peak_offset(at(by - 1, bx), c, at(by + 1, bx));
  PhaseShift r;
  const int sx = bx <= size_.width / 2 ? bx : bx - size_.width;
  const int sy = by <= size_.height / 2 ? by : by - size_.height;
  r.shift = cv::Point2d(sx + dx, sy + dy);
  // Normalised so that a perfect pure shift by an integer gives 1.
  r.response = weight_sum > 0 ? c / weight_sum : 0.0;
  return r;
}

PhaseShift PhaseCorrelator::correlate(const cv::Mat& a, const cv::Mat& b) {
  forward(a, spec_a_);
  forward(b, spec_b_);
  return correlate_spectra(spec_a_, spec_b_);
}

PhaseShift PhaseCorrelator::correlate(const cv::Mat& a, const cv::Mat& weight_a, const cv::Mat& b,
                                      const cv::Mat& weight_b) {
  forward(a, spec_a_, weight_a);
  forward(b, spec_b_, weight_b);
  return correlate_spectra(spec_a_, spec_b_);
}

void PhaseCorrelator::set_reference(const cv::Mat& a) { forward(a, spec_ref_); }

PhaseShift PhaseCorrelator::correlate_with_reference(const cv::Mat& b) {
  forward(b, spec_b_);
  return correlate_spectra(spec_ref_, spec_b_);
}

PhaseShift phase_correlate(const cv::Mat& a, const cv::Mat& b, const PhaseCorrelationOptions& options) {
  PhaseCorrelator pc(a.size(), options);
  return pc.correlate(a, b);
}

}  // namespace palpation::tracking
