#include "stiffness/online_palpation.h"

#include <core/numbers.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

namespace palpation::stiffness {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using numbers::kNaN;

// Between finalisations the trigger's statistics are refreshed this often: they only decide
// when to look, so they may be a few seconds old (each refresh is a pass over the history).
constexpr double kStatisticsRefreshS = 5.0;
// A press that was not final yet is looked at again after this much stream time.
constexpr double kRetryS = 0.05;
// The trigger also opens a candidate when the force rises above this fraction of the contact
// threshold, so that a contact only the fresh statistics put above the threshold is still
// looked at; 4.8 sigma of noise at the default contact_sigma, which noise alone practically
// never reaches.
constexpr double kCandidateFraction = 0.8;
// Its settle clock starts at the first dip below the release level + this many sigma: in the
// slow, noisy end of an unloading the first dip below the release level itself moves by
// several samples with a slightly different level (the trigger's statistics are older than
// those finalise_presses uses); starting a little early costs at most a retry.
constexpr double kQuietMarginSigma = 1.0;

using numbers::finite_point;

}  // namespace

OnlinePalpation::OnlinePalpation(cv::Size image_size, OnlinePalpationOptions options)
    : image_size_(image_size), options_(std::move(options)) {
  options_.analysis = resolved_options(options_.analysis);
  options_.statistics_window_s = std::max(options_.statistics_window_s, options_.min_statistics_s);
  reset();
}

Result<OnlinePalpation> OnlinePalpation::create(cv::Size image_size, OnlinePalpationOptions options) {
  if (image_size.width <= 0 || image_size.height <= 0)
    return Result<OnlinePalpation>::failure("image size " + std::to_string(image_size.width) + "x" +
                                            std::to_string(image_size.height) + " is empty");
  if (!(options.min_statistics_s >= 0) || !(options.statistics_window_s > options.min_statistics_s))
    return Result<OnlinePalpation>::failure("statistics_window_s must be longer than min_statistics_s >= 0");
  if (!(options.settle_s >= 0)) return Result<OnlinePalpation>::failure("settle_s must be >= 0");
  if (!(options.preparation.max_position_gap_s >= 0))
    return Result<OnlinePalpation>::failure("max_position_gap_s must be >= 0");
  return OnlinePalpation(image_size, std::move(options));
}

void OnlinePalpation::reset() {
  last_time_s_ = -kInf;
  latest_time_s_ = kNaN;
  waiting_.clear();
  tool_anchor_ = {};
  image_anchor_ = {};
  rows_.clear();
  rows_base_ = 0;
  segment_start_ = 0;
  segment_start_at_rest_ = false;  // a contact at the first row began before the stream: truncated
  stream_start_s_ = kNaN;
  stats_ = {};
  have_stats_ = false;
  stats_time_s_ = -kInf;
  in_contact_ = false;
  candidate_ = false;
  awaiting_release_ = false;
  quiet_since_s_ = -kInf;
  next_attempt_s_ = -kInf;
  origins_.clear();
  frozen_points_ = 0;
  notes_.clear();
  no_presses_note_.clear();
  analysis_ = PalpationAnalysis{};
  update_analysis();
}

int OnlinePalpation::append(const PalpationLog& rows) {
  const std::size_t n = std::min({rows.time_s.size(), rows.force_n.size(), rows.tool_mm.size(), rows.image_px.size()});
  const std::size_t longest = std::max({rows.time_s.size(), rows.force_n.size(), rows.tool_mm.size(), rows.image_px.size()});
  if (longest != n) {
    notes_.push_back("append: columns of unequal length, " + std::to_string(longest - n) +
                     " rows beyond the shortest ignored");
    update_analysis();
  }
  const std::size_t before = analysis_.points.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double t = rows.time_s[i];
    // prepare_log drops non-finite times, then duplicates (keeping the first, whatever its
    // force), then non-finite forces: the same order here.
    if (!std::isfinite(t) || !(t > last_time_s_)) continue;
    last_time_s_ = t;
    latest_time_s_ = t;
    if (!std::isfinite(rows.force_n[i])) continue;
    accept_row({t, rows.force_n[i], rows.tool_mm[i], rows.image_px[i]}, finite_point(rows.tool_mm[i]),
               finite_point(rows.image_px[i]));
  }
  return static_cast<int>(analysis_.points.size() - before);
}

