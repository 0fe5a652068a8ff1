#pragma once
// Test support: renders a chessboard seen by a known distorted stereo pair, so calibration
// can be checked against the truth. Each output pixel is the mean of s x s analytic samples
// of the board (lens blur, then box-filtered like a sensor pixel), traced back through the true distortion
// (undistortPoints) and the board homography.

#include <tracking/calibration.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace palpation::tracking::testing {

struct SyntheticRig {
  cv::Size size{640, 480};
  cv::Mat K1 = (cv::Mat_<double>(3, 3) << 530, 0, 322, 0, 520, 238, 0, 0, 1);  // non-square pixels
  cv::Mat D1 = (cv::Mat_<double>(1, 5) << -0.28, 0.09, 0.0008, -0.0005, 0.0);  // strong barrel
  cv::Mat K2 = (cv::Mat_<double>(3, 3) << 536, 0, 315, 0, 527, 245, 0, 0, 1);
  cv::Mat D2 = (cv::Mat_<double>(1, 5) << -0.26, 0.07, -0.0006, 0.0004, 0.0);
  cv::Mat R;                                                   // right relative to left
  cv::Mat T = (cv::Mat_<double>(3, 1) << -5.0, 0.10, 0.05);    // mm: an endoscope-like baseline
  SyntheticRig() { cv::Rodrigues(cv::Vec3d(0.01, -0.02, 0.005), R); }
};

// Normalised undistorted ray (x, y) for each of the s x s samples of every pixel, row-major.
// undistortPoints (iterative) runs on a grid every kStep samples; the smooth ray field is
// interpolated bilinearly in between (error far below 1e-3 px), which keeps tests fast.
inline cv::Mat sample_rays(const cv::Mat& K, const cv::Mat& D, cv::Size size, int s) {
  constexpr int kStep = 4;
  const int fw = size.width * s, fh = size.height * s;
  const int gw = fw / kStep + 2, gh = fh / kStep + 2;
  std::vector<cv::Point2f> pts;
  pts.reserve(static_cast<std::size_t>(gw * gh));
  auto to_pixel = [s](int i) { return (i + 0.5f) / s - 0.5f; };  // sample centre in pixel coordinates
  for (int gy = 0; gy < gh; ++gy)
    for (int gx = 0; gx < gw; ++gx) pts.emplace_back(to_pixel(gx * kStep), to_pixel(gy * kStep));
  std::vector<cv::Point2f> grid;
  cv::undistortPoints(pts, grid, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 1e-10));
  // Plain float arithmetic: this runs for millions of samples, also in Debug/ASan builds.
  cv::Mat rays(fh, fw, CV_32FC2);
  const float* g = reinterpret_cast<const float*>(grid.data());
  for (int y = 0; y < fh; ++y) {
    const int gy = y / kStep;
    const float ty = static_cast<float>(y - gy * kStep) / kStep;
    float* out = rays.ptr<float>(y);
    const float* r0 = g + 2 * gy * gw;
    const float* r1 = r0 + 2 * gw;
    for (int x = 0; x < fw; ++x) {
      const int gx = x / kStep;
      const float tx = static_cast<float>(x - gx * kStep) / kStep;
      const float* a = r0 + 2 * gx;
      const float* c = r1 + 2 * gx;
      for (int k = 0; k < 2; ++k) {
        const float top = a[k] * (1 - tx) + a[k + 2] * tx, bottom = c[k] * (1 - tx) + c[k + 2] * tx;
        out[2 * x + k] = top * (1 - ty) + bottom * ty;
      }
    }
  }
  return rays;
}

