#pragma once
// Loading a session folder for the stiffness analysis, shared by `palpation analyze --session`
// and the workstation's palpation panel (docs/stiffness.md, docs/gui.md): force.csv joined
// (force_track_join.h) with the tool positions of track.csv (palpation track, palpation live)
// or truth_tool.csv (simulated).

#include <core/result.h>
#include <stiffness/analysis.h>
#include <stiffness/palpation_log.h>

#include <opencv2/core.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace palpation::pipeline {

// Force samples take a tool position only between track rows at most this far apart (the
// live pipeline joins with the same value, so live and offline analyses agree).
constexpr double kMaxTrackGapS = 0.2;

struct SessionInput {
  stiffness::PalpationLog log;
  cv::Mat first_left;                // canvas for the map, BGR (empty if the video cannot be read)
  std::vector<std::string> notes;    // where the positions came from, session reader warnings
  std::vector<double> track_time_s;  // the tool track's rows ...
  std::vector<double> disparity_px;  // ... and its stereo disparity (xl - xr), NaN where unknown
};

// Reads the session folder `dir`; errors name the folder and what is missing.
Result<SessionInput> input_from_session(const std::string& dir);

// Blank canvas covering every tool position (when no image is given).
cv::Mat blank_canvas(const stiffness::PalpationLog& log);

// Mean disparity (px) of the track at the palpated points' contact times; NaN if unknown.
double mean_press_disparity_px(const stiffness::PalpationAnalysis& analysis, const SessionInput& input);

struct SessionAnalysis {
  stiffness::PalpationAnalysis analysis;
  cv::Mat image;                      // the left image the map coordinates refer to
  std::vector<std::string> warnings;  // input notes + log repairs (analysis.warnings separately)
  double mean_disparity_px = std::nan("");
};

// input_from_session + prepare_log + analyze_palpation on the first left frame (or a blank
// canvas): exactly what `palpation analyze --session DIR` computes before writing files.
Result<SessionAnalysis> analyze_session(const std::string& dir, const stiffness::AnalysisOptions& options);

}  // namespace palpation::pipeline
