#pragma once
// The session folder (docs/session-format.md): file names, session.json contents, and the
// CSV row formats of frames.csv and force.csv. File and key names are an interface.

#include <core/result.h>
#include <hal/session/json.h>
#include <hal/types.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace palpation::hal::session {

// Highest session.json format_version this build reads and the one it writes.
inline constexpr int kFormatVersion = 1;

inline constexpr const char* kSessionJson = "session.json";
inline constexpr const char* kFramesCsv = "frames.csv";
inline constexpr const char* kForceCsv = "force.csv";
inline constexpr const char* kCalibrationYaml = "calibration.yaml";
inline constexpr const char* kFramesCsvHeader = "frame,t_left_s,t_right_s,force_serial";
inline constexpr const char* kForceCsvHeader = "time_s,serial,wl1_nm,wl2_nm,wl3_nm,wl4_nm,fx_n,fy_n,f_n";

// How the two video streams are stored: fixed-length closed Matroska segments
// (left_00000.mkv, left_00001.mkv, ...), because FFmpeg's Matroska muxer buffers whole
// clusters and leaves nothing decodable in the file being written when the process is
// killed (measured, see docs). Segment s holds video positions [s*N, (s+1)*N).
struct VideoLayout {
  std::string codec = "FFV1";             // FourCC given to cv::VideoWriter
  std::string container = "matroska";
  int width = 0;
  int height = 0;
  bool color = true;                      // BGR (true) or single-channel grey
  int frames_per_segment = 30;            // N
};

// Segment file name of one eye: "left_00003.mkv".
std::string segment_file_name(SourceId eye, int segment);

// Simulated sessions: what produced them (so a run can be regenerated) and their truth files.
struct ScenarioRecord {
  std::string name;                       // "phantom" | "lung" | "stage"
  std::string tumor;                      // phantom only, else empty
  std::uint64_t seed = 0;
  double seconds = 0.0;
  std::vector<std::string> truth_files;   // file names beside session.json
};

// A template the user clicked to start tracking (tool tip or lung landmark).
struct TemplateAnnotation {
  std::int64_t frame = 0;                 // video position it was clicked on
  std::string eye = "left";
  double x_px = 0.0;                      // centre
  double y_px = 0.0;
  int width_px = 0;
  int height_px = 0;
  std::string label;
};

// A palpated point (image position of a press), e.g. from the stiffness analysis.
struct PalpatedPointAnnotation {
  std::int64_t frame = 0;
  double x_px = 0.0;                      // left image
  double y_px = 0.0;
  std::string label;
};

struct SessionMetadata {
  int format_version = kFormatVersion;
  std::string created_utc;                // wall-clock start, ISO 8601, for people only
  double start_time_s = 0.0;              // session monotonic clock at the start
  double fps = 30.0;                      // nominal camera frame rate
  double force_rate_hz = 0.0;             // nominal interrogator rate, 0 = no force sensor
  std::string left_camera;                // device names as elsewhere: "sim", "/dev/video0"
  std::string right_camera;
  std::string force_sensor;               // empty when none
  std::string calibration_file;           // "calibration.yaml" beside session.json, or empty
  VideoLayout video;
  std::optional<ScenarioRecord> scenario;
  std::vector<TemplateAnnotation> templates;
  std::vector<PalpatedPointAnnotation> palpated_points;

  // Maintained by the writer (checkpointed about once a second, final at close).
  bool complete = false;                  // true only after a clean close
  std::int64_t frames = 0;
  std::int64_t force_samples = 0;
  std::int64_t dropped_left = 0;          // gaps in the left device frame counter
  std::int64_t dropped_right = 0;
};

json::Value to_json(const SessionMetadata& meta);
// Refuses format_version > kFormatVersion with a message naming both versions.
Result<SessionMetadata> metadata_from_json(const json::Value& doc);

// One frames.csv row.
struct FrameRecord {
  std::int64_t frame = 0;                 // stereo pair (capture round) number
  double t_left_s = 0.0;
  double t_right_s = 0.0;
  std::optional<std::uint64_t> force_serial;  // empty when no force sample was paired
  double time_s() const { return t_left_s > t_right_s ? t_left_s : t_right_s; }
};

// CSV rows (no trailing newline). Doubles print with enough digits to round-trip.
std::string frames_csv_row(const FrameRecord& r);
std::string force_csv_row(const ForceSample& s);
// Strict parse of one data row; the error names the column.
Result<FrameRecord> parse_frames_csv_row(const std::string& line);
Result<ForceSample> parse_force_csv_row(const std::string& line);

// The sample of `samples` nearest in time to t_s (ties: the earlier), or nullopt if empty.
std::optional<ForceSample> nearest_force_sample(const std::vector<ForceSample>& samples, double t_s);

// ISO 8601 UTC of the current wall clock, e.g. "2026-12-12T17:40:05Z".
std::string utc_now_iso8601();

}  // namespace palpation::hal::session
