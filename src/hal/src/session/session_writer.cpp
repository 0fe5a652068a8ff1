#include <hal/session/session_writer.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <future>
#include <system_error>
#include <unistd.h>

namespace palpation::hal::session {

namespace fs = std::filesystem;

Status write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::failure(tmp + ": " + std::strerror(errno));
  std::size_t done = 0;
  while (done < text.size()) {
    ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      std::string why = std::strerror(errno);
      ::close(fd);
      return Status::failure(tmp + ": write failed: " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) return Status::failure(tmp + ": " + std::strerror(errno));
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return Status::failure(path + ": rename failed: " + std::strerror(errno));
  return Status::success();
}

Status write_session_metadata(const std::string& dir, const SessionMetadata& meta) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::failure(dir + ": not a session folder (no such folder)");
  return write_file_atomically((fs::path(dir) / kSessionJson).string(), json::dump(to_json(meta), 2));
}

namespace {

// An append-only text file written in whole lines, so a kill never leaves half a row
// behind except when the kernel write itself is cut (the reader drops a partial last line).
class LineFile {
 public:
  Status open(const std::string& path, const std::string& header) {
    path_ = path;
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) return Status::failure(path + ": " + std::strerror(errno));
    pending_ = header + "\n";
    return flush();
  }
  ~LineFile() {
    if (fd_ >= 0) {
      (void)flush();
      ::close(fd_);
    }
  }
  void append(const std::string& line) {
    pending_ += line;
    pending_ += '\n';
  }
  std::size_t pending_bytes() const { return pending_.size(); }
  Status flush() {
    std::size_t done = 0;
    while (done < pending_.size()) {
      ssize_t n = ::write(fd_, pending_.data() + done, pending_.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return Status::failure(path_ + ": write failed: " + std::strerror(errno));
      done += static_cast<std::size_t>(n);
    }
    pending_.clear();
    return Status::success();
  }
  Status close() {
    Status s = flush();
    if (fd_ >= 0 && ::close(fd_) != 0 && s.ok()) s = Status::failure(path_ + ": " + std::strerror(errno));
    fd_ = -1;
    return s;
  }

 private:
  std::string path_;
  int fd_ = -1;
  std::string pending_;
};

// One eye's video as consecutive closed Matroska segments of `frames_per_segment` frames.
class SegmentedVideoWriter {
 public:
  SegmentedVideoWriter(std::string dir, SourceId eye, VideoLayout layout)
      : dir_(std::move(dir)), eye_(eye), layout_(std::move(layout)) {}

  Status write(const cv::Mat& image) {
    if (image.empty()) return Status::failure(std::string(to_string(eye_)) + " frame is empty");
    if (image.cols != layout_.width || image.rows != layout_.height)
      return Status::failure(std::string(to_string(eye_)) + " frame is " + std::to_string(image.cols) + "x" +
                             std::to_string(image.rows) + ", session is " + std::to_string(layout_.width) + "x" +
                             std::to_string(layout_.height));
    if (image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3))
      return Status::failure(std::string(to_string(eye_)) + " frame must be 8-bit grey or BGR");
    const cv::Mat* src = &image;
    if (layout_.color && image.channels() == 1) {
      cv::cvtColor(image, converted_, cv::COLOR_GRAY2BGR);
      src = &converted_;
    } else if (!layout_.color && image.channels() == 3) {
      cv::cvtColor(image, converted_, cv::COLOR_BGR2GRAY);
      src = &converted_;
    }
    try {
      if (in_segment_ == layout_.frames_per_segment) {
        writer_.release();  // closes the segment: it is now complete on disk
        ++segment_;
        in_segment_ = 0;
      }
      if (in_segment_ == 0) {
        const std::string& c = layout_.codec;
        std::string path = (fs::path(dir_) / segment_file_name(eye_, segment_)).string();
        if (!writer_.open(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(c[0], c[1], c[2], c[3]), fps_,
                          cv::Size(layout_.width, layout_.height), layout_.color))
          return Status::failure(path + ": cannot open a " + c + " video writer (OpenCV FFmpeg backend)");
      }
      writer_.write(*src);
    } catch (const cv::Exception& e) {
      return Status::failure(std::string(to_string(eye_)) + " video: " + e.what());
    }
    ++in_segment_;
    return Status::success();
  }