// Board pose: X_cam = Rb X_board + tb. Grey: black 30, white 220, background 90.
inline cv::Mat render_board(const cv::Mat& rays, cv::Size size, int s, const cv::Mat& Rb, const cv::Mat& tb,
                            const ChessboardSpec& board) {
  // Homography board plane -> normalised image: [r1 r2 t]; we need its inverse.
  cv::Mat H(3, 3, CV_64F);
  Rb.col(0).copyTo(H.col(0));
  Rb.col(1).copyTo(H.col(1));
  tb.reshape(1, 3).copyTo(H.col(2));
  const cv::Mat Hm = H.inv();
  const double* h = Hm.ptr<double>(0);  // row-major 3x3, read as plain doubles (fast in Debug too)
  const double sq = board.square_size;
  const double u_lo = -2 * sq, u_hi = (board.cols + 1) * sq, v_lo = -2 * sq, v_hi = (board.rows + 1) * sq;
  const double s_lo = -sq, su_hi = board.cols * sq, sv_hi = board.rows * sq;
  auto on_board = [&](const float* r) {
    const double nx = r[0], ny = r[1];
    const double w = h[6] * nx + h[7] * ny + h[8];
    const double u = (h[0] * nx + h[1] * ny + h[2]) / w, v = (h[3] * nx + h[4] * ny + h[5]) / w;
    return w > 0 && u > u_lo && u < u_hi && v > v_lo && v < v_hi;
  };
  // Coarse pass for the board's bounding box (grown by two steps: the mapping is smooth),
  // so the fine pass skips the background.
  constexpr int kCoarse = 8;
  cv::Mat fine(size.height * s, size.width * s, CV_32F, cv::Scalar(90));
  int x0 = fine.cols, x1 = -1, y0 = fine.rows, y1 = -1;
  for (int y = 0; y < fine.rows; y += kCoarse)
    for (int x = 0; x < fine.cols; x += kCoarse)
      if (on_board(rays.ptr<float>(y) + 2 * x)) x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  x0 = std::max(0, x0 - 2 * kCoarse), y0 = std::max(0, y0 - 2 * kCoarse);
  x1 = std::min(fine.cols - 1, x1 + 2 * kCoarse), y1 = std::min(fine.rows - 1, y1 + 2 * kCoarse);
  for (int y = y0; y <= y1; ++y) {
    const float* r = rays.ptr<float>(y);
    float* o = fine.ptr<float>(y);
    for (int x = x0; x <= x1; ++x) {
      const double nx = r[2 * x], ny = r[2 * x + 1];
      const double w = h[6] * nx + h[7] * ny + h[8];
      const double u = (h[0] * nx + h[1] * ny + h[2]) / w;
      const double v = (h[3] * nx + h[4] * ny + h[5]) / w;
      float gval = 90.f;
      if (w > 0 && u > u_lo && u < u_hi && v > v_lo && v < v_hi) {
        gval = 220.f;  // white margin around the squares
        if (u > s_lo && u < su_hi && v > s_lo && v < sv_hi) {
          const long i = static_cast<long>(std::floor(u / sq)), j = static_cast<long>(std::floor(v / sq));
          gval = ((i + j) % 2 == 0) ? 30.f : 220.f;
        }
      }
      o[x] = gval;
    }
  }
  // Lens blur of about 0.4 px before the pixel box filter: removes the staircase that a few
  // point samples per pixel leave on edges (which would bias the subpixel corners).
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 0.4 * s);
  cv::Mat box, out;
  cv::resize(fine, box, size, 0, 0, cv::INTER_AREA);
  box.convertTo(out, CV_8U);
  return out;
}

// A board pose that puts the board centre at (x, y, z) in the left camera, tilted by rvec.
inline void board_pose(const ChessboardSpec& board, cv::Vec3d rvec, cv::Point3d centre, cv::Mat& Rb, cv::Mat& tb) {
  cv::Rodrigues(rvec, Rb);
  const cv::Mat c_board = (cv::Mat_<double>(3, 1) << (board.cols - 1) * board.square_size / 2.0,
                           (board.rows - 1) * board.square_size / 2.0, 0.0);
  tb = (cv::Mat_<double>(3, 1) << centre.x, centre.y, centre.z) - Rb * c_board;
}

// Renders the same board pose in both cameras of `rig`; adds Gaussian noise of `noise` grey levels.
struct RigRenderer {
  SyntheticRig rig;
  int s = 3;
  cv::Mat rays_left, rays_right;
  explicit RigRenderer(SyntheticRig r = {}, int supersample = 3) : rig(std::move(r)), s(supersample) {
    rays_left = sample_rays(rig.K1, rig.D1, rig.size, s);
    rays_right = sample_rays(rig.K2, rig.D2, rig.size, s);
  }
  StereoImagePair render(const ChessboardSpec& board, cv::Vec3d rvec, cv::Point3d centre, double noise,
                         unsigned seed) const {
    cv::Mat Rb, tb;
    board_pose(board, rvec, centre, Rb, tb);
    StereoImagePair p;
    p.left = render_board(rays_left, rig.size, s, Rb, tb, board);
    p.right = render_board(rays_right, rig.size, s, rig.R * Rb, rig.R * tb + rig.T, board);
    if (noise > 0) {
      cv::RNG rng(seed);
      for (cv::Mat* m : {&p.left, &p.right}) {
        cv::Mat n(m->size(), CV_32F);
        rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
        cv::Mat f;
        m->convertTo(f, CV_32F);
        f += n;
        f.convertTo(*m, CV_8U);
      }
    }
    return p;
  }
};

// Twelve varied views of a board (thesis default 7x5, 4 mm squares) at 40-60 mm, spread
// over the image as a careful user would hold it.
inline std::vector<std::pair<cv::Vec3d, cv::Point3d>> standard_views() {
  return {
      {{0.35, 0.25, 0.05}, {-8, -6, 50}},   {{-0.30, 0.35, -0.10}, {8, -6, 52}}, {{0.25, -0.40, 0.15}, {-8, 6, 54}},
      {{-0.35, -0.25, 0.00}, {8, 6, 48}},   {{0.05, 0.45, 0.30}, {0, 0, 58}},    {{0.45, -0.05, -0.25}, {-12, 0, 60}},
      {{-0.45, 0.10, 0.20}, {12, 1, 58}},   {{0.15, 0.30, 1.40}, {1, -9, 62}},   {{-0.20, -0.35, -1.3}, {-1, 9, 56}},
      {{0.30, 0.30, 3.0}, {0, 1, 46}},      {{-0.1, 0.5, 0.6}, {-10, -8, 60}},   {{0.5, -0.2, -0.5}, {10, 8, 60}},
  };
}

}  // namespace palpation::tracking::testing
