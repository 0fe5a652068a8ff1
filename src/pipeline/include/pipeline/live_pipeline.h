#pragma once
// The live palpation loop of thesis chapter 2, shared by the workstation and `palpation live`:
//
//   CaptureSession pairs + force samples
//     -> [tracking worker] rectify -> tool-tip tracker -> track row -> force/track join
//     -> [analysis worker] online press detection -> per-press fits -> grouping, contrast
//        test, regions -> stiffness map
//     -> the surgeon's right-eye frame (map, tool marker and status, force cue) per pair.
//
// Two worker threads of its own, never the GUI thread or the grabbers: submit_pair() and
// submit_force() only queue (they may be called straight from the capture threads). Force
// samples are never dropped; pairs wait in a short queue (max_pending_pairs) and, if the
// tracker falls behind, the oldest waiting pair is skipped and counted, so nothing queues
// without bound. Results leave through queued Qt signals; no exception crosses a thread.
// The measurement libraries (tracking, stiffness) stay free of Qt and threads.

#include <core/clock.h>
#include <core/result.h>
#include <hal/types.h>
#include <stiffness/online_palpation.h>
#include <stiffness/overlay.h>
#include <tracking/calibration.h>
#include <tracking/tool_tip_tracker.h>

#include <QMetaType>
#include <QObject>
#include <QString>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace palpation::pipeline {

struct LivePipelineOptions {
  tracking::ToolTipTrackerOptions tracker;
  stiffness::OnlinePalpationOptions palpation;  // target force: palpation.analysis.segmentation.target_force_n
  // Pairs waiting for the tracker beyond this are skipped, oldest first (4 pairs ~ 130 ms).
  std::size_t max_pending_pairs = 4;
  double force_stale_s = 0.3;         // no valid sample for this long: the force is shown as "--"
  double target_tolerance_n = 1.0;    // the cue is green within target +/- this
  double safety_max_n = 12.0;         // at or above it the cue turns red (OVER MAX)
  double contact_force_n = 0.5;       // the live indentation readout counts from where the force passed this
  bool compose_right_eye = true;      // draw the surgeon's frame on the worker (off: views only)
  // Folder for track.csv and palpation_log.csv (the joined force/position rows the online
  // analysis read, in the LOG.csv format of `palpation analyze --log`; both streamed while
  // running), points.csv, summary.json and map.png (written by finish()); empty: nothing.
  std::string output_dir;
  std::string output_option = "--out";  // how the folder was named, for the messages ("--live-out" in the GUI)
};

enum class ToolState { idle, ok, lost, reacquired };
const char* to_string(ToolState s);

// What the views draw for the tool on one pair. Numbers are NaN unless state is ok or reacquired.
struct ToolView {
  ToolState state = ToolState::idle;
  tracking::LossReason reason = tracking::LossReason::none;
  cv::Point2d left_px{std::nan(""), std::nan("")};   // rectified left image
  cv::Point2d right_px{std::nan(""), std::nan("")};  // rectified right image
  double box_side_px = 0.0;                           // template side at the current scale
  double rotation_deg = 0.0;
  cv::Point3d position_mm{std::nan(""), std::nan(""), std::nan("")};  // rectified left camera frame
  double depth_mm = std::nan("");  // indentation since the force passed contact_force_n; NaN out of contact
};

// One processed pair.
struct LiveFrame {
  std::int64_t pair_index = -1;
  std::int64_t left_frame = -1;    // left camera's frame counter
  double time_s = 0.0;             // left frame time on the session clock
  double received_s = 0.0;         // clock time the pipeline got the pair
  double processed_s = 0.0;        // clock time the frame (and right_eye_bgr) was ready
  bool rectified = false;          // left/right are rectified (a calibration fits the cameras)
  cv::Mat left_bgr, right_bgr;     // owned by this frame
  cv::Mat right_eye_bgr;           // the surgeon's frame: right + map + tool + force cue (if composed)
  ToolView tool;
  std::optional<hal::ForceSample> force;  // newest valid sample, empty when none within force_stale_s
};

// The analysis so far, published after every new press (and on reset / finish).
struct PalpationSnapshot {
  std::shared_ptr<const stiffness::PalpationAnalysis> analysis;  // points, grouping, regions
  stiffness::StiffnessMap map;      // in the rectified left image
  double mean_disparity_px = std::nan("");  // of the track at the presses' contacts: left -> right shift
  stiffness::StiffnessMap right_map;  // `map` moved to the right frame (move_map_to_right), on the worker
  cv::Mat force_depth_plot;         // thesis fig. 2.25 of the points (BGR), drawn on the worker
  std::int64_t version = 0;         // increases with every publication
};

struct LatencyStats {
  std::int64_t count = 0;
  double p50_ms = std::nan(""), p99_ms = std::nan(""), max_ms = std::nan("");
};

struct LivePipelineStats {
  std::int64_t pairs_received = 0;
  std::int64_t pairs_processed = 0;
  std::int64_t pairs_skipped = 0;       // dropped from the queue because the tracker fell behind
  std::int64_t pairs_invalid = 0;       // empty, of unequal sizes or not 8-bit 1/3/4 channels: not processed
  std::int64_t worker_errors = 0;       // unexpected failures caught in the workers (pipelineError)
  std::int64_t pairs_tracked_ok = 0, pairs_lost = 0, pairs_reacquired = 0;  // while a track runs
  std::int64_t pairs_while_tracking = 0;
  std::int64_t force_samples = 0;       // received; every one reaches the analysis
  std::int64_t force_rows_analysed = 0; // joined rows handed to the online analysis
  std::int64_t presses = 0;             // points so far (rejected ones included)
  std::int64_t frames_not_taken = 0;    // frames replaced in the mailbox before the display took them
  LatencyStats process;                 // pair received -> frame ready (worker time per pair)
  LatencyStats frame_age;               // frame timestamp -> frame ready (includes the camera's own delay)
  LatencyStats press_latency;           // press release (force time) -> point published (session clock)
  LatencyStats analysis;                // online analysis time per new press
  std::size_t retained_force_rows = 0;  // the online analysis's bounded history
};

