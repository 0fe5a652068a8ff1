#pragma once
// Calibration files (OpenCV FileStorage YAML), see docs/calibration.md for the layout:
//  - a single calibration with top-level keys image_width, image_height, K1, D1, K2, D2, R, T
//    [, E, F, R1, R2, P1, P2, Q, roi1, roi2, focus, board, rms_*] (data/calib/sim_rig.yaml);
//  - a set: `calibrations:` a sequence of such maps, one per focus setting.
// Imports: OpenCV's stereo_calib sample (intrinsics.yml: M1 D1 M2 D2; extrinsics.yml: R T
// [R1 R2 P1 P2 Q]) and a ROS camera_info YAML pair (left, right).

#include <core/result.h>
#include <tracking/calibration.h>

#include <optional>
#include <string>
#include <vector>

namespace palpation::tracking {

// Shapes, finiteness, positive focal lengths, image size; rectification present.
Status validate_calibration(const StereoCalibration& calib);

// The calibration was made for `camera_size` images, or an error saying both sizes.
Status check_image_size(const StereoCalibration& calib, cv::Size camera_size);

// Loads one calibration. `focus` picks an entry of a set; without it a set must hold exactly
// one entry. A single top-level calibration without a focus key applies to any focus; with
// one, it must match. Missing rectification (R1..Q all absent) is computed with alpha 0.
Result<StereoCalibration> load_calibration(const std::string& path, std::optional<int> focus = std::nullopt);
// All entries of a file (a single calibration gives one).
Result<std::vector<StereoCalibration>> load_calibration_set(const std::string& path);
// Focus settings a file holds (nullopt entries = focus-independent).
Result<std::vector<std::optional<int>>> list_focus_settings(const std::string& path);

// Writes one calibration with top-level keys.
Status save_calibration(const std::string& path, const StereoCalibration& calib);
// Writes a set (one entry: top-level layout). Focus settings must be distinct.
Status save_calibration_set(const std::string& path, const std::vector<StereoCalibration>& set);
// Adds `calib` to the file at `path`, replacing an entry of the same focus setting and
// keeping the others; creates the file if absent. A file that exists but is not a
// calibration is an error (never overwritten).
Status store_calibration(const std::string& path, const StereoCalibration& calib);

// OpenCV stereo_calib sample pair. The files carry no image size, so the caller gives it.
// intrinsics and extrinsics may be the same file (e.g. SurgT's calibration.yaml).
Result<StereoCalibration> import_opencv_stereo(const std::string& intrinsics_path,
                                               const std::string& extrinsics_path, cv::Size image_size);

// ROS sensor_msgs/CameraInfo YAML (camera_calibration_parsers layout).
struct RosCameraInfo {
  cv::Size image_size;
  std::string camera_name;
  std::string distortion_model;
  cv::Mat K, D, R, P;  // 3x3, 1xN, 3x3, 3x4 (CV_64F)
};
// Parses a camera_info file's text (any valid YAML spelling: block or flow style, comments,
// anchors/aliases, quoted scalars; read with yaml-cpp). Numbers are read independently of the
// locale. Errors are one line, with the YAML line number where there is one ("line 7: ...");
// import_ros_camera_info puts the file name in front.
Result<RosCameraInfo> parse_ros_camera_info(const std::string& text);
Result<StereoCalibration> import_ros_camera_info(const std::string& left_path, const std::string& right_path);

}  // namespace palpation::tracking
