#pragma once
// SessionRecorder: live recording of what a CaptureSession delivers into a session folder
// (docs/session-format.md), on a thread of its own so that encoding never blocks the
// grabbers.
//
//  - submit_pair() / submit_force() only queue (call them from the capture threads through
//    direct connections). Pairs wait in a bounded queue; when the encoder falls behind, the
//    pair that does not fit is dropped and counted (and logged in events.csv), never the
//    grabbers delayed. Force samples are never dropped while the disk keeps up.
//  - The video is HuffYUV BGR by default (pixel-exact and ~10x cheaper to encode than FFV1
//    BGR, which two 30 Hz streams cannot sustain on two cores; docs/session-format.md), in
//    closed 0.5 s segments so a kill loses at most about half a second.
//  - Annotations (clicked templates, palpated points and their results) are added as they
//    become known and land in session.json with the next checkpoint.
//  - events.csv: `time_s,event,detail` (start, stop, drop, device, disk, error), one line
//    written and flushed per event.
//  - Disk: before the free space falls under min_free_bytes the recording stops cleanly
//    (session closed as complete, with the reason); a write error (disk full) stops it the
//    same way and keeps what was written. Either way stopped() says why, once.

#include <core/clock.h>
#include <core/result.h>
#include <hal/session/session_format.h>
#include <hal/types.h>

#include <QObject>
#include <QString>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace palpation::acquisition {

inline constexpr const char* kEventsCsv = "events.csv";

struct SessionRecorderOptions {
  std::string codec = "HFYU";             // FourCC: HFYU (default) or FFV1
  bool color = true;                      // BGR; false: grey streams
  int frames_per_segment = 15;            // 0.5 s at 30 Hz: the most a kill can lose
  std::size_t max_pending_pairs = 60;     // pairs waiting for the encoder (2 s, ~110 MB at 640x480); beyond: dropped
  double flush_interval_s = 0.25;         // CSV rows reach the disk at least this often
  double checkpoint_interval_s = 1.0;     // session.json with the running counts
  std::uint64_t min_free_bytes = 500ull << 20;  // stop cleanly below this much free space
  double disk_check_interval_s = 1.0;
  // Free bytes on the file system holding `dir`; the default asks statvfs. Tests inject
  // their own (disk-full without filling a disk).
  std::function<std::optional<std::uint64_t>(const std::string& dir)> free_bytes;
};

// What the window and `palpation record` show.
struct RecorderStats {
  bool recording = false;                 // accepting pairs
  double elapsed_s = 0.0;                 // clock time since start
  std::int64_t pairs_received = 0;
  std::int64_t pairs_written = 0;
  std::int64_t pairs_dropped = 0;         // the encoder was behind: not recorded
  std::int64_t force_samples_written = 0;
  std::int64_t pending_pairs = 0;
  std::uint64_t bytes_on_disk = 0;        // the session folder (checked about once a second)
  std::optional<std::uint64_t> free_bytes;  // on its file system
  double encode_ms_p50 = std::numeric_limits<double>::quiet_NaN();  // one pair, both eyes
  std::string stop_reason;                // empty while recording or after a requested stop
};

class SessionRecorder final : public QObject {
  Q_OBJECT

 public:
  // `metadata`: devices, fps, force_rate_hz, notes (annotations start empty). The folder
  // must not exist or be empty; it is created now, the files when the first pair arrives
  // (its size sets the video's). calibration_yaml: copied in (empty: none).
  static Result<std::unique_ptr<SessionRecorder>> start(const std::string& dir, hal::session::SessionMetadata metadata,
                                                        std::string calibration_yaml, SessionRecorderOptions options,
                                                        std::shared_ptr<const Clock> clock);
  ~SessionRecorder() override;  // stop()
  SessionRecorder(const SessionRecorder&) = delete;
  SessionRecorder& operator=(const SessionRecorder&) = delete;

  // From any thread. Cheap: they queue.
  void submit_pair(const hal::StereoPair& pair);
  void submit_force(const std::vector<hal::ForceSample>& samples);
  // An annotation at a time on the session clock (the pair at or before it gives the frame).
  void add_template(double time_s, hal::session::TemplateAnnotation t);
  void add_palpated_point(double time_s, hal::session::PalpatedPointAnnotation p);
  void log_event(const std::string& event, const std::string& detail);

  // Writes what is queued, closes the session (complete: true) and joins the thread.
  // Idempotent; returns the first error met (or success).
  Status stop();

  RecorderStats stats() const;
  const std::string& dir() const;

  class Impl;

 signals:
  // The recording ended by itself (disk, write error): one line. Emitted on the recorder's
  // thread; connect queued.
  void stopped(const QString& reason);

 private:
  SessionRecorder();
  std::unique_ptr<Impl> impl_;
};

// Free bytes on the file system holding `path` (statvfs), nullopt when it cannot be asked.
std::optional<std::uint64_t> free_disk_bytes(const std::string& path);
// Bytes of the regular files in `dir` (not recursive).
std::uint64_t folder_bytes(const std::string& dir);

}  // namespace palpation::acquisition
