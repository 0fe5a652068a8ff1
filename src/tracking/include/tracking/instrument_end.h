#pragma once
// Where an instrument ends inside a patch. A needle driver's jaw is serrated: its texture
// repeats along the jaw, so a template matched a serration or two along it scores nearly as
// well as at the true place. The jaw's end (its outline against the tissue) does not repeat;
// it fixes the place along the jaw (ToolTipTracker's jaw-end check, docs/tracking.md).

#include <opencv2/core.hpp>

#include <optional>

namespace palpation::tracking {

// mask: CV_32F soft instrument mask in [0, 1] (pixels > 0.5 are the instrument). The extreme
// of the instrument's pixels along their principal axis that lies at least margin_px inside
// the patch: the end of the instrument, whose other end runs off the patch. nullopt when
// fewer than 20 pixels are the instrument, or when neither or both extremes lie inside
// (an instrument crossing the whole patch, or wholly inside it: no end to tell apart).
std::optional<cv::Point2d> instrument_end_in_mask(const cv::Mat& mask, double margin_px);

}  // namespace palpation::tracking
