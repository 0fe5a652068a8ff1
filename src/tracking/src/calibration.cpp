#include "tracking/calibration.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <locale>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <sstream>

namespace palpation::tracking {
namespace {

cv::Mat to_grey(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image;
  }
  if (grey.depth() != CV_8U) {
    cv::Mat g8;
    double lo = 0, hi = 0;
    cv::minMaxLoc(grey, &lo, &hi);
    grey.convertTo(g8, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0, hi > lo ? -lo * 255.0 / (hi - lo) : 0.0);
    grey = g8;
  }
  return grey;
}

// A board with an even number of squares both ways looks the same after a half turn.
bool half_turn_symmetric(const ChessboardSpec& b) { return (b.cols + 1) % 2 == 0 && (b.rows + 1) % 2 == 0; }

// If the right image numbers the corners from the other end, reverse it (see detect_pair).
void align_corner_order(const std::vector<cv::Point2f>& left, std::vector<cv::Point2f>& right) {
  if (left.size() < 2 || right.size() != left.size()) return;
  const cv::Point2f dl = left.back() - left.front();
  const cv::Point2f dr = right.back() - right.front();
  if (dl.dot(dr) < 0) std::reverse(right.begin(), right.end());
}

double rms_of(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

// Picture of where the boards fell: each board's outline filled (darker = more views), corners as dots.
cv::Mat coverage_picture(cv::Size size, const std::vector<std::vector<cv::Point2f>>& views, const ChessboardSpec& b,
                         double* fraction) {
  cv::Mat count(size, CV_32F, cv::Scalar(0));
  const int c = b.cols, r = b.rows;
  for (const auto& v : views) {
    if (static_cast<int>(v.size()) != c * r) continue;
    cv::Mat one(size, CV_32F, cv::Scalar(0));
    std::vector<cv::Point> quad = {v[0], v[c - 1], v[c * r - 1], v[c * (r - 1)]};
    cv::fillConvexPoly(one, quad, cv::Scalar(1));
    count += one;
  }
  double max_count = 1;
  cv::minMaxLoc(count, nullptr, &max_count);
  cv::Mat grey;
  count.convertTo(grey, CV_8U, max_count > 0 ? 200.0 / max_count : 0.0);
  cv::Mat picture;
  cv::cvtColor(255 - grey, picture, cv::COLOR_GRAY2BGR);
  constexpr int kCellsX = 8, kCellsY = 6;
  std::vector<bool> hit(kCellsX * kCellsY, false);
  for (const auto& v : views) {
    for (const auto& p : v) {
      cv::circle(picture, p, 2, cv::Scalar(0, 0, 255), cv::FILLED);
      const int cx = std::clamp(static_cast<int>(p.x * kCellsX / size.width), 0, kCellsX - 1);
      const int cy = std::clamp(static_cast<int>(p.y * kCellsY / size.height), 0, kCellsY - 1);
      hit[cy * kCellsX + cx] = true;
    }
  }
  for (int i = 1; i < kCellsX; ++i)
    cv::line(picture, {i * size.width / kCellsX, 0}, {i * size.width / kCellsX, size.height - 1}, {160, 160, 160});
  for (int i = 1; i < kCellsY; ++i)
    cv::line(picture, {0, i * size.height / kCellsY}, {size.width - 1, i * size.height / kCellsY}, {160, 160, 160});
  if (fraction) *fraction = static_cast<double>(std::count(hit.begin(), hit.end(), true)) / hit.size();
  return picture;
}

std::string rejection_summary(const std::vector<PairReport>& pairs) {
  std::map<std::string, int> counts;
  for (const auto& p : pairs)
    if (p.verdict != PairVerdict::used) ++counts[to_string(p.verdict)];
  std::ostringstream s;
  s.imbue(std::locale::classic());
  bool first = true;
  for (const auto& [why, n] : counts) {
    s << (first ? "" : ", ") << n << " " << why;
    first = false;
  }
  return s.str();
}

// A pair is used only when both sides hold a sharp board.
PairVerdict classify_pair(const PairDetection& d) {
  const bool nl = d.left.status == DetectionStatus::not_found, nr = d.right.status == DetectionStatus::not_found;
  if (nl && nr) return PairVerdict::board_missing_both;
  if (nl) return PairVerdict::board_missing_left;
  if (nr) return PairVerdict::board_missing_right;
  if (d.left.status == DetectionStatus::blurred) return PairVerdict::blurred_left;
  if (d.right.status == DetectionStatus::blurred) return PairVerdict::blurred_right;
  return PairVerdict::used;
}

// Headline figures of the report, copied from the calibration.
void summarise(const StereoCalibration& c, CalibrationReport& rep) {
  rep.rms_left_px = c.rms_left_px;
  rep.rms_right_px = c.rms_right_px;
  rep.rms_stereo_px = c.rms_stereo_px;
  rep.baseline = c.baseline();
  rep.fx_left_px = c.K1.at<double>(0, 0);
  rep.fy_left_px = c.K1.at<double>(1, 1);
  rep.fx_right_px = c.K2.at<double>(0, 0);
  rep.fy_right_px = c.K2.at<double>(1, 1);
  rep.rectified_focal_px = c.rectified_focal_px();
}

int mono_flags(const CalibrationOptions& o) {
  int flags = 0;
  if (o.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
  if (o.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (o.fix_k3) flags |= cv::CALIB_FIX_K3;
  return flags;
}

}  // namespace

std::vector<cv::Point3f> ChessboardSpec::object_points() const {
  std::vector<cv::Point3f> pts;
  pts.reserve(static_cast<std::size_t>(corner_count()));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      pts.emplace_back(static_cast<float>(c * square_size), static_cast<float>(r * square_size), 0.f);
  return pts;
}

Result<ChessboardSpec> parse_board_size(const std::string& text) {
  const auto x = text.find_first_of("xX");
  auto digits = [](const std::string& s) { return !s.empty() && s.size() < 4 && std::all_of(s.begin(), s.end(), [](unsigned char ch) { return std::isdigit(ch) != 0; });
  };
  if (x == std::string::npos || !digits(text.substr(0, x)) || !digits(text.substr(x + 1)))
    return Result<ChessboardSpec>::failure("board size '" + text + "' is not COLSxROWS (inner corners, e.g. 7x5)");
  ChessboardSpec b;
  b.cols = std::stoi(text.substr(0, x));
  b.rows = std::stoi(text.substr(x + 1));
  if (auto st = validate_board(b); !st) return Result<ChessboardSpec>::failure(st.error());
  return b;
}

Status validate_board(const ChessboardSpec& b) {
  if (b.cols < 3 || b.rows < 3)
    return Status::failure("board " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                           " has too few inner corners (need at least 3x3)");
  if (b.cols == b.rows)
    return Status::failure("board " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                           " is square: its orientation is ambiguous, use a board with COLS != ROWS");
  if (!(b.square_size > 0) || !std::isfinite(b.square_size))
    return Status::failure("square size must be a positive length");
  return Status::success();
}

const char* to_string(DetectionStatus s) {
  switch (s) {
    case DetectionStatus::found: return "found";
    case DetectionStatus::not_found: return "not found";
    case DetectionStatus::blurred: return "blurred";
  }
  return "?";
}

const char* to_string(PairVerdict v) {
  switch (v) {
    case PairVerdict::used: return "used";
    case PairVerdict::board_missing_left: return "no board in left image";
    case PairVerdict::board_missing_right: return "no board in right image";
    case PairVerdict::board_missing_both: return "no board in either image";
    case PairVerdict::blurred_left: return "left board blurred";
    case PairVerdict::blurred_right: return "right board blurred";
  }
  return "?";
}

BoardDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& board, const DetectionOptions& options) {
  BoardDetection d;
  if (image.empty() || !validate_board(board)) return d;
  const cv::Mat grey = to_grey(image);
  int flags = 0;
  if (options.adaptive_threshold) flags |= cv::CALIB_CB_ADAPTIVE_THRESH;
  if (options.normalize_image) flags |= cv::CALIB_CB_NORMALIZE_IMAGE;
  if (options.fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
  std::vector<cv::Point2f> corners;
  bool found = false;
  try {
    found = cv::findChessboardCorners(grey, board.pattern_size(), corners, flags);
  } catch (const cv::Exception&) {
    found = false;
  }
  if (!found || static_cast<int>(corners.size()) != board.corner_count()) return d;
  const int half = std::max(1, options.subpixel_window_px / 2);
  cv::cornerSubPix(grey, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3));
  d.corners = std::move(corners);
  try {
    const cv::Scalar sharp = cv::estimateChessboardSharpness(grey, board.pattern_size(), d.corners);
    d.edge_width_px = sharp[0];
  } catch (const cv::Exception&) {
    d.edge_width_px = kNaN;
  }
  // An unmeasurable sharpness is not evidence of blur; a measured wide edge is.
  d.status = (std::isfinite(d.edge_width_px) && d.edge_width_px > options.max_edge_width_px) ? DetectionStatus::blurred
                                                                                            : DetectionStatus::found;
  return d;
}

PairDetection detect_pair(const StereoImagePair& pair, const ChessboardSpec& board, const DetectionOptions& options) {
  PairDetection d;
  d.name = pair.name;
  d.image_size = pair.left.size();
  d.left = detect_chessboard(pair.left, board, options);
  d.right = detect_chessboard(pair.right, board, options);
  if (half_turn_symmetric(board)) align_corner_order(d.left.corners, d.right.corners);
  return d;
}

double StereoCalibration::baseline() const { return T.empty() ? kNaN : cv::norm(T); }
double StereoCalibration::rectified_focal_px() const { return P1.empty() ? kNaN : P1.at<double>(0, 0); }

EpipolarError rectified_epipolar_error(const StereoCalibration& calib, const std::vector<std::vector<cv::Point2f>>& left,
                                       const std::vector<std::vector<cv::Point2f>>& right) {
  EpipolarError e;
  if (calib.K1.empty() || calib.R1.empty() || calib.P1.empty() || calib.P2.empty()) return e;
  std::vector<double> dy;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12);
  for (std::size_t v = 0; v < left.size() && v < right.size(); ++v) {
    if (left[v].empty() || left[v].size() != right[v].size()) continue;
    std::vector<cv::Point2f> rl, rr;
    cv::undistortPoints(left[v], rl, calib.K1, calib.D1, calib.R1, calib.P1, crit);
    cv::undistortPoints(right[v], rr, calib.K2, calib.D2, calib.R2, calib.P2, crit);
    for (std::size_t i = 0; i < rl.size(); ++i) dy.push_back(std::abs(static_cast<double>(rl[i].y - rr[i].y)));
  }
  if (dy.empty()) return e;
  e.points = static_cast<int>(dy.size());
  double sum = 0;
  for (double x : dy) sum += x;
  e.mean_px = sum / static_cast<double>(dy.size());
  e.rms_px = rms_of(dy);
  e.max_px = *std::max_element(dy.begin(), dy.end());
  return e;
}

Status compute_rectification(StereoCalibration& c, double alpha) {
  if (c.K1.empty() || c.K2.empty() || c.R.empty() || c.T.empty() || c.image_size.area() <= 0)
    return Status::failure("cannot rectify: K1, K2, R, T and the image size are needed");
  try {
    if (c.D1.empty()) c.D1 = cv::Mat::zeros(1, 5, CV_64F);
    if (c.D2.empty()) c.D2 = cv::Mat::zeros(1, 5, CV_64F);
    cv::stereoRectify(c.K1, c.D1, c.K2, c.D2, c.image_size, c.R, c.T, c.R1, c.R2, c.P1, c.P2, c.Q,
                      cv::CALIB_ZERO_DISPARITY, alpha, c.image_size, &c.roi1, &c.roi2);
    if (c.E.empty() || c.F.empty()) {
      const cv::Mat t = c.T.reshape(1, 3);
      const cv::Mat tx = (cv::Mat_<double>(3, 3) << 0, -t.at<double>(2), t.at<double>(1), t.at<double>(2), 0,
                          -t.at<double>(0), -t.at<double>(1), t.at<double>(0), 0);
      c.E = tx * c.R;
      c.F = c.K2.inv().t() * c.E * c.K1.inv();
      c.F /= c.F.at<double>(2, 2) != 0 ? c.F.at<double>(2, 2) : 1.0;
    }
  } catch (const cv::Exception& ex) {
    return Status::failure(std::string("stereoRectify failed: ") + ex.err);
  }
  return Status::success();
}

Result<CalibrationOutcome> calibrate_stereo(const std::vector<StereoImagePair>& pairs, const CalibrationOptions& options,
                                            const CalibrationProgress& progress) {
  using R = Result<CalibrationOutcome>;
  if (auto st = validate_board(options.board); !st) return R::failure(st.error());
  if (pairs.empty()) return R::failure("no image pairs to calibrate from");
  const cv::Size size = pairs.front().left.size();
  for (const auto& p : pairs) {
    if (p.left.empty() || p.right.empty()) return R::failure(p.name + ": empty image");
    if (p.left.size() != p.right.size())
      return R::failure(p.name + ": left image is " + std::to_string(p.left.cols) + "x" + std::to_string(p.left.rows) +
                        " but right is " + std::to_string(p.right.cols) + "x" + std::to_string(p.right.rows));
    if (p.left.size() != size)
      return R::failure(p.name + ": image size " + std::to_string(p.left.cols) + "x" + std::to_string(p.left.rows) +
                        " differs from the first pair's " + std::to_string(size.width) + "x" +
                        std::to_string(size.height));
  }
  const int total = static_cast<int>(pairs.size()) + 4;
  std::vector<PairDetection> detections;
  detections.reserve(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    if (progress) progress(static_cast<int>(i), total, "detecting the board in " + pairs[i].name);
    detections.push_back(detect_pair(pairs[i], options.board, options.detection));
  }
  auto stepped = [&](int step, int, const std::string& what) {
    if (progress) progress(static_cast<int>(pairs.size()) + step, total, what);
  };
  return calibrate_stereo_from_detections(detections, options, progress ? CalibrationProgress(stepped) : CalibrationProgress());
}

Result<CalibrationOutcome> calibrate_stereo_from_detections(const std::vector<PairDetection>& detections,
                                                            const CalibrationOptions& options,
                                                            const CalibrationProgress& progress) {
  using R = Result<CalibrationOutcome>;
  const ChessboardSpec& board = options.board;
  if (auto st = validate_board(board); !st) return R::failure(st.error());
  if (detections.empty()) return R::failure("no image pairs to calibrate from");
  const cv::Size size = detections.front().image_size;
  if (size.area() <= 0) return R::failure(detections.front().name + ": empty image");

  CalibrationOutcome out;
  CalibrationReport& rep = out.report;
  rep.image_size = size;
  rep.pairs_found = static_cast<int>(detections.size());
  std::vector<std::vector<cv::Point2f>> pts_l, pts_r;
  std::vector<std::size_t> used_index;  // into rep.pairs
  for (const auto& d : detections) {
    if (d.image_size != size)
      return R::failure(d.name + ": image size " + std::to_string(d.image_size.width) + "x" +
                        std::to_string(d.image_size.height) + " differs from the first pair's");
    PairReport pr;
    pr.name = d.name;
    pr.edge_width_left_px = d.left.edge_width_px;
    pr.edge_width_right_px = d.right.edge_width_px;
    pr.verdict = classify_pair(d);
    if (pr.verdict == PairVerdict::used) {
      pts_l.push_back(d.left.corners);
      pts_r.push_back(d.right.corners);
      used_index.push_back(rep.pairs.size());
    }
    rep.pairs.push_back(pr);
  }
  rep.pairs_used = static_cast<int>(pts_l.size());
  if (rep.pairs_used == 0)
    return R::failure("no usable board in any of the " + std::to_string(rep.pairs_found) + " pairs (" +
                      rejection_summary(rep.pairs) + "; board " + std::to_string(board.cols) + "x" +
                      std::to_string(board.rows) + " inner corners)");
  if (rep.pairs_used < options.min_pairs)
    return R::failure("only " + std::to_string(rep.pairs_used) + " usable pairs of " + std::to_string(rep.pairs_found) +
                      ", need at least " + std::to_string(options.min_pairs) + " (" + rejection_summary(rep.pairs) + ")");

  const std::vector<std::vector<cv::Point3f>> obj(pts_l.size(), board.object_points());
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, options.max_iterations, options.epsilon);
  StereoCalibration& c = out.calibration;
  c.image_size = size;
  c.board = board;
  c.unit = board.unit;
  const int total = 4;
  try {
    // eq. 2.1-2.2 for each camera on its own.
    auto mono = [&](const std::vector<std::vector<cv::Point2f>>& pts, cv::Mat& K, cv::Mat& D, cv::Mat& per_view) {
      K = cv::Mat::eye(3, 3, CV_64F);  // aspect ratio 1 when CALIB_FIX_ASPECT_RATIO is set
      D = cv::Mat::zeros(1, 5, CV_64F);
      std::vector<cv::Mat> rv, tv;
      cv::Mat sd_i, sd_e;
      return cv::calibrateCamera(obj, pts, size, K, D, rv, tv, sd_i, sd_e, per_view, mono_flags(options), crit);
    };
    cv::Mat pv_l, pv_r, pv_s;
    if (progress) progress(0, total, "calibrating the left camera");
    c.rms_left_px = mono(pts_l, c.K1, c.D1, pv_l);
    if (progress) progress(1, total, "calibrating the right camera");
    c.rms_right_px = mono(pts_r, c.K2, c.D2, pv_r);
    // eq. 2.3-2.4: the pose of the right camera relative to the left.
    if (progress) progress(2, total, "stereo calibration");
    const int sflags = options.refine_intrinsics_in_stereo ? (cv::CALIB_USE_INTRINSIC_GUESS | mono_flags(options))
                                                           : cv::CALIB_FIX_INTRINSIC;
    c.rms_stereo_px = cv::stereoCalibrate(obj, pts_l, pts_r, c.K1, c.D1, c.K2, c.D2, size, c.R, c.T, c.E, c.F, pv_s,
                                          sflags, crit);
    c.T = c.T.reshape(1, 3);
    if (progress) progress(3, total, "rectification");
    if (auto st = compute_rectification(c, options.rectify_alpha); !st) return R::failure(st.error());
    for (std::size_t k = 0; k < used_index.size(); ++k) {
      PairReport& pr = rep.pairs[used_index[k]];
      pr.rms_left_px = pv_l.at<double>(static_cast<int>(k));
      pr.rms_right_px = pv_r.at<double>(static_cast<int>(k));
      const double a = pv_s.at<double>(static_cast<int>(k), 0), b = pv_s.at<double>(static_cast<int>(k), 1);
      pr.rms_stereo_px = std::sqrt((a * a + b * b) / 2.0);
    }
  } catch (const cv::Exception& ex) {
    return R::failure(std::string("calibration failed: ") + ex.err);
  }
  if (!std::isfinite(c.rms_stereo_px) || !cv::checkRange(c.K1) || !cv::checkRange(c.K2) || !cv::checkRange(c.T))
    return R::failure("calibration diverged (non-finite result): check the board size and the views");

  rep.epipolar = rectified_epipolar_error(c, pts_l, pts_r);
  c.epipolar_rms_px = rep.epipolar.rms_px;
  summarise(c, rep);
  rep.coverage_left = coverage_picture(size, pts_l, board, &rep.coverage_left_fraction);
  rep.coverage_right = coverage_picture(size, pts_r, board, &rep.coverage_right_fraction);
  if (progress) progress(total, total, "done");
  return out;
}

}  // namespace palpation::tracking
