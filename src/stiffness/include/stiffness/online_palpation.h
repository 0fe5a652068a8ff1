#pragma once
// Online (incremental) press analysis for the live loop: rows arrive in time order, a palpated
// point is shown a fraction of a second after the tool leaves the tissue, and the result is the
// one the offline analysis, analyze_palpation(prepare_log(log)), gives for the whole log.
//
// How it stays equal to the offline analysis:
//  - prepare_log's rules are applied row by row (a row with a position gap waits until the gap
//    is known to be bridgeable or not, at most max_position_gap_s);
//  - the presses come from the same functions (find_contacts, build_press, analyze_press,
//    group_and_map_points) on a bounded buffer that starts right after the last finalised
//    press's stored window, which is exactly where the offline segmentation lets the next press
//    start;
//  - a press is final only when no later sample can change it: no later contact can be merged
//    into it (merge_gap_s) and its stored window (release walk + post_release_s) ended before any
//    sample that could belong to a next contact. The smoothing stays inside the stored window,
//    so it needs no later samples. This is checked on the buffer, not assumed from settle_s;
//  - what differs is the force statistics (noise sigma, baseline, contact threshold): the
//    offline analysis takes them from the whole log, a live press from the history up to its
//    finalisation (the last statistics_window_s). They are robust medians and agree to ~3e-4 N,
//    which leaves the depths within 0.013 mm (measured); but the onset and release are walked
//    out to the 2-sigma noise level, and where the force hovers at that level in the noise a
//    sigma a few per cent off (a short history early in a session) moves them by several
//    samples (7 % of the presses in the tests, at most 0.016 s), and with the onset the HC
//    contact time, whose zero crossing can sit at the edge of the pre-contact window (up to
//    0.16 s). Rarely a decision on a force threshold flips (depth_extrapolated of a press that
//    peaks at the target within 0.01 N).
//  - finish() therefore derives again, with the statistics of the whole retained history, every
//    press whose segmentation started inside that history: a stream no longer than
//    statistics_window_s then ends identical to the offline analysis, bit for bit; of a longer
//    one, the presses of the last window are derived with that window's statistics.
// (docs/stiffness.md, "Online (live) analysis", has the measured differences.)
//
// Not thread-safe (one owner, e.g. the live analysis thread); no Qt, no devices.

#include <stiffness/analysis.h>
#include <stiffness/palpation_log.h>
#include <stiffness/press_segmentation.h>

#include <core/result.h>

#include <opencv2/core.hpp>

#include <cstddef>
#include <deque>
#include <string>
#include <vector>

namespace palpation::stiffness {

struct OnlinePalpationOptions {
  AnalysisOptions analysis;           // same meaning as offline
  LogPreparationOptions preparation;  // position-gap bridging as prepare_log (min_samples does not apply)
  // Force history the baseline / noise estimate uses, and the longest the buffer of rows goes
  // back (bounded memory: rate * this rows).
  double statistics_window_s = 60.0;
  double min_statistics_s = 1.0;      // no contact detection before this much force history
  // When a press is first checked for being final: this long after its contact ended (the tared
  // force fell below the release level) without the force rising above the contact threshold
  // again. 0.2 s = merge_gap_s + post_release_s: after merge_gap_s (0.15) no later contact can
  // be merged into it, and its stored window ends post_release_s (0.05) after the release,
  // which the release walk to the onset level puts a few samples after the contact end (the
  // 0.05 s the merge test leaves over covers the window). The local-polynomial smoothing needs
  // nothing more: it uses only the stored window, so its half-window delays nothing. The check
  // itself is exact, so a smaller value cannot change a result, it only costs retries (every
  // 0.05 s until the press is final); a larger one only delays the point. Measured: a point is
  // out at most 0.202 s after its release (1-sample appends; add the append period of the live
  // loop, and up to max_position_gap_s when the rows wait on a position gap).
  double settle_s = 0.2;
};

// The incremental analysis. Typical use: append() the rows of each 30 ms tick, redraw when it
// returns > 0, finish() at stop, reset() on "Reset map".
//
// Cost (thread CPU time, RelWithDebInfo, 1 kHz, 60 s of history; tests/bench/
// bench_online_palpation, docs/stiffness.md): an append that finalises a press takes ~2.4 ms
// median at 11-20 points, ~3.4 ms at 21-30 and ~8 ms at 71-80: force statistics over the
// history ~1.2 ms, the new press's segmentation and fits ~1 ms, regrouping (the contrast test's
// nulls grow by one draw per sample) ~0.1 ms, and the regions, whose kernel field grows with
// the number of points. An append that finalises nothing: a few microseconds. finish() derives
// the retained window again: about one offline analysis of it.
//
// A press longer than the retained window (a contact held for more than statistics_window_s
// without a finalised press before it) is capped: the buffer never holds more than
// statistics_window_s, so the press loses its start and, when it ends, is finalised from the
// samples still held, flagged truncated (rejected, not grouped), like a press cut by the start
// of a log. (Such a hold also pulls the windowed baseline towards its force; presses in the
// first seconds after it are then found late, with the next finalisation.)
class OnlinePalpation {
 public:
  // image_size: the image the map is drawn on (analyze_palpation's); an empty size gives points
  // and grouping but no regions (create() refuses it).
  explicit OnlinePalpation(cv::Size image_size, OnlinePalpationOptions options = {});
  // The same with the arguments checked: a non-empty image, statistics_window_s >
  // min_statistics_s >= 0, settle_s >= 0, max_position_gap_s >= 0.
  static Result<OnlinePalpation> create(cv::Size image_size, OnlinePalpationOptions options = {});

