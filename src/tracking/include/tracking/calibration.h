#pragma once
// Stereo chessboard calibration of the endoscope (thesis 2.2.1.1.1): detect the board in
// every image pair (subpixel corners), reject pairs where either side fails or is blurred,
// calibrate each camera (cv::calibrateCamera, eq. 2.1-2.2), then the pair
// (cv::stereoCalibrate, eq. 2.3-2.4), then rectify (cv::stereoRectify) so that epipolar
// lines are image rows and Q maps disparity to depth (eq. 2.17).
//
// No Qt, no devices: plain functions over cv::Mat, usable from the CLI, the GUI and tests.

#include <core/result.h>

#include <opencv2/core.hpp>

#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace palpation::tracking {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A planar chessboard described by its INNER corners (where four squares meet).
struct ChessboardSpec {
  int cols = 7;              // inner corners along a row (thesis: a 7x5 board)
  int rows = 5;              // inner corners along a column
  double square_size = 1.0;  // edge length of one square in `unit`; T and the baseline come out in it
  std::string unit = "mm";   // length unit of square_size (free text, stored in the file)

  cv::Size pattern_size() const { return {cols, rows}; }
  int corner_count() const { return cols * rows; }
  // Board-frame corner positions (z = 0), row-major like findChessboardCorners orders them.
  std::vector<cv::Point3f> object_points() const;
};

// "7x5" (COLSxROWS inner corners) -> spec with that size; anything else is an error.
Result<ChessboardSpec> parse_board_size(const std::string& text);
// Board sanity: at least 3x3 inner corners, not square (a square board's orientation is
// ambiguous by 90 degrees), square_size > 0.
Status validate_board(const ChessboardSpec& board);

struct DetectionOptions {
  int subpixel_window_px = 11;      // cornerSubPix search window, full width (OpenCV's sample: 11x11)
  double max_edge_width_px = 4.0;   // reject the view when the board's mean 10-90 % edge rise
                                    // (cv::estimateChessboardSharpness) is wider: motion/focus blur
  bool adaptive_threshold = true;   // findChessboardCorners CALIB_CB_ADAPTIVE_THRESH (vignetting)
  bool normalize_image = true;      // CALIB_CB_NORMALIZE_IMAGE (low-contrast endoscope images)
  bool fast_check = true;           // CALIB_CB_FAST_CHECK: quick exit on views without a board
                                    // (live capture, and the full search can take seconds per image)
};

enum class DetectionStatus { found, not_found, blurred };
const char* to_string(DetectionStatus s);

struct BoardDetection {
  DetectionStatus status = DetectionStatus::not_found;
  std::vector<cv::Point2f> corners;  // corner_count() points after subpixel refinement (empty if not found)
  double edge_width_px = kNaN;       // sharpness: mean edge rise width, smaller is sharper (NaN if not found)
};

// Detects and refines the board in one image (grey or BGR).
BoardDetection detect_chessboard(const cv::Mat& image, const ChessboardSpec& board,
                                 const DetectionOptions& options = {});

struct StereoImagePair {
  std::string name;  // shown in reports (e.g. the left file name)
  cv::Mat left;
  cv::Mat right;
};

struct PairDetection {
  std::string name;
  cv::Size image_size;
  BoardDetection left;
  BoardDetection right;
};

// Detects the board on both sides. For boards whose pattern is symmetric under a 180 degree
// turn (both square counts even, e.g. the 7x5 board) findChessboardCorners may number the
// corners from opposite ends in the two images; the right list is then reversed so that
// corner i is the same physical corner on both sides.
PairDetection detect_pair(const StereoImagePair& pair, const ChessboardSpec& board,
                          const DetectionOptions& options = {});

struct CalibrationOptions {
  ChessboardSpec board;
  DetectionOptions detection;
  int min_pairs = 5;                 // fewer usable pairs is an error (poorly constrained distortion)
  bool fix_aspect_ratio = false;     // force fx = fy; off: endoscope pixels are often not square
  bool zero_tangential = false;      // p1 = p2 = 0
  bool fix_k3 = false;               // k3 = 0 (Bouguet's toolbox model)
  bool refine_intrinsics_in_stereo = false;  // false: stereoCalibrate with CALIB_FIX_INTRINSIC,
                                     // true: CALIB_USE_INTRINSIC_GUESS (see docs/calibration.md)
  double rectify_alpha = 0.0;        // stereoRectify alpha: 0 keeps only valid pixels, 1 keeps all
  int max_iterations = 100;          // Levenberg-Marquardt iterations (both calibrations)
  double epsilon = 1e-9;             // LM convergence threshold
};

