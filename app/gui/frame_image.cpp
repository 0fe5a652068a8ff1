#include "gui/frame_image.h"

namespace palpation::gui {

QImage to_qimage(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U) return {};
  const auto w = image.cols, h = image.rows;
  const auto stride = static_cast<int>(image.step);
  switch (image.channels()) {
    case 3: return QImage(image.data, w, h, stride, QImage::Format_BGR888).copy();
    case 1: return QImage(image.data, w, h, stride, QImage::Format_Grayscale8).copy();
    case 4: return QImage(image.data, w, h, stride, QImage::Format_ARGB32).copy();
    default: return {};
  }
}

}  // namespace palpation::gui
