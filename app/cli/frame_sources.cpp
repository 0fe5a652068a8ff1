#include "cli/frame_sources.h"

#include <tracking/calibration_images.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <cmath>
#include <fstream>

namespace palpation::cli {
namespace {

class ImageListSource final : public FrameSource {
 public:
  ImageListSource(std::vector<std::string> files, double fps) : files_(std::move(files)), fps_(fps) {}
  bool next(cv::Mat& image, double& time_s, std::string& error) override {
    if (index_ >= files_.size()) return false;
    image = cv::imread(files_[index_], cv::IMREAD_UNCHANGED);
    if (image.empty()) {
      error = files_[index_] + ": cannot read image";
      return false;
    }
    time_s = static_cast<double>(index_) / fps_;
    ++index_;
    return true;
  }

 private:
  std::vector<std::string> files_;
  double fps_;
  std::size_t index_ = 0;
};

class VideoSource final : public FrameSource {
 public:
  VideoSource(cv::VideoCapture cap, double fps) : cap_(std::move(cap)), fps_(fps) {}
  bool next(cv::Mat& image, double& time_s, std::string&) override {
    if (!cap_.read(image) || image.empty()) return false;
    time_s = static_cast<double>(index_++) / fps_;
    return true;
  }

 private:
  cv::VideoCapture cap_;
  double fps_;
  long long index_ = 0;
};

class SessionSource final : public FrameSource {
 public:
  SessionSource(std::shared_ptr<const hal::session::SessionReader> s, hal::SourceId eye)
      : session_(s), reader_(s, eye), eye_(eye) {}
  bool next(cv::Mat& image, double& time_s, std::string& error) override {
    const auto& frames = session_->frames();
    if (position_ >= static_cast<std::int64_t>(frames.size())) return false;
    auto r = reader_.read(position_);
    if (!r.ok()) {
      error = r.error();
      return false;
    }
    image = *r;
    const auto& f = frames[static_cast<std::size_t>(position_)];
    time_s = eye_ == hal::SourceId::Right ? f.t_right_s : f.t_left_s;
    ++position_;
    return true;
  }

 private:
  std::shared_ptr<const hal::session::SessionReader> session_;
  hal::session::SessionVideoReader reader_;
  hal::SourceId eye_;
  std::int64_t position_ = 0;
};

bool is_pattern(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

}  // namespace

std::unique_ptr<FrameSource> session_eye_source(std::shared_ptr<const hal::session::SessionReader> session,
                                                hal::SourceId eye) {
  return std::make_unique<SessionSource>(std::move(session), eye);
}

Result<OpenedFrameSource> open_frame_source(const std::string& option, const std::string& spec, double fps,
                                            bool fps_given) {
  using R = Result<OpenedFrameSource>;
  if (is_pattern(spec)) {
    auto files = tracking::expand_glob(spec);
    if (!files.ok()) return R::failure("--" + option + ": " + files.error());
    return OpenedFrameSource{std::make_unique<ImageListSource>(std::move(*files), fps), fps};
  }
  std::ifstream probe(spec);
  if (!probe) return R::failure("--" + option + ": " + spec + ": no such file");
  cv::VideoCapture cap(spec);
  if (!cap.isOpened()) return R::failure("--" + option + ": " + spec + ": not a readable video");
  double video_fps = cap.get(cv::CAP_PROP_FPS);
  if (fps_given || !(video_fps > 0.0) || !std::isfinite(video_fps)) video_fps = fps;
  return OpenedFrameSource{std::make_unique<VideoSource>(std::move(cap), video_fps), video_fps};
}

void to_grey(const cv::Mat& in, cv::Mat& out) {
  if (in.channels() == 3)
    cv::cvtColor(in, out, cv::COLOR_BGR2GRAY);
  else if (in.channels() == 4)
    cv::cvtColor(in, out, cv::COLOR_BGRA2GRAY);
  else if (in.depth() != CV_8U)
    in.convertTo(out, CV_8U, in.depth() == CV_16U ? 1.0 / 256.0 : 1.0);
  else
    out = in;
}

}  // namespace palpation::cli