// prepare_log's bridging, one row at a time and per track: a missing position is interpolated
// when the next valid one comes within max_position_gap_s of the previous valid one, and is lost
// as soon as the gap is longer (then no later position can bridge it).
void OnlinePalpation::accept_row(const Row& row, bool tool_ok, bool image_ok) {
  const double max_gap_s = options_.preparation.max_position_gap_s;
  auto track = [&](auto& anchor, auto value, bool ok, auto member, auto state) {
    if (ok) {
      const bool bridge = anchor.valid && row.time_s - anchor.time_s <= max_gap_s;
      for (auto& w : waiting_) {
        Track& s = w.*state;
        if (s != Track::Missing) continue;
        if (bridge) {
          const double a = (w.row.time_s - anchor.time_s) / (row.time_s - anchor.time_s);
          w.row.*member = anchor.value + (value - anchor.value) * a;
          s = Track::Ok;
        } else {
          s = Track::Dropped;
        }
      }
      anchor.valid = true;
      anchor.time_s = row.time_s;
      anchor.value = value;
      return Track::Ok;
    }
    if (anchor.valid && row.time_s - anchor.time_s <= max_gap_s) return Track::Missing;
    for (auto& w : waiting_)
      if (w.*state == Track::Missing) w.*state = Track::Dropped;
    return Track::Dropped;
  };
  WaitingRow w{row, Track::Ok, Track::Ok};
  w.tool = track(tool_anchor_, row.tool_mm, tool_ok, &Row::tool_mm, &WaitingRow::tool);
  w.image = track(image_anchor_, row.image_px, image_ok, &Row::image_px, &WaitingRow::image);
  waiting_.push_back(w);
  release_waiting_rows();
}

void OnlinePalpation::release_waiting_rows() {
  while (!waiting_.empty()) {
    const WaitingRow& w = waiting_.front();
    const bool dropped = w.tool == Track::Dropped || w.image == Track::Dropped;
    if (!dropped && (w.tool != Track::Ok || w.image != Track::Ok)) break;  // still waiting, keep the order
    const Row row = w.row;
    waiting_.pop_front();
    if (!dropped) add_prepared_row(row);
  }
}

void OnlinePalpation::refresh_statistics(double now_s) {
  std::vector<double> force(rows_.size());
  for (std::size_t i = 0; i < rows_.size(); ++i) force[i] = rows_[i].force_n;
  stats_ = force_statistics(force, options_.analysis.segmentation);
  have_stats_ = true;
  stats_time_s_ = now_s;
}

void OnlinePalpation::add_prepared_row(const Row& row) {
  rows_.push_back(row);
  if (std::isnan(stream_start_s_)) stream_start_s_ = row.time_s;
  // Bounded memory: the history never reaches further back than the statistics window. A press
  // cut by it loses its start and comes out truncated.
  while (row.time_s - rows_.front().time_s > options_.statistics_window_s) {
    rows_.pop_front();
    ++rows_base_;
  }
  if (segment_start_ < rows_base_) {
    segment_start_ = rows_base_;
    segment_start_at_rest_ = false;
  }
  if (row.time_s - stream_start_s_ < options_.min_statistics_s) return;
  if (!have_stats_) {
    refresh_statistics(row.time_s);
    candidate_ = true;  // anything pressed before detection started is looked at now
  } else if (row.time_s - stats_time_s_ >= kStatisticsRefreshS) {
    refresh_statistics(row.time_s);
  }

  const double tared = row.force_n - stats_.baseline_n;
  if (in_contact_ ? tared < stats_.release_level_n : tared > stats_.contact_threshold_n) in_contact_ = !in_contact_;
  // The settle clock restarts only when the force rises above the contact threshold again (a
  // contact that may merge); the lower candidate level opens a candidate, it does not keep
  // restarting the clock in a slow unloading tail that hovers there in the noise.
  if (tared > stats_.contact_threshold_n || (!candidate_ && tared > kCandidateFraction * stats_.contact_threshold_n)) {
    candidate_ = true;
    awaiting_release_ = true;
  } else if (awaiting_release_ && tared < stats_.release_level_n + kQuietMarginSigma * stats_.noise_sigma_n) {
    awaiting_release_ = false;
    quiet_since_s_ = row.time_s;
  }
  if (candidate_ && !awaiting_release_ && row.time_s - quiet_since_s_ >= options_.settle_s &&
      row.time_s >= next_attempt_s_)
    finalise_presses(false);
}

PalpationLog OnlinePalpation::segment_buffer() const {
  PalpationLog log;
  const std::size_t from = segment_start_ - rows_base_;
  const std::size_t n = rows_.size() - from;
  log.time_s.reserve(n);
  log.force_n.reserve(n);
  log.tool_mm.reserve(n);
  log.image_px.reserve(n);
  for (std::size_t k = from; k < rows_.size(); ++k) {
    log.time_s.push_back(rows_[k].time_s);
    log.force_n.push_back(rows_[k].force_n);
    log.tool_mm.push_back(rows_[k].tool_mm);
    log.image_px.push_back(rows_[k].image_px);
  }
  return log;
}

