#pragma once
// SessionWriter: writes a session folder (docs/session-format.md) incrementally and
// crash-safely. A process killed at any instant leaves a folder that replays everything
// up to about a second before:
//  - frames.csv / force.csv rows are buffered and written as whole lines at least every
//    `flush_interval_s` (wall time from the Clock);
//  - video goes into closed fixed-length Matroska segments (the segment being written is
//    lost on a kill, so segment length ~ 1 s);
//  - session.json is replaced atomically (temp file + rename) at the start, about every
//    `checkpoint_interval_s` with the running counts, and at close with "complete": true.
// Not thread-safe: one recording thread calls it (write_pair encodes the two eyes in parallel).

#include <core/clock.h>
#include <core/result.h>
#include <hal/session/session_format.h>
#include <hal/types.h>

#include <memory>
#include <string>
#include <vector>

namespace palpation::hal::session {

struct SessionWriterOptions {
  // devices, fps, force_rate_hz, video layout (width, height, color, codec,
  // frames_per_segment), scenario, annotations; the counts and `complete` are ignored.
  SessionMetadata metadata;
  std::string calibration_yaml;        // copied in as calibration.yaml; empty = no calibration
  double flush_interval_s = 0.5;       // CSV rows reach the file at least this often
  double checkpoint_interval_s = 1.0;  // session.json rewritten with running counts this often
  bool parallel_encode = true;         // encode left and right on two threads
};

class SessionWriter {
 public:
  // Creates `dir` (it must not exist, or be an empty folder) and writes session.json
  // (complete: false), calibration.yaml and the CSV headers. `clock` paces flushing;
  // null = a MonotonicClock.
  static Result<std::unique_ptr<SessionWriter>> create(const std::string& dir, SessionWriterOptions options,
                                                       std::shared_ptr<const Clock> clock = nullptr);
  // Without close(): flushes what it has but leaves "complete": false (a truncated session).
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // One stereo pair: both images (size and channels as in the layout; a colour/grey
  // mismatch is converted) and one frames.csv row (frame = pair.index, or the running
  // count when negative; force_serial = pair.force's serial).
  Status write_pair(const StereoPair& pair);
  // Interrogator samples, in order, one force.csv row each.
  Status write_force(const std::vector<ForceSample>& samples);

  // Writes the buffered CSV rows and checkpoints session.json now. Writes flush on their
  // own; a recorder that may sit idle (no frames arriving) calls this from its timer so
  // the rows it already has never wait longer than flush_interval_s.
  Status flush();

  void add_template(const TemplateAnnotation& t);
  void add_palpated_point(const PalpatedPointAnnotation& p);

  // Finishes the open video segments, flushes the CSVs, rewrites session.json with
  // "complete": true. Further writes fail.
  Status close();

  const std::string& dir() const;
  const SessionMetadata& metadata() const;  // with the running counts

 private:
  struct Impl;
  explicit SessionWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes `text` to `path` atomically (path.tmp + rename).
Status write_file_atomically(const std::string& path, const std::string& text);

// Re-saves the session.json of an existing session folder `dir` from `meta` (atomically),
// e.g. after adding annotations to metadata read with SessionReader. The members this build
// does not know (meta.unknown) are written back unchanged.
Status write_session_metadata(const std::string& dir, const SessionMetadata& meta);

}  // namespace palpation::hal::session
