#pragma once
// A palpation log: one time base carrying the contact force and the tool tip (3-D, camera
// frame, mm) and its image position. Whatever the source (LOG.csv, a session joined with
// a tracker), the analysis sees only this plain struct of equally long vectors.

#include <core/result.h>

#include <opencv2/core.hpp>

#include <iosfwd>
#include <string>
#include <vector>

namespace palpation::stiffness {

struct PalpationLog {
  std::vector<double> time_s;
  std::vector<double> force_n;
  std::vector<cv::Point3d> tool_mm;   // tool tip, camera frame
  std::vector<cv::Point2d> image_px;  // tool tip in the image the map is drawn on
  std::size_t size() const { return time_s.size(); }
};

struct LogPreparationOptions {
  // Gaps in the tool position up to this long are bridged by linear interpolation in time
  // (positions sampled slower than the force, or a few lost tracker frames); longer gaps
  // drop the rows, so no invented position is ever analysed.
  double max_position_gap_s = 0.25;
  // A log shorter than this after cleaning cannot hold a press.
  std::size_t min_samples = 10;
};

// A log made fit for analysis, with a one-line note per repair that was needed.
struct PreparedLog {
  PalpationLog log;
  std::vector<std::string> warnings;
};

// Sorts by time (warning), drops duplicate timestamps (keeps the first, warning), drops rows
// whose time or force is not finite (warning), bridges short position gaps (warning).
// Fails with a one-line message when nothing analysable is left.
Result<PreparedLog> prepare_log(const PalpationLog& raw, const LogPreparationOptions& options = {});

// Reads LOG.csv: a header naming at least time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px
// (any order, extra columns ignored). Empty, "nan" or unparsable numeric fields become NaN
// (prepare_log decides what to do with them); a missing column or a short row is an error.
Result<PalpationLog> read_palpation_log_csv(std::istream& in, const std::string& name = "LOG.csv");
Result<PalpationLog> read_palpation_log_csv_file(const std::string& path);

inline constexpr const char* kPalpationLogCsvHeader = "time_s,force_N,tool_x_mm,tool_y_mm,tool_z_mm,u_px,v_px";

// Writes the same format (used by tests and the simulator to produce logs, and by the live
// pipeline to keep what its online analysis read).
void write_palpation_log_csv(std::ostream& out, const PalpationLog& log);
// The rows only (no header), in the classic locale: for a log written as it grows.
void write_palpation_log_rows(std::ostream& out, const PalpationLog& log);

}  // namespace palpation::stiffness