  // Rows in time order: time_s, force_n (NaN = invalid sample), tool_mm and image_px (NaN where
  // the tracker had no position). Applies prepare_log's rules incrementally (non-finite time or
  // force dropped; position gaps <= max_position_gap_s bridged by linear interpolation in time,
  // longer gaps dropped, each of the two position tracks on its own; rows with time not after
  // the previous row dropped: prepare_log would sort them in, a live stream does not go back),
  // then detects presses. Columns of unequal length (a caller's bug) are used up to the
  // shortest and a warning says so. Returns the number of presses finalised by these rows
  // (0 most of the time).
  int append(const PalpationLog& rows);

  // End of stream (stop / end of recording): rows still waiting for a position are dropped (no
  // later position can bridge them), the presses whose segmentation started within the retained
  // history are derived again with its statistics (see above), and every press still open is
  // finalised as the offline analysis would see it at the end of the log (one still in contact
  // is flagged truncated, not grouped). Returns the number of points it finalised or derived
  // again (the points from the first one derived again to the end; 0: the analysis did not
  // change, > 0: redraw). Derived again, a point may move by the live differences above, and
  // rarely a marginal contact the earlier statistics judged differently appears or goes.
  // Rows appended afterwards start a new stream whose points join the same map; the points of
  // this one are not derived again.
  int finish();

  // Every point so far + grouping + regions, like analyze_palpation's (segmentation.presses
  // holds the presses with their scalars only: the per-sample curves live once, in
  // points[i].press; segmentation's statistics are the latest used).
  const PalpationAnalysis& analysis() const { return analysis_; }
  // Force above the contact threshold now (hysteresis down to the release level, for the GUI;
  // false during the first min_statistics_s).
  bool in_contact() const { return in_contact_; }
  double latest_time_s() const { return latest_time_s_; }  // time of the last row taken in (NaN before any)
  // Rows held (the buffer plus rows waiting for a position): bounded by
  // rate * (statistics_window_s + max_position_gap_s), whatever the length of the stream.
  std::size_t retained_samples() const { return rows_.size() + waiting_.size(); }
  void reset();  // "Reset map": forget points and history (options and image size kept)

 private:
  struct Row {
    double time_s, force_n;
    cv::Point3d tool_mm;
    cv::Point2d image_px;
  };
  enum class Track : unsigned char { Missing, Ok, Dropped };  // a row's position, per track
  struct WaitingRow {
    Row row;
    Track tool, image;
  };
  template <typename P>
  struct Anchor {  // last row with a valid position of one track
    bool valid = false;
    double time_s = 0.0;
    P value{};
  };

  struct PointOrigin {
    std::size_t anchor;    // stream row where the segmentation that found the point could start
    bool anchor_at_rest;   // ... right after a press's stored window (PressLimits::rest_before_log)
    std::string warning;   // point_warning, empty if none
  };

  void accept_row(const Row& row, bool tool_ok, bool image_ok);  // position bridging
  void release_waiting_rows();
  void add_prepared_row(const Row& row);  // buffer, running detector, trigger
  void refresh_statistics(double now_s);
  int finalise_presses(bool end_of_stream);
  PalpationLog segment_buffer() const;
  void update_analysis();  // warnings in offline order, then grouping and regions

  cv::Size image_size_;
  OnlinePalpationOptions options_;  // analysis options resolved (resolved_options)

  // Preparation.
  double last_time_s_ = 0.0;         // time of the last row not dropped for its time (-inf after reset)
  double latest_time_s_ = 0.0;
  std::deque<WaitingRow> waiting_;   // rows whose position gap is not decided yet, in order
  Anchor<cv::Point3d> tool_anchor_;
  Anchor<cv::Point2d> image_anchor_;

  // Prepared rows of the last statistics_window_s; rows_[k] is stream row rows_base_ + k.
  std::deque<Row> rows_;
  std::size_t rows_base_ = 0;
  std::size_t segment_start_ = 0;    // stream row where the next press may start
  bool segment_start_at_rest_ = false;  // ... right after a finalised press's stored window
  double stream_start_s_ = 0.0;      // first prepared row (NaN before any)

  // Running detector on the latest statistics: a cheap trigger for finalise_presses, which
  // decides on fresh statistics.
  ForceStatistics stats_;
  bool have_stats_ = false;
  double stats_time_s_ = 0.0;
  bool in_contact_ = false;
  bool candidate_ = false;           // a contact (or near one) since the last finalisation attempt
  bool awaiting_release_ = false;    // ... and its force has not fallen below the release level yet
  double quiet_since_s_ = 0.0;       // when it did
  double next_attempt_s_ = 0.0;      // retry time while a press is not final yet

  PalpationAnalysis analysis_;
  std::vector<PointOrigin> origins_;  // per point
  std::size_t frozen_points_ = 0;     // points of an earlier stream (before the last finish): never derived again
  std::vector<std::string> notes_;    // warnings that are no point's (unequal columns)
  std::string no_presses_note_;       // finish() without any press: the offline warning
};

}  // namespace palpation::stiffness
