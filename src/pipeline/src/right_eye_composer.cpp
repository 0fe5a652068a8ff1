#include "pipeline/right_eye_composer.h"

#include "pipeline/track_csv.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <string>

namespace palpation::pipeline {

namespace {

const cv::Scalar kOk(60, 220, 60), kReacquired(0, 200, 255), kLost(40, 40, 255), kIdle(200, 200, 200);

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale, const cv::Scalar& colour, int thick = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), thick + 2, cv::LINE_AA);
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv::LINE_AA);
}

}  // namespace

void RightEyeComposer::set_map(const stiffness::StiffnessMap& left_map, double mean_disparity_px, std::int64_t key) {
  if (key == key_ && map_) return;
  key_ = key;
  map_ = left_map;
  disparity_px_ = mean_disparity_px;
  moved_.reset();
}

void RightEyeComposer::set_moved_map(const stiffness::StiffnessMap& left_map, double mean_disparity_px,
                                     const stiffness::StiffnessMap& moved, std::int64_t key) {
  if (key == key_ && map_) return;
  set_map(left_map, mean_disparity_px, key);
  moved_ = moved;
  moved_size_ = moved.image_size;
}

void RightEyeComposer::clear_map() {
  map_.reset();
  moved_.reset();
  key_ = -1;
}

stiffness::StiffnessMap move_map_to_right(const stiffness::StiffnessMap& left, double d, cv::Size size) {
  if (!std::isfinite(d)) d = 0.0;  // unknown disparity: unmoved
  // warp_stiffness_map works in map.image_size pixels; scale to the frame first if they differ.
  const double sx = static_cast<double>(size.width) / std::max(1, left.image_size.width);
  const double sy = static_cast<double>(size.height) / std::max(1, left.image_size.height);
  const cv::Matx33d h(sx, 0, -d * sx, 0, sy, 0, 0, 0, 1);
  // warp_stiffness_map copies the map shallowly and warps into the copy's fields, i.e. into
  // the source's buffers when the sizes agree: private copies keep the published map intact.
  stiffness::StiffnessMap source = left;
  source.stiffness_index = source.stiffness_index.clone();
  source.palpated_mask = source.palpated_mask.clone();
  return stiffness::warp_stiffness_map(source, h, size);
}

const stiffness::StiffnessMap* RightEyeComposer::right_map(cv::Size size) {
  if (!map_) return nullptr;
  if (!moved_ || moved_size_ != size) {
    moved_ = move_map_to_right(*map_, disparity_px_, size);
    moved_size_ = size;
  }
  return &*moved_;
}

void draw_tool_marker(cv::Mat& bgr, cv::Point2d tip, const ToolView& tool) {
  if (tool.state == ToolState::idle) return;
  if (tool.state == ToolState::lost || !std::isfinite(tip.x) || !std::isfinite(tip.y)) {
    text(bgr, std::string("TOOL LOST (") + tracking::to_string(tool.reason) + ")", {12, bgr.rows - 40}, 0.7, kLost, 2);
    return;
  }
  const cv::Scalar c = tool.state == ToolState::ok ? kOk : kReacquired;
  const float side = static_cast<float>(tool.box_side_px > 0 ? tool.box_side_px : 64.0);
  const cv::RotatedRect box(cv::Point2f(static_cast<float>(tip.x), static_cast<float>(tip.y)), cv::Size2f(side, side),
                            static_cast<float>(tool.rotation_deg));
  cv::Point2f corners[4];
  box.points(corners);
  for (int i = 0; i < 4; ++i)
    cv::line(bgr, corners[i], corners[(i + 1) % 4], c, 1, cv::LINE_AA);
  const cv::Point p(static_cast<int>(std::lround(tip.x)), static_cast<int>(std::lround(tip.y)));
  cv::drawMarker(bgr, p, c, cv::MARKER_CROSS, 14, 2, cv::LINE_AA);
  if (tool.state == ToolState::reacquired) text(bgr, "REACQUIRED", {p.x + 10, p.y - 10}, 0.5, kReacquired, 1);
}

void RightEyeComposer::draw_map(cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) return;
  if (const auto* m = right_map(bgr.size())) stiffness::draw_stiffness_overlay(bgr, *m);
}

void RightEyeComposer::draw(cv::Mat& bgr, const ToolView& tool, const std::optional<hal::ForceSample>& force,
                            const RightEyeCueOptions& cue, bool rectified) {
  if (bgr.empty() || bgr.type() != CV_8UC3) return;
  draw_map(bgr);
  if (rectified) draw_tool_marker(bgr, tool.right_px, tool);
  stiffness::ForceCueOptions fc;
  fc.tolerance_n = cue.tolerance_n;
  fc.safety_max_n = cue.safety_max_n;
  const bool valid = force.has_value() && force->force_valid && std::isfinite(force->f_n);
  stiffness::draw_force_cue(bgr, valid ? force->f_n : 0.0, cue.target_n, valid, fc);
  if (valid && std::isfinite(tool.depth_mm))
    text(bgr, "depth " + format_fixed(tool.depth_mm, 1) + " mm", {274, 32}, 0.55, cv::Scalar(255, 255, 255), 1);
}

}  // namespace palpation::pipeline
