#pragma once
// SessionPlayer: a recorded session as a source of stereo pairs and force samples, the
// same signals as CaptureSession (pairReady, forceSamples), so the workstation and
// `palpation replay` feed the unchanged live pipeline from a recording (replay is a source
// like any other).
//
// Why not the replay devices behind CaptureSession: the capture round timer (30 ms) does
// not run at the recording's frame rate and a grabber thread decodes inline, so pairs came
// late, doubled or skipped. Here:
//  - two decoder threads (left, right) read ahead a bounded number of pairs from disk (the
//    video's memory stays flat however long the session is; frames.csv and force.csv are
//    held by the SessionReader: ~80 bytes a force sample);
//  - a pacer thread emits each pair at its recorded time (scaled by the speed) on the
//    given Clock, every pair, none skipped; the force samples up to a pair's time go out
//    just before it, in serial order;
//  - as_fast: no pacing; each pair goes out as soon as it is decoded and the previous
//    pairReady returned, so a direct-connected consumer that waits for its own work gives
//    back-pressure (that is how `palpation replay` stays deterministic);
//  - pause / step (+-n, delivers the frame at once) / seek / speed from any thread.
// Signals are emitted on the pacer thread: connect widgets queued, the pipeline direct.

#include <core/clock.h>
#include <core/result.h>
#include <hal/session/session_reader.h>
#include <hal/types.h>

#include <QMetaType>
#include <QObject>

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace palpation::acquisition {

struct SessionPlayerOptions {
  double speed = 1.0;             // session seconds per clock second (0.25 .. 4 in the GUI); > 0
  bool as_fast = false;           // ignore the recorded timing: every pair as soon as it is ready
  bool start_paused = false;      // wait for play() / step() before the first pair
  std::int64_t first_position = 0;   // replay positions [first, last] (video positions = frames.csv rows)
  std::int64_t last_position = -1;   // -1: the last pair
  std::size_t read_ahead_pairs = 8;  // decoded pairs waiting per eye (bounds memory)
  double late_threshold_s = 0.001;   // a pair emitted later than this after its due time is late
  double resync_after_s = 0.1;       // further behind than this: the timeline restarts from the pair (no burst)
  // The pacer sleeps until this long before a pair is due, then yield-spins: a sleep on this
  // (virtual) machine now and then wakes milliseconds late (docs/session-format.md).
  double spin_before_due_s = 0.003;  // 3 ms: fewer late pairs than 1 ms here (docs/session-format.md); ~9 % of a core at 1x
  int decoder_nice = 5;              // the decoder threads' niceness above the process's: the pacer wins a busy core
};

struct SessionPlayerStats {
  std::int64_t pairs_emitted = 0;
  std::int64_t force_samples_emitted = 0;
  std::int64_t late_pairs = 0;           // emitted more than late_threshold_s after their due time
  std::int64_t resyncs = 0;              // timeline restarted because decoding fell behind
  std::int64_t decode_errors = 0;
  double timing_error_p50_ms = std::numeric_limits<double>::quiet_NaN();  // emit - due, paced pairs only
  double timing_error_p99_ms = std::numeric_limits<double>::quiet_NaN();
  double timing_error_max_ms = std::numeric_limits<double>::quiet_NaN();
  double decode_ms_p50 = std::numeric_limits<double>::quiet_NaN();        // one eye, one frame
};

class SessionPlayer final : public QObject {
  Q_OBJECT

 public:
  // Opens DIR (hal::session::SessionReader::open) and starts the threads; plays at once
  // unless options.start_paused. Errors are one line (a bad range names the option).
  static Result<std::unique_ptr<SessionPlayer>> open(const std::string& dir, SessionPlayerOptions options,
                                                     std::shared_ptr<const Clock> clock);
  SessionPlayer(std::shared_ptr<const hal::session::SessionReader> session, SessionPlayerOptions options,
                std::shared_ptr<const Clock> clock, QObject* parent = nullptr);
  ~SessionPlayer() override;  // stop()
  SessionPlayer(const SessionPlayer&) = delete;
  SessionPlayer& operator=(const SessionPlayer&) = delete;

  // Starts the threads (open() does it; a constructed player starts on the first call here
  // or to play/step/seek).
  void start();
  void play();
  void pause();
  bool playing() const;
  // Pauses and delivers the pair n positions after the last delivered one (n < 0: before;
  // clamped to the range). Backwards is a seek: seeked() is emitted first.
  void step(std::int64_t n = 1);
  // The next pair delivered is `position`; playing or paused as before. Emits seeked().
  Status seek(std::int64_t position);
  Status set_speed(double speed);
  void set_as_fast(bool as_fast);
  // Stops and joins the threads; no signal after it returns. Idempotent.
  void stop();
  // Blocks until the last pair of the range was emitted (and its pairReady returned) or
  // the timeout; true if finished.
  bool wait_until_finished(double timeout_s);

  std::int64_t frame_count() const;       // pairs in the session
  std::int64_t first_position() const;
  std::int64_t last_position() const;
  std::int64_t position() const;          // last delivered (-1 before the first)
  double time_of(std::int64_t position) const;  // frames.csv time of a position (left time)
  double speed() const;
  bool as_fast() const;
  bool finished() const;
  SessionPlayerStats stats() const;
  const hal::session::SessionReader& session() const { return *session_; }
  std::shared_ptr<const hal::session::SessionReader> session_ptr() const { return session_; }

  class Impl;

 signals:
  void pairReady(const palpation::hal::StereoPair& pair);
  void forceSamples(const std::vector<palpation::hal::ForceSample>& samples);
  // Before the first pair after a seek (or a backwards step): consumers that keep history
  // (the live pipeline) start afresh.
  void seeked(qint64 position);
  // After each pair: its position and time (for the timeline display; connect queued).
  void positionChanged(qint64 position, double time_s);
  void playingChanged(bool playing);
  void finishedPlaying();
  // A frame that could not be decoded (one line naming the segment); the pair is skipped.
  void playerError(const QString& message);

 private:
  std::shared_ptr<const hal::session::SessionReader> session_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace palpation::acquisition
