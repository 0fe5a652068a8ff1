#pragma once
// cv::Mat (BGR or grey, 8 bit) -> QImage (deep copy, so the Mat may be reused at once).

#include <QImage>
#include <opencv2/core.hpp>

namespace palpation::gui {

QImage to_qimage(const cv::Mat& image);

}  // namespace palpation::gui