class LivePipeline final : public QObject {
  Q_OBJECT

 public:
  // `calibration`: rectification maps (built for the first pair's size) and the tracker's
  // geometry; without one (or if it does not fit the cameras) frames pass unrectified and a
  // click is refused with the reason (calibration_error()).
  LivePipeline(std::optional<tracking::StereoCalibration> calibration, std::shared_ptr<const Clock> clock,
               LivePipelineOptions options = {}, QObject* parent = nullptr);
  ~LivePipeline() override;  // finish() if still running, joins both workers
  LivePipeline(const LivePipeline&) = delete;
  LivePipeline& operator=(const LivePipeline&) = delete;

  // From any thread (the capture threads, through direct connections). Cheap: they queue.
  void submit_pair(const hal::StereoPair& pair);
  void submit_force(const std::vector<hal::ForceSample>& samples);

  // A click at (x, y) in the rectified left image (raw_px: in the raw left image, mapped
  // through the rectification), applied on the first pair whose left time is >= at_time_s.
  // The answer comes as clickFinished. A new click re-initialises the tracker.
  void request_click(cv::Point2d px, double at_time_s = -std::numeric_limits<double>::infinity(), bool raw_px = false);
  void stop_tracking();
  // Blocks until everything submitted so far went through both workers (tracked, joined,
  // analysed). A replay that calls it after each submit_* feeds the workers the same
  // batches every time, so its files are byte-identical across runs; the live loop never
  // calls it. Not from a worker (a direct-connected slot of this pipeline's signals).
  void wait_until_idle();
  // The input jumps (a replay was seeked or stepped back): queued input is dropped, tracking
  // stops, the force/track join and the map start afresh (as reset_map()).
  void restart_stream();
  // Forget the points and the map (the force/track history too): a fresh map.
  void reset_map();
  // A map to show on the right eye while the live analysis has no point yet (e.g. an analysed
  // session); empty map: none.
  void set_reference_map(const stiffness::StiffnessMap& map, double mean_disparity_px);
  void set_target_force_n(double n);

  // End of input: processes what is queued, ends a press in progress as the offline analysis
  // would at the end of the log, writes the output files (output_dir). Idempotent; after it
  // submit_* are ignored.
  Status finish();
  // Whether the output folder could be opened (checked at construction): a failure here is
  // known before the run, not after it.
  Status output_status() const;

  // The newest frame not yet taken (null if none): the display's mailbox. Holding only the
  // newest bounds what waits for a slow GUI to one frame, however long it stalls.
  std::shared_ptr<const LiveFrame> take_latest_frame();

  LivePipelineStats stats() const;
  std::shared_ptr<const PalpationSnapshot> snapshot() const;  // never null
  std::optional<tracking::RectifiedGeometry> geometry() const;
  QString calibration_error() const;  // empty when the calibration fits the cameras (or none seen yet)
  const LivePipelineOptions& options() const;

  class Impl;

 signals:
  // Every processed frame, emitted on the tracking worker: for direct connections (tests,
  // benchmarks, a recorder). A display connects frameAvailable instead.
  void frameReady(std::shared_ptr<const palpation::pipeline::LiveFrame> frame);
  // The mailbox went from empty to holding a frame: take_latest_frame() has one. Not emitted
  // again until it is taken, so a queued connection never piles frames up.
  void frameAvailable();
  void palpationChanged(std::shared_ptr<const palpation::pipeline::PalpationSnapshot> snapshot);
  // started: the tracker runs from the click; else message says why not (one line).
  void clickFinished(bool started, const QString& message);
  // A worker caught an unexpected failure (one line); the pipeline goes on (tracking stopped).
  void pipelineError(const QString& message);

 private:
  std::unique_ptr<Impl> impl_;
};

// Latency percentiles over a bounded window of the most recent values (flat memory).
class LatencyWindow {
 public:
  explicit LatencyWindow(std::size_t capacity = 20000) : capacity_(capacity) {}
  void add_ms(double ms);
  LatencyStats stats() const;

 private:
  std::size_t capacity_;
  std::vector<double> values_;
  std::size_t next_ = 0;
  std::int64_t count_ = 0;
  double max_ms_ = std::nan("");
};

// "X,Y" or "X,Y@S" (S seconds on the session clock; without it: the first pair). The
// numbers are read without the process locale.
struct ClickSpec {
  cv::Point2d px;
  double at_time_s = -std::numeric_limits<double>::infinity();
};
Result<ClickSpec> parse_click_spec(const std::string& text);

// key=value lines of the pipeline's counters and latencies (for --print-stats), and of one
// latency (NAME_count, NAME_p50_ms, NAME_p99_ms, NAME_max_ms).
std::string stats_text(const LivePipelineStats& s);
std::string latency_text(const std::string& name, const LatencyStats& l);

void register_pipeline_metatypes();

}  // namespace palpation::pipeline

Q_DECLARE_METATYPE(std::shared_ptr<const palpation::pipeline::LiveFrame>)
Q_DECLARE_METATYPE(std::shared_ptr<const palpation::pipeline::PalpationSnapshot>)