// The stereo calibration of one focus setting. Conventions are OpenCV's: camera 1 = left,
// X_right = R X_left + T, T in the board's length unit (T_x < 0 for a right camera on the
// right). A file whose images are already rectified has R1 = R2 = I and zero distortion.
struct StereoCalibration {
  cv::Size image_size;               // size of the raw camera images it applies to
  cv::Mat K1, D1, K2, D2;            // 3x3 intrinsics and 1xN distortion (k1 k2 p1 p2 [k3 ...]), CV_64F
  cv::Mat R, T, E, F;                // 3x3, 3x1, 3x3, 3x3
  cv::Mat R1, R2, P1, P2, Q;         // rectification: 3x3, 3x3, 3x4, 3x4, 4x4
  cv::Rect roi1, roi2;               // valid rectified regions (empty if unknown)
  std::optional<int> focus;          // endoscope focus setting; nullopt = applies to any
  std::optional<ChessboardSpec> board;  // board it was made with (nullopt for imported files)
  std::string unit = "mm";           // length unit of T
  double rms_left_px = kNaN;         // reprojection RMS of each camera calibration
  double rms_right_px = kNaN;
  double rms_stereo_px = kNaN;       // stereoCalibrate RMS
  double epipolar_rms_px = kNaN;     // rectified |y_l - y_r| RMS of the calibration corners

  double baseline() const;           // |T| (NaN if T is missing)
  double rectified_focal_px() const; // P1(0,0) (NaN if missing)
};

struct EpipolarError {
  int points = 0;
  double mean_px = kNaN;  // mean |y_l - y_r| after rectification
  double rms_px = kNaN;
  double max_px = kNaN;
};

// Rectified row error of matched raw-image points (corner i in left[v] <-> corner i in right[v]).
EpipolarError rectified_epipolar_error(const StereoCalibration& calib,
                                       const std::vector<std::vector<cv::Point2f>>& left,
                                       const std::vector<std::vector<cv::Point2f>>& right);

// Why a pair was or was not used.
enum class PairVerdict { used, board_missing_left, board_missing_right, board_missing_both, blurred_left, blurred_right };
const char* to_string(PairVerdict v);

struct PairReport {
  std::string name;
  PairVerdict verdict = PairVerdict::board_missing_both;
  double edge_width_left_px = kNaN;
  double edge_width_right_px = kNaN;
  double rms_left_px = kNaN;    // per-view reprojection errors (NaN for unused pairs)
  double rms_right_px = kNaN;
  double rms_stereo_px = kNaN;  // per-view stereo error, sqrt((e_l^2 + e_r^2) / 2)
};

struct CalibrationReport {
  int pairs_found = 0;          // pairs offered
  int pairs_used = 0;           // board found and sharp on both sides
  double rms_left_px = kNaN;
  double rms_right_px = kNaN;
  double rms_stereo_px = kNaN;
  EpipolarError epipolar;       // of the used corners after rectification
  double baseline = kNaN;       // |T| in the board unit
  double fx_left_px = kNaN, fy_left_px = kNaN, fx_right_px = kNaN, fy_right_px = kNaN;
  double rectified_focal_px = kNaN;
  cv::Size image_size;
  std::vector<PairReport> pairs;
  cv::Mat coverage_left;        // CV_8UC3 picture of where the boards/corners fell in each image
  cv::Mat coverage_right;
  double coverage_left_fraction = kNaN;   // share of an 8x6 grid of image cells holding a corner
  double coverage_right_fraction = kNaN;
};

struct CalibrationOutcome {
  StereoCalibration calibration;
  CalibrationReport report;
};

// Called between steps (detection of pair i, mono calibrations, stereo, rectification).
using CalibrationProgress = std::function<void(int step, int total, const std::string& what)>;

// Full pipeline from images. Errors: no pair, images of different sizes, fewer than
// min_pairs usable pairs (the message lists why pairs were rejected), invalid board.
Result<CalibrationOutcome> calibrate_stereo(const std::vector<StereoImagePair>& pairs,
                                            const CalibrationOptions& options,
                                            const CalibrationProgress& progress = {});
// Same from detections already made (the GUI detects live while capturing).
Result<CalibrationOutcome> calibrate_stereo_from_detections(const std::vector<PairDetection>& detections,
                                                            const CalibrationOptions& options,
                                                            const CalibrationProgress& progress = {});

// Computes R1, R2, P1, P2, Q, roi1, roi2 (and E, F if missing) from K, D, R, T.
Status compute_rectification(StereoCalibration& calib, double alpha = 0.0);

}  // namespace palpation::tracking
