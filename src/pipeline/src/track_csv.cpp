#include "pipeline/track_csv.h"

#include <charconv>
#include <cmath>

namespace palpation::pipeline {

std::string track_csv_row(std::int64_t frame, double time_s, const tracking::TrackSample& s) {
  std::string row = std::to_string(frame) + "," + format_fixed(time_s, 6);
  if (s.status == tracking::TrackStatus::ok) {
    for (const auto& [v, d] : {std::pair<double, int>{s.left_px.x, 4}, {s.left_px.y, 4}, {s.right_px.x, 4},
                               {s.right_px.y, 4}, {s.disparity_px, 4}, {s.position.x, 5}, {s.position.y, 5},
                               {s.position.z, 5}, {s.scale, 5}, {s.rotation_deg, 3}, {s.score, 4}})
      row += "," + format_fixed(v, d);
  } else {
    row += ",,,,,,,,,,,";
  }
  row += ",";
  row += tracking::to_string(s.status);
  return row;
}

}  // namespace palpation::pipeline
