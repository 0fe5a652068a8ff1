#pragma once
// TemplateAligner: final refinement of a tracked template (beyond the thesis): inverse-compositional
// Gauss-Newton alignment (Baker & Matthews 2004) of the masked reference patch to the current
// image, under a similarity warp x = t + s R(theta) u (4 parameters), an affine one (6) or a
// homography (8; options), with the intensities normalised to the reference's mean and spread
// under the mask at every iteration (gain and offset do not bias the warp). NCC, the quadratic
// peak fit and Fourier-Mellin each leave a few tenths of a pixel or a degree of bias on a
// textured jaw over moving tissue (pixel locking of the peak fit, the fixed window of the
// log-polar spectrum, a similarity model for a plane seen in perspective); one joint
// least-squares fit on the tool's own pixels, started near the answer, removes it. The
// reference's gradients and the Gauss-Newton matrix are computed once (the
// inverse-compositional trick): an iteration is one bilinear sample per point (the robust
// option rebuilds the matrix with Tukey weights each iteration).

#include <opencv2/core.hpp>

#include <vector>

namespace palpation::tracking {

struct TemplateAlignmentOptions {
  int template_size = 64;          // side of the central square of the reference that is aligned, px
  int stride_px = 2;               // use every stride-th pixel in x and y (2: a quarter of the cost, same accuracy on the rig)
  double min_mask = 0.5;           // reference pixels with a lower mask weight are left out
  double smoothing_sigma_px = 0.8; // Gaussian blur of the reference before its gradients (image noise)
  int max_iterations = 12;
  double converged_shift_px = 0.002;  // stop when the update moves the template corners less than this
  double max_shift_px = 3.0;       // a refinement moving the point further than this from the start: diverged
  double max_log_scale_change = 0.1;  // |ln s - ln s0| beyond this: diverged
  double max_rotation_change_deg = 6.0;  // |theta - theta0| beyond this: diverged
  double min_zncc = 0.6;           // ZNCC of the aligned intensities under the mask below this: diverged
  // Fit a full affine warp (6 parameters) instead of a similarity (4): a jaw tilting out of
  // the image plane foreshortens along one direction, which a similarity cannot follow; the
  // reported scale is then sqrt(det A) and the rotation that of the mask's long axis (the
  // instrument's axis) when the mask is elongated, else that of A's polar decomposition.
  bool affine = false;
  // With affine: a full homography (8 parameters). The jaw is a plane seen in perspective; an
  // affine fit matches the Jacobian at the masked region's centroid, not at the tracked point,
  // and the jaw extends to one side of it (the shaft), which biases scale and position.
  bool perspective = false;
  // Tukey-weighted iterations (robust to pixels that follow another motion, e.g. a background
  // at another depth inside an unmasked template); costs a Gauss-Newton matrix per iteration.
  bool robust = false;
  double tukey_c = 4.685;  // Tukey's cut-off in robust standard deviations (MAD) of the residuals
  double min_axis_elongation = 1.5;  // ratio of the mask's principal standard deviations for an axis
};

// A similarity transform of image coordinates: the reference point maps to `centre`, a
// reference offset u to centre + scale * R(rotation) u. rotation_deg is counter-clockwise on
// screen (OpenCV's getRotationMatrix2D sense, as ScaleRotation's).
struct Similarity {
  cv::Point2d centre;
  double scale = 1.0;
  double rotation_deg = 0.0;
};

enum class AlignmentStatus {
  converged,
  not_converged,  // iterations ran out (the result is the last iterate; usually still good)
  diverged,       // moved or turned implausibly far, or the aligned patches do not correlate
  left_image,     // the warped template reaches outside the image
  no_reference,   // too few masked reference pixels with gradient
};
const char* to_string(AlignmentStatus s);

// Linear part of a similarity (reference offset -> image offset) and back: scale sqrt(det),
// rotation that of the polar decomposition (counter-clockwise on screen).
cv::Matx22d linear_of(double scale, double rotation_deg);
void similarity_of(const cv::Matx22d& linear, double& scale, double& rotation_deg);

struct AlignmentResult {
  AlignmentStatus status = AlignmentStatus::no_reference;
  Similarity transform;  // the start when diverged/left_image/no_reference
  cv::Matx22d linear = cv::Matx22d::eye();  // the warp's Jacobian at the reference point (offset -> image offset)
  cv::Vec2d perspective{0.0, 0.0};          // x = centre + linear u / (1 + perspective . u)
  int iterations = 0;
  double zncc = 0.0;     // of the final sample under the mask
  bool usable() const { return status == AlignmentStatus::converged || status == AlignmentStatus::not_converged; }
};

class TemplateAligner {
 public:
  TemplateAligner() = default;
  explicit TemplateAligner(const TemplateAlignmentOptions& options) : options_(options) {}
  const TemplateAlignmentOptions& options() const { return options_; }
  // reference_patch: CV_32F or CV_8U square, centred on the tracked point (centre at
  // ((size - 1) / 2, (size - 1) / 2)); mask: CV_32F weights in [0, 1] of the same size, or
  // empty for all ones. Precomputes the steepest-descent images and the Gauss-Newton matrix.
  void set_reference(const cv::Mat& reference_patch, const cv::Mat& mask = cv::Mat());
  bool has_reference() const { return !points_.empty(); }
  std::size_t point_count() const { return points_.size(); }
  // Aligns the reference to `image` (CV_8UC1) starting from `start`. Not thread-safe (work buffers).
  AlignmentResult align(const cv::Mat& image, const Similarity& start) const;
  // The same from a full linear part (e.g. the previous frame's affine shape) at `centre`.
  AlignmentResult align(const cv::Mat& image, cv::Point2d centre, const cv::Matx22d& linear,
                        const cv::Vec2d& perspective = cv::Vec2d(0.0, 0.0)) const;

