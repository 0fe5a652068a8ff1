#include "tracking/log_polar.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

namespace palpation::tracking {

LogPolarRegistration::LogPolarRegistration(const LogPolarOptions& options) : options_(options) {
  const cv::Size size(options.template_size, options.template_size);
  cv::createHanningWindow(window_, size, CV_32F);
  high_pass_.create(size, CV_32F);
  const int n = options.template_size;
  for (int y = 0; y < n; ++y) {
    const double eta = static_cast<double>(y - n / 2) / n;  // cycles/px in [-0.5, 0.5)
    for (int x = 0; x < n; ++x) {
      const double xi = static_cast<double>(x - n / 2) / n;
      const double k = std::cos(CV_PI * xi) * std::cos(CV_PI * eta);
      high_pass_.at<float>(y, x) = options.high_pass ? static_cast<float>((1.0 - k) * (2.0 - k)) : 1.0f;
    }
  }
  work_.create(size, CV_32F);
  spectrum_.create(size, CV_32FC2);
  planes_[0].create(size, CV_32F);
  planes_[1].create(size, CV_32F);
  magnitude_.create(size, CV_32F);
  shifted_.create(size, CV_32F);
  polar_.create(options.angles, options.radii, CV_32F);
  polar_current_.create(options.angles, options.radii, CV_32F);
  warped_.create(size, CV_32F);
  correlator_ = PhaseCorrelator(cv::Size(options.radii, options.angles), options.correlation);
}

cv::Matx23d reference_warp_matrix(double scale, double rotation_deg, int in_size, int out_size) {
  const double c_in = (in_size - 1) / 2.0;
  const double c_out = (out_size - 1) / 2.0;
  const double a = scale * std::cos(rotation_deg * CV_PI / 180.0);
  const double b = scale * std::sin(rotation_deg * CV_PI / 180.0);
  // getRotationMatrix2D's convention (counter-clockwise on screen), centre c_in -> c_out.
  return cv::Matx23d(a, b, c_out - a * c_in - b * c_in,  //
                     -b, a, c_out + b * c_in - a * c_in);
}

void warp_reference(const cv::Mat& reference_patch, double scale, double rotation_deg, int out_size, cv::Mat& out) {
  const cv::Matx23d m = reference_warp_matrix(scale, rotation_deg, reference_patch.cols, out_size);
  cv::warpAffine(reference_patch, out, m, cv::Size(out_size, out_size), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
}

double LogPolarRegistration::log_base() const {
  const double max_radius = options_.max_radius_fraction * options_.template_size / 2.0;
  return options_.radii / std::log(max_radius);
}

void LogPolarRegistration::magnitude_spectrum(const cv::Mat& templ, cv::Mat& magnitude, const cv::Mat& weight) {
  CV_Assert(templ.rows == options_.template_size && templ.cols == options_.template_size && templ.channels() == 1);
  templ.convertTo(work_, CV_32F);
  const cv::Mat* w = &window_;
  if (!weight.empty()) {
    cv::multiply(window_, weight, weight_);
    w = &weight_;
  }
  const double wsum = cv::sum(*w)[0];
  work_ -= wsum > 0 ? work_.dot(*w) / wsum : 0.0;
  cv::multiply(work_, *w, work_);
  cv::dft(work_, spectrum_, cv::DFT_COMPLEX_OUTPUT);
  cv::split(spectrum_, planes_);
  cv::magnitude(planes_[0], planes_[1], magnitude_);
  // fftshift: zero frequency to (n/2, n/2); n is even, so swapping quadrants is exact.
  const int h = options_.template_size / 2;
  magnitude.create(magnitude_.size(), CV_32F);
  const cv::Rect q0(0, 0, h, h), q1(h, 0, h, h), q2(0, h, h, h), q3(h, h, h, h);
  magnitude_(q0).copyTo(magnitude(q3));
  magnitude_(q3).copyTo(magnitude(q0));
  magnitude_(q1).copyTo(magnitude(q2));
  magnitude_(q2).copyTo(magnitude(q1));
  cv::multiply(magnitude, high_pass_, magnitude);
}

void LogPolarRegistration::log_polar(const cv::Mat& magnitude, cv::Mat& log_polar_image) const {
  const double c = options_.template_size / 2.0;
  const double max_radius = options_.max_radius_fraction * c;
  cv::warpPolar(magnitude, log_polar_image, cv::Size(options_.radii, options_.angles), cv::Point2f(c, c), max_radius,
                cv::INTER_LINEAR | cv::WARP_POLAR_LOG);
}

void LogPolarRegistration::set_reference(const cv::Mat& reference_patch) {
  const int n = options_.template_size;
  CV_Assert(reference_patch.rows == reference_patch.cols && reference_patch.rows >= n &&
            reference_patch.channels() == 1 && (reference_patch.rows - n) % 2 == 0);
  reference_patch.convertTo(reference_patch_, CV_32F);
  mask_patch_.release();
}

void LogPolarRegistration::set_reference(const cv::Mat& reference_patch, const cv::Mat& mask_patch) {
  set_reference(reference_patch);
  CV_Assert(mask_patch.size() == reference_patch.size());
  mask_patch.convertTo(mask_patch_, CV_32F);
}

ScaleRotation LogPolarRegistration::estimate(const cv::Mat& current) {
  return estimate(current, ScaleRotation{}, options_.passes);
}

ScaleRotation LogPolarRegistration::estimate(const cv::Mat& current, const ScaleRotation& prior, int passes) {
  CV_Assert(!reference_patch_.empty());
  const bool masked = !mask_patch_.empty();
  if (masked) warp_reference(mask_patch_, prior.scale, prior.rotation_deg, options_.template_size, warped_mask_);
  magnitude_spectrum(current, shifted_, masked ? warped_mask_ : cv::Mat());
  log_polar(shifted_, polar_current_);
  correlator_.set_reference(polar_current_);
  ScaleRotation r = prior;
  for (int i = 0; i < std::max(1, passes); ++i) {
    warp_reference(reference_patch_, r.scale, r.rotation_deg, options_.template_size, warped_);
    if (masked) warp_reference(mask_patch_, r.scale, r.rotation_deg, options_.template_size, warped_mask_);
    magnitude_spectrum(warped_, shifted_, masked ? warped_mask_ : cv::Mat());
    log_polar(shifted_, polar_);
    // Shift of the warped reference's log-polar spectrum relative to the current one, i.e.
    // the inverse of the residual. A template enlarged by s has its spectrum shrunk by 1/s
    // (a shift of -Klog ln s columns); warpPolar's angle grows clockwise on screen (y down),
    // so a counter-clockwise rotation moves the spectrum to smaller angles.
    const PhaseShift p = correlator_.correlate_with_reference(polar_);
    r.scale *= std::exp(p.shift.x / log_base());
    r.rotation_deg += p.shift.y * 360.0 / options_.angles;
    r.response = p.response;
  }
  return r;
}

}  // namespace palpation::tracking