  void set_fps(double fps) { fps_ = fps; }
  void close() { writer_.release(); }

 private:
  std::string dir_;
  SourceId eye_;
  VideoLayout layout_;
  double fps_ = 30.0;
  cv::VideoWriter writer_;
  int segment_ = 0;
  int in_segment_ = 0;
  cv::Mat converted_;
};

}  // namespace

struct SessionWriter::Impl {
  std::string dir;
  SessionWriterOptions options;
  SessionMetadata meta;
  std::shared_ptr<const Clock> clock;
  LineFile frames_csv;
  LineFile force_csv;
  std::unique_ptr<SegmentedVideoWriter> left;
  std::unique_ptr<SegmentedVideoWriter> right;
  double last_flush_s = 0.0;
  double last_checkpoint_s = 0.0;
  std::int64_t last_left_index = -1;
  std::int64_t last_right_index = -1;
  bool closed = false;
  std::string failed;  // first write error; the session stops growing after it

  Status write_json() { return write_file_atomically((fs::path(dir) / kSessionJson).string(), json::dump(to_json(meta), 2)); }

  Status maybe_flush() {
    const double now = clock->now_s();
    // Also flush on size so a burst of 1 kHz samples never sits in memory for long.
    if (now - last_flush_s >= options.flush_interval_s || force_csv.pending_bytes() > (1u << 20)) {
      last_flush_s = now;
      if (Status s = frames_csv.flush(); !s) return s;
      if (Status s = force_csv.flush(); !s) return s;
    }
    if (now - last_checkpoint_s >= options.checkpoint_interval_s) {
      last_checkpoint_s = now;
      return write_json();
    }
    return Status::success();
  }

  Status fail(Status s) {
    if (!s && failed.empty()) failed = s.error();
    return s;
  }
};

SessionWriter::SessionWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

SessionWriter::~SessionWriter() {
  if (impl_ && !impl_->closed) {
    impl_->left->close();
    impl_->right->close();
    (void)impl_->frames_csv.close();
    (void)impl_->force_csv.close();
    (void)impl_->write_json();  // counts as far as written; still "complete": false
  }
}

Result<std::unique_ptr<SessionWriter>> SessionWriter::create(const std::string& dir, SessionWriterOptions options,
                                                             std::shared_ptr<const Clock> clock) {
  using R = Result<std::unique_ptr<SessionWriter>>;
  const VideoLayout& v = options.metadata.video;
  if (v.width < 1 || v.height < 1) return R::failure("session writer: video width/height must be positive");
  if (v.frames_per_segment < 1) return R::failure("session writer: frames_per_segment must be >= 1");
  if (v.codec.size() != 4) return R::failure("session writer: codec must be a FourCC, got '" + v.codec + "'");
  if (!(options.metadata.fps > 0.0)) return R::failure("session writer: fps must be positive");

  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) return R::failure(dir + ": exists and is not a folder");
    if (!fs::is_empty(dir, ec)) return R::failure(dir + ": folder is not empty");
  } else if (!fs::create_directories(dir, ec) || ec) {
    return R::failure(dir + ": cannot create folder (" + ec.message() + ")");
  }

  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  impl->clock = clock ? std::move(clock) : std::make_shared<MonotonicClock>();
  impl->meta = options.metadata;
  impl->meta.format_version = kFormatVersion;
  impl->meta.complete = false;
  impl->meta.frames = impl->meta.force_samples = impl->meta.dropped_left = impl->meta.dropped_right = 0;
  if (impl->meta.created_utc.empty()) impl->meta.created_utc = utc_now_iso8601();
  impl->meta.calibration_file = options.calibration_yaml.empty() ? "" : kCalibrationYaml;
  impl->options = std::move(options);
  impl->last_flush_s = impl->last_checkpoint_s = impl->clock->now_s();

  const fs::path root(dir);
  if (!impl->options.calibration_yaml.empty())
    if (Status s = write_file_atomically((root / kCalibrationYaml).string(), impl->options.calibration_yaml); !s)
      return R::failure(s.error());
  if (Status s = impl->frames_csv.open((root / kFramesCsv).string(), kFramesCsvHeader); !s) return R::failure(s.error());
  if (Status s = impl->force_csv.open((root / kForceCsv).string(), kForceCsvHeader); !s) return R::failure(s.error());
  impl->left = std::make_unique<SegmentedVideoWriter>(dir, SourceId::Left, impl->meta.video);
  impl->right = std::make_unique<SegmentedVideoWriter>(dir, SourceId::Right, impl->meta.video);
  impl->left->set_fps(impl->meta.fps);
  impl->right->set_fps(impl->meta.fps);
  if (Status s = impl->write_json(); !s) return R::failure(s.error());
  return std::unique_ptr<SessionWriter>(new SessionWriter(std::move(impl)));
}