 private:
  struct Point {
    float ux, uy;    // offset from the reference point, px
    float value;     // smoothed reference intensity
    float weight;    // mask weight
    float sd[8];     // steepest-descent image grad R . dW/dp (similarity: 4 used, affine: 6, homography: 8)
  };
  double axis_rotation_deg(const cv::Matx22d& linear) const;
  // The similarity reported for a warp with this centre and Jacobian.
  Similarity describe(cv::Point2d centre, const cv::Matx22d& linear) const;
  // The smoothed part of the image the template can reach, and the box its corners must stay in.
  struct Region {
    cv::Rect rect;
    double lo_x = 0, lo_y = 0, hi_x = 0, hi_y = 0;
  };
  bool smooth_reachable_region(const cv::Mat& image, cv::Point2d centre, double corner_reach_px, Region& out) const;
  // Weighted mean and spread of the warped samples and their ZNCC with the reference.
  struct SampleMoments {
    double mean = 0, sd = 0, zncc = 0;
  };
  bool sample_warped(const cv::Matx33d& homography, const cv::Rect& region, SampleMoments& out) const;
  // One Gauss-Newton update of the warp parameters (least squares; robust: Tukey-weighted).
  cv::Vec<double, 8> gauss_newton_step(double mean, double gain) const;
  bool robust_gauss_newton_step(double mean, double gain, cv::Vec<double, 8>& dp) const;
  // False when the aligned warp moved, scaled or turned implausibly far, or does not correlate.
  bool plausible(const Similarity& aligned, const Similarity& start, double zncc) const;
  TemplateAlignmentOptions options_;
  std::vector<Point> points_;
  double reference_mean_ = 0.0, reference_std_ = 0.0;
  int parameters_ = 4;
  bool has_axis_ = false;
  double axis_x_ = 1.0, axis_y_ = 0.0;  // unit long axis of the mask in the reference (image coordinates)
  cv::Matx<double, 8, 8> hessian_inverse_;
  mutable std::vector<float> samples_;
  mutable std::vector<float> residuals_, abs_residuals_;
  mutable cv::Mat region_buffer_, region_;  // smoothed part of the current image the template can reach
};

}  // namespace palpation::tracking
