#pragma once
// SessionReader: opens a session folder (docs/session-format.md), including one whose
// recording was killed: it then holds everything that made it to disk (CSV rows without
// both video frames are dropped, a partial last CSV line is ignored) and reports
// truncated() = true. A format_version newer than this build is refused.

#include <core/result.h>
#include <hal/session/session_format.h>
#include <hal/types.h>

#include <opencv2/videoio.hpp>

#include <memory>
#include <string>
#include <vector>

namespace palpation::hal::session {

// What `palpation info` prints (JSON keys are these names).
struct SessionSummary {
  std::int64_t frames = 0;          // replayable stereo pairs
  double duration_s = 0.0;          // last - first pair time + one frame period
  std::int64_t force_samples = 0;
  std::int64_t dropped_left = 0;    // as recorded (the last checkpoint when truncated)
  std::int64_t dropped_right = 0;
  bool truncated = false;           // the recording did not end cleanly
  double fps = 0.0;
  double force_rate_hz = 0.0;
  double measured_force_rate_hz = 0.0;  // from the samples; NaN when fewer than two
};

class SessionReader {
 public:
  static Result<std::shared_ptr<const SessionReader>> open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const SessionMetadata& metadata() const { return meta_; }
  const std::vector<FrameRecord>& frames() const { return frames_; }  // position p = video frame p
  const std::vector<ForceSample>& force() const { return force_; }    // in file (serial) order
  bool truncated() const { return truncated_; }
  // Human-readable notes about what was recovered ("frames.csv: 12 rows without video").
  const std::vector<std::string>& warnings() const { return warnings_; }
  SessionSummary summary() const;

  std::string calibration_path() const;  // empty when the session has none
  std::string segment_path(SourceId eye, int segment) const;
  // Decodable video frames found for one eye (before trimming to the CSV).
  std::int64_t video_frames(SourceId eye) const { return eye == SourceId::Right ? video_right_ : video_left_; }

 private:
  std::string dir_;
  SessionMetadata meta_;
  std::vector<FrameRecord> frames_;
  std::vector<ForceSample> force_;
  std::vector<std::string> warnings_;
  std::int64_t video_left_ = 0;
  std::int64_t video_right_ = 0;
  bool truncated_ = false;
};

// Decodes one eye's video by position across its segments. Sequential reads decode the
// next frame; any other position reopens the segment and decodes forward to it (FFV1 is
// intra-only, so this costs at most one segment of decoding). Not thread-safe.
class SessionVideoReader {
 public:
  SessionVideoReader(std::shared_ptr<const SessionReader> session, SourceId eye);
  // The image at `position` (0 .. frames()-1): BGR, or grey for a grey session.
  Result<cv::Mat> read(std::int64_t position);

 private:
  Status open_segment(int segment);

  std::shared_ptr<const SessionReader> session_;
  SourceId eye_;
  cv::VideoCapture cap_;
  int segment_ = -1;
  std::int64_t next_in_segment_ = 0;  // position inside the open segment of the next decode
  cv::Mat decoded_;
};

}  // namespace palpation::hal::session