Status SessionWriter::write_pair(const StereoPair& pair) {
  Impl& m = *impl_;
  if (m.closed) return Status::failure("session writer: already closed");
  if (!m.failed.empty()) return Status::failure(m.failed);

  Status left_status, right_status;
  std::future<Status> right_job;
  if (m.options.parallel_encode) {
    try {
      right_job = std::async(std::launch::async, [&] { return m.right->write(pair.right.image); });
    } catch (const std::system_error&) {  // no thread available: encode serially
    }
  }
  if (right_job.valid()) {
    left_status = m.left->write(pair.left.image);
    right_status = right_job.get();
  } else {
    left_status = m.left->write(pair.left.image);
    right_status = m.right->write(pair.right.image);
  }
  if (!left_status) return m.fail(left_status);
  if (!right_status) return m.fail(right_status);

  // Dropped frames are gaps in the grabbers' own frame counters.
  auto count_drops = [](std::int64_t index, std::int64_t& last, std::int64_t& dropped) {
    if (index >= 0 && last >= 0 && index > last + 1) dropped += index - last - 1;
    if (index >= 0) last = index;
  };
  count_drops(pair.left.index, m.last_left_index, m.meta.dropped_left);
  count_drops(pair.right.index, m.last_right_index, m.meta.dropped_right);

  FrameRecord r;
  r.frame = pair.index >= 0 ? pair.index : m.meta.frames;
  r.t_left_s = pair.left.time_s;
  r.t_right_s = pair.right.time_s;
  if (pair.force) r.force_serial = pair.force->serial;
  m.frames_csv.append(frames_csv_row(r));
  ++m.meta.frames;
  return m.fail(m.maybe_flush());
}

Status SessionWriter::write_force(const std::vector<ForceSample>& samples) {
  Impl& m = *impl_;
  if (m.closed) return Status::failure("session writer: already closed");
  if (!m.failed.empty()) return Status::failure(m.failed);
  for (const auto& s : samples) m.force_csv.append(force_csv_row(s));
  m.meta.force_samples += static_cast<std::int64_t>(samples.size());
  return m.fail(m.maybe_flush());
}

Status SessionWriter::flush() {
  Impl& m = *impl_;
  if (m.closed) return Status::failure("session writer: already closed");
  m.last_flush_s = m.last_checkpoint_s = m.clock->now_s();
  if (Status s = m.frames_csv.flush(); !s) return m.fail(s);
  if (Status s = m.force_csv.flush(); !s) return m.fail(s);
  return m.fail(m.write_json());
}

void SessionWriter::add_template(const TemplateAnnotation& t) { impl_->meta.templates.push_back(t); }
void SessionWriter::add_palpated_point(const PalpatedPointAnnotation& p) { impl_->meta.palpated_points.push_back(p); }

Status SessionWriter::close() {
  Impl& m = *impl_;
  if (m.closed) return Status::failure("session writer: already closed");
  m.closed = true;
  m.left->close();
  m.right->close();
  Status a = m.frames_csv.close();
  Status b = m.force_csv.close();
  if (!a) return a;
  if (!b) return b;
  // A session whose writes failed stays "complete": false: it is missing data.
  m.meta.complete = m.failed.empty();
  if (Status s = m.write_json(); !s) return s;
  if (!m.failed.empty()) return Status::failure(m.failed);
  return Status::success();
}

const std::string& SessionWriter::dir() const { return impl_->dir; }
const SessionMetadata& SessionWriter::metadata() const { return impl_->meta; }

}  // namespace palpation::hal::session
