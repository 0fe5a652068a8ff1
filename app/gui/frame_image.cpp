#include "gui/frame_image.h"

#include <opencv2/imgproc.hpp>

namespace palpation::gui {

// Converted straight into a Format_RGB32 QImage (OpenCV's BGRA byte order on little-endian
// machines), the format the raster paint engine blits without a further conversion per paint.
QImage to_qimage(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U) return {};
  int code = -1;
  switch (image.channels()) {
    case 3: code = cv::COLOR_BGR2BGRA; break;
    case 1: code = cv::COLOR_GRAY2BGRA; break;
    case 4: break;
    default: return {};
  }
  QImage out(image.cols, image.rows, QImage::Format_RGB32);
  cv::Mat target(image.rows, image.cols, CV_8UC4, out.bits(), static_cast<std::size_t>(out.bytesPerLine()));
  if (code < 0) {
    image.copyTo(target);
  } else {
    cv::cvtColor(image, target, code);
  }
  return out;
}

}  // namespace palpation::gui