// Segments the buffer since the last finalised press with fresh statistics and finalises the
// presses, in order, that no later sample can change. Returns how many.
int OnlinePalpation::finalise_presses(bool end_of_stream) {
  candidate_ = false;
  next_attempt_s_ = -kInf;
  if (rows_.size() < 3) return 0;
  const double now_s = rows_.back().time_s;
  refresh_statistics(now_s);
  analysis_.segmentation.noise_sigma_n = stats_.noise_sigma_n;
  analysis_.segmentation.baseline_n = stats_.baseline_n;
  analysis_.segmentation.contact_threshold_n = stats_.contact_threshold_n;
  const SegmentationOptions& so = options_.analysis.segmentation;
  const PalpationLog log = segment_buffer();
  const std::size_t n = log.size();
  if (n < 3) {
    candidate_ = !end_of_stream;
    return 0;
  }
  const auto contacts = find_contacts(log.time_s, log.force_n, stats_, so);
  // A contact not seen yet can begin no earlier than the run above the release level that the
  // buffer ends with (its start walks back only over such samples); `open` = buffer end if none.
  std::size_t open = n;
  while (open > 0 && log.force_n[open - 1] - stats_.baseline_n > stats_.release_level_n) --open;

  int finalised = 0;
  std::size_t first = 0;
  bool pending = false;
  for (std::size_t ci = 0; ci < contacts.size(); ++ci) {
    const Contact& c = contacts[ci];
    const bool last = ci + 1 == contacts.size();
    const std::size_t next_begin = !last ? contacts[ci + 1].begin : (end_of_stream ? n : open);
    if (!end_of_stream) {
      if (c.end >= n) { pending = true; break; }  // still in contact
      // A later contact would begin at `open` or after; closer than merge_gap_s it would merge.
      if (last && log.time_s[std::min(open, n - 1)] - log.time_s[c.end - 1] < so.merge_gap_s) { pending = true; break; }
    }
    BuiltPress built = build_press(log, c, {first, next_begin, segment_start_at_rest_}, stats_, so);
    // The release walk or the stored window ran into `open`: later samples may extend them.
    if (!end_of_stream && last && built.window_end >= open) { pending = true; break; }
    if (!analysis_.segmentation.presses.empty() && is_retouch(built.event, analysis_.segmentation.presses.back(), so)) {
      first = built.window_end;  // consumed: the next press's tare window starts after it
      continue;
    }
    built.event.index = static_cast<int>(analysis_.points.size()) + 1;
    PointAnalysis point = analyze_press(built.event, options_.analysis);
    // Where this press's segmentation started, so that finish() can derive it again.
    origins_.push_back({segment_start_ + first, first > 0 || segment_start_at_rest_,
                        point_warning(built.event, point, options_.analysis.feature)});
    // The point carries the press's curves (for the fits, the plot, the report); the
    // segmentation's copy keeps only its scalars, so a long session does not hold every
    // curve twice (about 0.2 MB per press at 1 kHz).
    analysis_.segmentation.presses.push_back(press_without_curves(built.event));
    analysis_.points.push_back(std::move(point));
    first = built.window_end;
    ++finalised;
  }
  if (first > 0) {  // presses finalised or re-touches consumed
    segment_start_ += first;
    segment_start_at_rest_ = true;
  }
  if (finalised > 0) {
    no_presses_note_.clear();  // finish() said there were none; a stream appended after it has some
    if (!end_of_stream) update_analysis();  // finish() does it once for all
  }
  if (pending) {
    candidate_ = true;
    next_attempt_s_ = now_s + kRetryS;
  }
  return finalised;
}

void OnlinePalpation::update_analysis() {
  auto& w = analysis_.warnings;
  w.clear();
  for (const auto& o : origins_)
    if (!o.warning.empty()) w.push_back(o.warning);
  if (!no_presses_note_.empty()) w.push_back(no_presses_note_);
  w.insert(w.end(), notes_.begin(), notes_.end());
  group_and_map_points(analysis_, image_size_, options_.analysis);
}

int OnlinePalpation::finish() {
  for (auto& w : waiting_) {  // no later position: the gaps they wait on are never bridged
    if (w.tool == Track::Missing) w.tool = Track::Dropped;
    if (w.image == Track::Missing) w.image = Track::Dropped;
  }
  release_waiting_rows();
  // Derive again, with the statistics of the whole history now held, every press whose
  // segmentation started inside it: a stream no longer than the window then ends exactly as
  // the offline analysis of the whole log.
  std::size_t k = frozen_points_;
  while (k < origins_.size() && origins_[k].anchor < rows_base_) ++k;
  if (k < origins_.size()) {
    segment_start_ = origins_[k].anchor;
    segment_start_at_rest_ = origins_[k].anchor_at_rest;
    analysis_.points.resize(k);
    analysis_.segmentation.presses.resize(k);
    origins_.resize(k);
  }
  finalise_presses(true);
  if (analysis_.points.empty())
    no_presses_note_ = rows_.size() < 3 ? std::string("no presses found: log too short")
                                        : "no presses found: force never rose " +
                                              std::to_string(stats_.contact_threshold_n) + " N above the tare";
  update_analysis();
  // The next rows are a new stream: nothing of this one is derived again or starts a press.
  frozen_points_ = analysis_.points.size();
  segment_start_ = rows_base_ + rows_.size();
  segment_start_at_rest_ = false;
  candidate_ = false;
  awaiting_release_ = false;
  in_contact_ = false;
  return static_cast<int>(analysis_.points.size() - std::min(k, analysis_.points.size()));
}

}  // namespace palpation::stiffness
