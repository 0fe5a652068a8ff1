#include "tracking/foreground_mask.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

#include <algorithm>
#include <vector>

namespace palpation::tracking {

cv::Mat stereo_consistency_mask(const cv::Mat& left_patch, const cv::Mat& right_patch,
                                const ForegroundMaskOptions& options) {
  CV_Assert(left_patch.size() == right_patch.size() && left_patch.type() == CV_32F && right_patch.type() == CV_32F);
  cv::Mat diff;
  cv::absdiff(left_patch, right_patch, diff);
  cv::blur(diff, diff, cv::Size(options.diff_box_px, options.diff_box_px), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  const int c = std::min(options.core_px, std::min(diff.cols, diff.rows));
  const cv::Rect core((diff.cols - c) / 2, (diff.rows - c) / 2, c, c);
  const cv::Mat core_diff = diff(core);
  std::vector<float> v(core_diff.begin<float>(), core_diff.end<float>());
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  const double threshold = std::max(options.min_threshold, options.core_factor * v[v.size() / 2]);
  cv::Mat binary = diff < threshold;  // CV_8U 0/255
  cv::morphologyEx(binary, binary, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  // Inner half (the template proper) must be mostly foreground to be trusted.
  const int n = left_patch.cols / 2;
  const cv::Rect inner((left_patch.cols - n) / 2, (left_patch.rows - n) / 2, n, n);
  cv::Mat mask;
  if (cv::countNonZero(binary(inner)) < options.min_fraction * inner.area()) {
    mask = cv::Mat::ones(left_patch.size(), CV_32F);
    return mask;
  }
  binary.convertTo(mask, CV_32F, 1.0 / 255.0);
  cv::GaussianBlur(mask, mask, cv::Size(0, 0), options.soft_sigma_px, options.soft_sigma_px, cv::BORDER_REPLICATE);
  return mask;
}

namespace {
// The nearest (largest-disparity) mode among the disparities at the click: the tool occludes
// the tissue, so it is the front surface there. A mode needs min_fraction of the values within
// +/- tolerance; it is the median of those values. A jaw's serrations lock SGBM one period
// off (towards the tissue's disparity) on most rows; the closing line and the outline keep the
// true one, which this keeps instead of the overall median.
double foreground_mode(std::vector<float>& v, double tolerance, double min_fraction) {
  std::sort(v.begin(), v.end());
  const size_t need = std::max<size_t>(1, static_cast<size_t>(std::ceil(min_fraction * v.size())));
  for (size_t i = v.size(); i-- > 0;) {
    const auto lo = std::lower_bound(v.begin(), v.end(), static_cast<float>(v[i] - tolerance));
    const auto hi = std::upper_bound(v.begin(), v.end(), static_cast<float>(v[i] + tolerance));
    const size_t count = static_cast<size_t>(hi - lo);
    if (count >= need) return *(lo + static_cast<long>(count / 2));
  }
  return v[v.size() / 2];
}
}  // namespace

InitialDisparity initial_disparity(const cv::Mat& left_grey, const cv::Mat& right_grey, cv::Point2d click, int patch_px,
                                   double min_disparity_px, double max_disparity_px,
                                   const InitialDisparityOptions& options) {
  InitialDisparity r;
  const int min_d = std::max(0, static_cast<int>(std::floor(min_disparity_px)));
  const int half = patch_px / 2 + options.block_px;
  const cv::Rect image(0, 0, left_grey.cols, left_grey.rows);
  const int cx = cvRound(click.x), cy = cvRound(click.y);
  // SGBM leaves columns x < min_d + num_d invalid: the range stops at the image's left edge.
  const int wanted = ((static_cast<int>(std::ceil(max_disparity_px)) - min_d + 1 + 15) / 16) * 16;
  // The range that leaves the whole patch valid; near the left border, where that is under 16,
  // the range the core at the click can have (a point further left than its disparity is not
  // in the right view), with the ROI clipped there.
  const int patch_range = ((cx - half - min_d) / 16) * 16;
  const int core_range = ((cx - options.core_px / 2 - options.block_px - min_d) / 16) * 16;
  const int num_d = std::min(wanted, patch_range >= 16 ? patch_range : core_range);
  if (num_d < 16) return r;
  // The ROI reaches num_d + min_d columns further left so that the patch has the full range.
  const cv::Rect roi = cv::Rect(cx - half - min_d - num_d, cy - half, 2 * half + min_d + num_d + 1, 2 * half + 1) & image;
  if (roi.width < 2 * options.block_px + 1 || roi.height < 2 * options.block_px + 1) return r;
  const int b = options.block_px;
  cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(min_d, num_d, b, 8 * b * b, 32 * b * b, 1, 0, 5, 0, 0,
                                                         cv::StereoSGBM::MODE_SGBM);
  cv::Mat disp16;
  sgbm->compute(left_grey(roi), right_grey(roi), disp16);
  cv::Mat disp;
  disp16.convertTo(disp, CV_32F, 1.0 / 16.0);
  const float invalid = static_cast<float>(min_d) - 0.5f;
  const cv::Point c(cx - roi.x, cy - roi.y);
  std::vector<float> v;
  const int k = options.core_px / 2;
  for (int y = std::max(0, c.y - k); y <= std::min(disp.rows - 1, c.y + k); ++y)
    for (int x = std::max(0, c.x - k); x <= std::min(disp.cols - 1, c.x + k); ++x)
      if (disp.at<float>(y, x) > invalid) v.push_back(disp.at<float>(y, x));
  if (v.size() < 5) return r;
  r.found = true;
  r.disparity_px = foreground_mode(v, options.mode_tolerance_px, options.min_mode_fraction);
  // Foreground: pixels whose disparity is the tool's (invalid pixels are not).
  cv::Mat binary(patch_px, patch_px, CV_8U, cv::Scalar(0));
  const double p0x = click.x - (patch_px - 1) / 2.0 - roi.x, p0y = click.y - (patch_px - 1) / 2.0 - roi.y;
  for (int y = 0; y < patch_px; ++y)
    for (int x = 0; x < patch_px; ++x) {
      const int sx = cvRound(p0x + x), sy = cvRound(p0y + y);
      if (sx < 0 || sy < 0 || sx >= disp.cols || sy >= disp.rows) continue;
      const float d = disp.at<float>(sy, sx);
      if (d > invalid && std::abs(d - r.disparity_px) <= options.foreground_tolerance_px) binary.at<uchar>(y, x) = 255;
    }
  cv::morphologyEx(binary, binary, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  const int n = patch_px / 2;
  const cv::Rect inner((patch_px - n) / 2, (patch_px - n) / 2, n, n);
  if (cv::countNonZero(binary(inner)) < options.min_fraction * inner.area()) {
    r.mask = cv::Mat::ones(patch_px, patch_px, CV_32F);
    return r;
  }
  binary.convertTo(r.mask, CV_32F, 1.0 / 255.0);
  cv::GaussianBlur(r.mask, r.mask, cv::Size(0, 0), options.soft_sigma_px, options.soft_sigma_px, cv::BORDER_REPLICATE);
  return r;
}

ToolColourMask tool_colour_mask(const cv::Mat& bgr_patch, const ToolColourMaskOptions& options) {
  CV_Assert(bgr_patch.type() == CV_8UC3 && !bgr_patch.empty());
  ToolColourMask r;
  r.mask = cv::Mat::ones(bgr_patch.size(), CV_32F);
  cv::Mat binary(bgr_patch.size(), CV_8U);
  for (int y = 0; y < bgr_patch.rows; ++y) {
    const cv::Vec3b* p = bgr_patch.ptr<cv::Vec3b>(y);
    uchar* b = binary.ptr<uchar>(y);
    for (int x = 0; x < bgr_patch.cols; ++x) {
      const int hi = std::max({p[x][0], p[x][1], p[x][2]}), lo = std::min({p[x][0], p[x][1], p[x][2]});
      b[x] = (hi - lo <= options.max_chroma || hi < options.min_value) ? 255 : 0;
    }
  }
  // Image noise and speckle: an opening removes isolated grey tissue pixels, a closing fills
  // the jaw's dark serration grooves.
  const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  cv::morphologyEx(binary, binary, cv::MORPH_OPEN, k3);
  cv::morphologyEx(binary, binary, cv::MORPH_CLOSE, k3);
  const cv::Point c(bgr_patch.cols / 2, bgr_patch.rows / 2);
  const int k = std::max(1, options.core_px);
  const cv::Rect core = cv::Rect(c.x - k / 2, c.y - k / 2, k, k) & cv::Rect(0, 0, binary.cols, binary.rows);
  if (cv::countNonZero(binary(core)) < options.min_core_fraction * core.area()) return r;
  // Keep the component under the click (another instrument or a grey highlight elsewhere is not ours).
  cv::Mat labels;
  cv::connectedComponents(binary, labels, 8, CV_32S);
  int label = 0;
  for (int y = core.y; y < core.br().y && label == 0; ++y)
    for (int x = core.x; x < core.br().x && label == 0; ++x) label = labels.at<int>(y, x);
  binary = labels == label;
  const int n = bgr_patch.cols / 2;
  const cv::Rect inner((bgr_patch.cols - n) / 2, (bgr_patch.rows - n) / 2, n, n);
  r.fraction = cv::countNonZero(binary(inner)) / static_cast<double>(inner.area());
  if (r.fraction < options.min_fraction || r.fraction > options.max_fraction) return r;
  if (options.grow_px > 0)
    cv::dilate(binary, binary,
               cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * options.grow_px + 1, 2 * options.grow_px + 1)));
  binary.convertTo(r.mask, CV_32F, 1.0 / 255.0);
  if (options.soft_sigma_px > 0)
    cv::GaussianBlur(r.mask, r.mask, cv::Size(0, 0), options.soft_sigma_px, options.soft_sigma_px, cv::BORDER_REPLICATE);
  r.trusted = true;
  return r;
}

}  // namespace palpation::tracking

