#pragma once
// The image streams that `palpation track` and `palpation surface` read: a recorded session's
// eye, a video file, or a quoted glob of images (natural order), each frame with its time.

#include <core/result.h>
#include <hal/session/session_reader.h>
#include <hal/types.h>

#include <opencv2/core.hpp>

#include <memory>
#include <string>

namespace palpation::cli {

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Next image (any type) and its time; false at the end. Errors go to `error`.
  virtual bool next(cv::Mat& image, double& time_s, std::string& error) = 0;
};

// One eye of a recorded session, at its recorded times.
std::unique_ptr<FrameSource> session_eye_source(std::shared_ptr<const hal::session::SessionReader> session,
                                                hal::SourceId eye);

// `spec` is a glob (images at k / fps) or a video file (at k / its own rate, or fps when
// fps_given or when it reports none). Errors name the option: "--left: x.mkv: no such file".
struct OpenedFrameSource {
  std::unique_ptr<FrameSource> source;
  double fps = 0.0;  // the rate its times are on
};
Result<OpenedFrameSource> open_frame_source(const std::string& option, const std::string& spec, double fps,
                                            bool fps_given);

// Any image as 8-bit grey (colour converted, 16-bit scaled down).
void to_grey(const cv::Mat& in, cv::Mat& out);

}  // namespace palpation::cli
