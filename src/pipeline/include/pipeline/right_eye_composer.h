#pragma once
// The surgeon's right-eye frame (thesis 2.6, fig. 2.28): on the (rectified) right frame the
// stiffness map moved from the left image by the mean disparity of the presses
// ([1 0 -d; 0 1 0; 0 0 1]: exact for a rectified pair and a fronto-parallel surface), the tool
// marker with its tracking status, and the live force with the target band and the safety
// maximum. A lost track or an invalid force is written on the image, never drawn as live.
// Plain OpenCV; the moved map is cached per map and frame size, so a frame costs the drawing.
// The main window's right view draws its map with one of these too (draw_map).

#include <hal/types.h>
#include <stiffness/overlay.h>

#include "pipeline/live_pipeline.h"

#include <opencv2/core.hpp>

#include <cstdint>
#include <optional>

namespace palpation::pipeline {

struct RightEyeCueOptions {
  double target_n = 8.0;
  double tolerance_n = 1.0;
  double safety_max_n = 12.0;
};

class RightEyeComposer {
 public:
  // `key` identifies the map's content: the move is recomputed only when it changes.
  void set_map(const stiffness::StiffnessMap& left_map, double mean_disparity_px, std::int64_t key);
  // The same with the move already made (the live snapshot's right_map): used as it is for
  // frames of its size, so neither the worker nor the GUI warps it again.
  void set_moved_map(const stiffness::StiffnessMap& left_map, double mean_disparity_px,
                     const stiffness::StiffnessMap& moved, std::int64_t key);
  void clear_map();
  bool has_map() const { return map_.has_value(); }
  // The map only (the main window's right view: the force panel is beside it).
  void draw_map(cv::Mat& right_bgr);
  // right_bgr: CV_8UC3. `rectified` false: the tool (in rectified coordinates) is not drawn.
  void draw(cv::Mat& right_bgr, const ToolView& tool, const std::optional<hal::ForceSample>& force,
            const RightEyeCueOptions& cue, bool rectified);

 private:
  const stiffness::StiffnessMap* right_map(cv::Size size);
  std::optional<stiffness::StiffnessMap> map_;
  double disparity_px_ = 0.0;  // NaN: unknown
  std::int64_t key_ = -1;
  std::optional<stiffness::StiffnessMap> moved_;
  cv::Size moved_size_;
};

// The left-image map as the right frame of `size` sees it: shifted by -d (NaN: unmoved),
// scaled when the frame is not the map's image size. The source map is not altered.
stiffness::StiffnessMap move_map_to_right(const stiffness::StiffnessMap& left, double mean_disparity_px, cv::Size size);

// The tool marker on one view: the template box (rotated, at its scale) and the tip cross,
// green when ok, amber when reacquired; while lost, "TOOL LOST (reason)" in red instead.
void draw_tool_marker(cv::Mat& bgr, cv::Point2d tip_px, const ToolView& tool);

}  // namespace palpation::pipeline
