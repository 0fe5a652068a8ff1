#pragma once
// Live lung-surface tracking in the workstation (thesis chapter 3, issue 13 item 6): the
// templates the user clicked (and the lattice of a scan region) tracked on every frame the
// live pipeline delivers, the lateral strain of their pairs (eq. 3.18) over a sliding window,
// the pairs ranked by swing and the strain-damping map with the most likely stiff region,
// published to the GUI as immutable snapshots.
//
// One worker thread of its own: submit_frame() only queues (it is called on the live
// pipeline's tracking worker, through a direct connection to LivePipeline::frameReady).
// Frames wait in a short queue; if the tracker falls behind the oldest is skipped and
// counted. The newest snapshot waits in a one-slot mailbox (take_latest), announced by
// snapshotAvailable, so a slow GUI never piles snapshots up. No exception crosses a thread.

#include <core/result.h>
#include <surface/strain.h>
#include <surface/surface_tracker.h>

#include "pipeline/live_pipeline.h"

#include <QObject>
#include <QString>

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

namespace palpation::pipeline {

struct LiveSurfaceOptions {
  surface::SurfaceTrackerOptions tracker;
  surface::DampingMapOptions damping;
  surface::ScanOptions scan;
  // Strain swings, ranks and the map are taken over the last history_s seconds (a few
  // breathing cycles at 0.17-0.35 Hz) and recomputed every analysis_every_s.
  double history_s = 20.0;
  double analysis_every_s = 1.0;
  double plot_window_s = 10.0;      // strain series kept for the plot
  std::size_t plot_pairs = 8;       // pairs whose series is plotted (the first ones)
  int min_strain_samples = 10;
  std::size_t max_pending_frames = 4;
  // Disparity search (rectified frames) for drawing on the right eye: up to this many px.
  int max_disparity_px = 160;
  double min_disparity_score = 0.7;  // NCC the right-image match of a template needs
};

// What the user asks for: templates (left image of the live frames: rectified pixels when the
// frames are rectified), pairs among them (empty: consecutive clicks 0-1, 1-2, ...) and an
// optional scan region whose lattice adds templates and pairs.
struct SurfaceRequest {
  std::vector<cv::Point2d> clicks;
  std::vector<surface::TemplatePair> pairs;
  std::optional<cv::Rect2d> scan_region;
};

struct StrainPoint {
  double time_s = 0.0;
  double strain = 0.0;  // NaN where either template was lost
};

struct SurfaceSnapshot {
  std::int64_t version = 0;
  bool tracking = false;
  std::int64_t frame = 0;           // frames tracked since the start (the first = 0)
  double time_s = 0.0;              // of the frame
  double started_time_s = 0.0;      // of the frame the templates were placed on
  bool rectified = false;           // the templates are in rectified pixels
  int template_size_px = 50;
  int clicked = 0;                  // templates 0 .. clicked-1 are clicks, the rest the scan lattice
  std::vector<surface::TemplateSample> samples;  // this frame, one per template
  std::vector<surface::TemplatePair> pairs;
  std::vector<double> strain_now;   // eq. 3.18 per pair on this frame (NaN: a template lost)
  std::vector<std::vector<StrainPoint>> strain_series;  // the first plot_pairs pairs, over plot_window_s
  std::vector<surface::PairStrain> ranked;  // swing over history_s, rank 1 = most damped (empty until enough samples)
  std::optional<surface::DampingMap> map;   // over the scan region, or the templates' bounding box
  // Median left -> right disparity of the templates at the start (NaN: unrectified frames or
  // no reliable match): what moves the overlay onto the right eye.
  double disparity_px = std::numeric_limits<double>::quiet_NaN();
  int ok = 0, lost = 0, reacquired = 0;
  QString status;                   // one line for the panel
};

struct LiveSurfaceStats {
  std::int64_t frames_received = 0, frames_tracked = 0, frames_skipped = 0;
  LatencyStats track;               // tracker time per frame
  LatencyStats analysis;            // strain ranking + map, per recomputation
};

class LiveSurface final : public QObject {
  Q_OBJECT

 public:
  explicit LiveSurface(LiveSurfaceOptions options = {}, QObject* parent = nullptr);
  ~LiveSurface() override;  // joins the worker
  LiveSurface(const LiveSurface&) = delete;
  LiveSurface& operator=(const LiveSurface&) = delete;

  // Any thread. Cheap: queues (frames before a start() are dropped, not queued).
  void submit_frame(const std::shared_ptr<const LiveFrame>& frame);
  // Starts on the next frame; the answer comes as startFinished. Bad requests (a pair of a
  // template with itself, an index out of range) are refused here, at once.
  Status start(SurfaceRequest request);
  void stop();

  std::shared_ptr<const SurfaceSnapshot> take_latest();
  std::shared_ptr<const SurfaceSnapshot> latest() const;  // never null
  LiveSurfaceStats stats() const;
  const LiveSurfaceOptions& options() const;

  class Impl;

 signals:
  void snapshotAvailable();
  void startFinished(bool started, const QString& message);

 private:
  std::unique_ptr<Impl> impl_;
};

// Pairs 0-1, 1-2, ..., (n-2)-(n-1): the default for clicks laid along a line.
std::vector<surface::TemplatePair> consecutive_pairs(int template_count);

// Draws the snapshot on a BGR image of the left view's pixels shifted by shift_x_px (0: the
// left view; -disparity: the right view): the damping map in colour, the stiff region, each
// template's box coloured by status (green ok, orange reacquired, red lost) and, with
// `windows`, its search window.
void draw_surface_overlay(cv::Mat& bgr, const SurfaceSnapshot& snapshot, double shift_x_px, bool windows);

}  // namespace palpation::pipeline

Q_DECLARE_METATYPE(std::shared_ptr<const palpation::pipeline::SurfaceSnapshot>)
