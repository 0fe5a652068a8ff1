#pragma once
// The session folder (docs/session-format.md): file names, session.json contents, and the
// CSV row formats of frames.csv and force.csv. File and key names are an interface.

#include <core/result.h>
#include <hal/session/json.h>
#include <hal/types.h>

#include <cstdint>
#include <functional>
#include <istream>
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
  // Known shift of the force stream's clock against the cameras' (simulate --force-offset-ms):
  // a force sample of scene time t is stamped t + force_offset_s. Written only when not 0.
  double force_offset_s = 0.0;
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

// session.json members this build does not know (added by a later build of the same
// format_version, or by a person), kept verbatim so that reading the metadata and writing it
// back loses nothing. Each Value is null or an object of the unknown members in file order;
// to_json writes them after the known members of the same object (a known key wins).
struct UnknownMembers {
  json::Value top;                 // top level
  json::Value devices;
  json::Value calibration;
  json::Value video;
  json::Value counts;
  json::Value scenario;            // written only when SessionMetadata::scenario is set
  json::Value annotations;         // beside "templates" and "palpated_points"
  // One per annotation entry, index-matched with SessionMetadata::templates /
  // palpated_points (shorter is fine). Code that removes or reorders annotations does the
  // same here.
  std::vector<json::Value> templates;
  std::vector<json::Value> palpated_points;
  bool empty() const;
};

struct SessionMetadata {
  int format_version = kFormatVersion;
  std::string created_utc;                // wall-clock start, ISO 8601, for people only
  std::string name;                       // the session's name as given at Record (optional, "name")
  std::string notes;                      // the user's notes (optional, "notes")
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

  UnknownMembers unknown;                 // what metadata_from_json did not know, for to_json
};

json::Value to_json(const SessionMetadata& meta);
// Refuses format_version > kFormatVersion with a message naming both versions. Members it
// does not know go to SessionMetadata::unknown (so to_json writes them back).
Result<SessionMetadata> metadata_from_json(const json::Value& doc);
// session.json text (as read from disk) -> metadata: json::parse + metadata_from_json, with
// errors starting "session.json: " and naming the line of a JSON syntax error.
Result<SessionMetadata> parse_session_json(const std::string& text);

// One frames.csv row.
struct FrameRecord {
  std::int64_t frame = 0;                 // stereo pair (capture round) number
  double t_left_s = 0.0;
  double t_right_s = 0.0;
  std::optional<std::uint64_t> force_serial;  // empty when no force sample was paired
  double time_s() const { return t_left_s > t_right_s ? t_left_s : t_right_s; }
};

// CSV rows (no trailing newline). Doubles print with enough digits to round-trip.
// Numbers are printed and parsed with std::to_chars/from_chars: the process locale (a
// German LC_NUMERIC) never changes the files.
std::string frames_csv_row(const FrameRecord& r);
std::string force_csv_row(const ForceSample& s);
// Strict parse of one data row; the error names the file and the column. Times must be
// finite; empty wavelengths are lost peaks (NaN); fx_n,fy_n,f_n all empty = no force.
Result<FrameRecord> parse_frames_csv_row(const std::string& line);
Result<ForceSample> parse_force_csv_row(const std::string& line);

// A whole frames.csv / force.csv as read from disk: the header line, then one row per line
// (blank lines skipped). Errors name the file and line ("force.csv line 7: bad fx_n 'abc'"):
// a row that does not parse, a wrong header, a time that goes backwards (t_left_s or
// t_right_s; time_s). Exception: the last line when it has no newline, or does not parse,
// is the tail of a killed recording: dropped and counted in dropped_tail.
template <typename Row>
struct CsvTable {
  std::vector<Row> rows;
  int dropped_tail = 0;
};
Result<CsvTable<FrameRecord>> parse_frames_csv(const std::string& text);
Result<CsvTable<ForceSample>> parse_force_csv(const std::string& text);

// force.csv read as a stream, with the rules of parse_force_csv, for files too long to hold:
// on_row(sample, byte offset of its line, line number) for each good row, in order.
struct CsvScan {
  std::int64_t rows = 0;
  int dropped_tail = 0;
  std::uint64_t end_offset = 0;  // just past the last good line (a dropped tail lies beyond)
};
Result<CsvScan> scan_force_csv(std::istream& in,
                               const std::function<void(const ForceSample&, std::uint64_t, std::size_t)>& on_row);

// The sample of `samples` nearest in time to t_s (ties: the earlier), or nullopt if empty.
std::optional<ForceSample> nearest_force_sample(const std::vector<ForceSample>& samples, double t_s);

// ISO 8601 UTC of the current wall clock, e.g. "2026-12-12T17:40:05Z".
std::string utc_now_iso8601();

}  // namespace palpation::hal::session
