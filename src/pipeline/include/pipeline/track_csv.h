#pragma once
// track.csv, the tool track as `palpation track` writes it and `palpation live`, the
// workstation's --live-out and `palpation analyze --session` read it (docs/tracking.md):
//   frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status
// Numbers are written with std::to_chars (never the process locale); rows whose status is
// not ok leave their numbers empty, so a lost track is never a number.

#include <core/numbers.h>
#include <tracking/tool_tip_tracker.h>

#include <cstdint>
#include <string>

namespace palpation::pipeline {

inline constexpr const char* kTrackCsvHeader =
    "frame,time_s,xl,yl,xr,yr,disparity,X,Y,Z,scale,rotation_deg,score,status";

// One row (without the newline). `frame` is the input frame index (palpation track) or the
// left camera's frame counter (live).
std::string track_csv_row(std::int64_t frame, double time_s, const tracking::TrackSample& sample);

// Fixed-point text of v with `digits` decimals, '.' whatever the locale; "" when not finite.
using numbers::format_fixed;

}  // namespace palpation::pipeline
