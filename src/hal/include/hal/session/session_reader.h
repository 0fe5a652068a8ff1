#pragma once
// SessionReader: opens a session folder (docs/session-format.md), including one whose
// recording was killed: it then holds everything that made it to disk (CSV rows without
// both video frames are dropped, a partial last CSV line is ignored) and reports
// truncated() = true. A format_version newer than this build is refused.
//
// The video and force.csv stay on disk: the reader holds frames.csv (a seek index, about
// 40 bytes a pair) and a block index of force.csv (a few bytes per 4096 samples), so an
// hour's session opens in the same memory as a minute's. SessionVideoReader decodes the
// video, ForceCursor reads the force samples, each from its own file handle.

#include <core/result.h>
#include <hal/session/session_format.h>
#include <hal/types.h>

#include <opencv2/videoio.hpp>

#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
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

// Where one block of up to kForceBlockRows consecutive force.csv rows is in the file.
struct ForceBlock {
  std::uint64_t offset = 0;  // byte offset of the block's first line
  std::uint64_t bytes = 0;   // up to the next block (or the last good line)
  std::int64_t first_row = 0;
  std::int64_t rows = 0;
  std::size_t first_line = 0;  // line number in force.csv, for error messages
  double first_time_s = 0.0;
  double last_time_s = 0.0;
  std::uint64_t first_serial = 0;
  std::uint64_t last_serial = 0;
};
inline constexpr std::int64_t kForceBlockRows = 4096;  // ~4 s at 1 kHz, ~330 kB decoded

class SessionReader {
 public:
  static Result<std::shared_ptr<const SessionReader>> open(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const SessionMetadata& metadata() const { return meta_; }
  const std::vector<FrameRecord>& frames() const { return frames_; }  // position p = video frame p
  std::int64_t force_count() const { return force_count_; }
  const std::vector<ForceBlock>& force_blocks() const { return force_blocks_; }
  // Serials increase down the file (as every recorder writes them): ForceCursor::with_serial works.
  bool force_serials_increasing() const { return force_serials_increasing_; }
  // The whole force table in file order, for offline analysis that needs all of it at once
  // (replay and export stream it through a ForceCursor instead).
  Result<std::vector<ForceSample>> load_force() const;
  bool truncated() const { return truncated_; }
  // Human-readable notes about what was recovered ("frames.csv: 12 rows without video").
  const std::vector<std::string>& warnings() const { return warnings_; }
  SessionSummary summary() const;

  std::string calibration_path() const;  // empty when the session has none
  std::string segment_path(SourceId eye, int segment) const;
  // Decodable video frames found for one eye (before trimming to the CSV).
  std::int64_t video_frames(SourceId eye) const { return eye == SourceId::Right ? video_right_ : video_left_; }

 private:
  // open()'s steps. Scans force.csv once into the block index (a missing or empty one is a
  // warning); `dropped_tail`: a partial last line left out.
  Status index_force_csv(const std::filesystem::path& force_path, int& dropped_tail);
  // Counts both eyes' video, keeps the rows that have a frame in both, and warns where the
  // files disagree with each other or with session.json.
  Status keep_replayable_pairs(const std::filesystem::path& root, std::vector<FrameRecord>& rows);

  std::string dir_;
  SessionMetadata meta_;
  std::vector<FrameRecord> frames_;
  std::vector<ForceBlock> force_blocks_;
  std::int64_t force_count_ = 0;
  bool force_serials_increasing_ = true;
  double force_first_time_s_ = 0.0;
  double force_last_time_s_ = 0.0;
  std::vector<std::string> warnings_;
  std::int64_t video_left_ = 0;
  std::int64_t video_right_ = 0;
  bool truncated_ = false;
};

// Reads force.csv forward from any time, one block in memory at a time (plus one more for
// serial look-ups). Blocks were validated when the session was opened; an error here means
// the file changed since. Not thread-safe: one cursor per thread.
class ForceCursor {
 public:
  explicit ForceCursor(std::shared_ptr<const SessionReader> session);
  // The next sample read is the first with time_s > t_s (-infinity: the first of the file).
  Status seek_after(double t_s);
  // Where replay from video position `position` takes the force up: after the time of the
  // pair before it (the whole file from position 0).
  Status seek_to_pair(std::int64_t position);
  // Appends the next samples with time_s <= t_s, at most max_samples of them.
  Status read_until(double t_s, std::vector<ForceSample>& out,
                    std::size_t max_samples = std::numeric_limits<std::size_t>::max());
  bool at_end() const;
  // The sample with this serial, or nullopt (none, or serials not in file order).
  Result<std::optional<ForceSample>> with_serial(std::uint64_t serial);

 private:
  Status load(std::size_t block, std::vector<ForceSample>& rows);

  std::shared_ptr<const SessionReader> session_;
  std::ifstream in_;
  std::string buffer_;
  std::size_t block_ = 0;  // the block rows_ holds; == blocks.size() at the end
  std::vector<ForceSample> rows_;
  std::size_t next_ = 0;   // index into rows_
  std::size_t lookup_block_ = static_cast<std::size_t>(-1);
  std::vector<ForceSample> lookup_rows_;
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
