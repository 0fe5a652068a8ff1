#include <hal/session/session_reader.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

namespace palpation::hal::session {

namespace fs = std::filesystem;

namespace {

// Reads a CSV with a fixed header. A line that does not parse is an error, except the
// very last one when it is cut short (no trailing newline) or fails: the tail of a killed
// recording. Returns the number of such dropped tail lines in `dropped_tail`.
template <typename Row, typename ParseFn>
Status read_csv(const fs::path& path, const char* header, ParseFn parse, std::vector<Row>& rows, int& dropped_tail) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::failure(path.filename().string() + ": missing or unreadable");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  dropped_tail = 0;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    const bool complete_line = nl != std::string::npos;
    std::string line = text.substr(pos, complete_line ? nl - pos : std::string::npos);
    pos = complete_line ? nl + 1 : text.size();
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1) {
      if (line != header)
        return Status::failure(path.filename().string() + ": header is '" + line + "', expected '" + header + "'");
      continue;
    }
    if (line.empty() && complete_line) continue;
    auto row = parse(line);
    const bool last = pos >= text.size();
    if (!complete_line || (!row && last)) {
      ++dropped_tail;  // cut short by a kill
      continue;
    }
    if (!row) return Status::failure(row.error() + " (line " + std::to_string(line_no) + ")");
    rows.push_back(std::move(*row));
  }
  if (line_no == 0) return Status::failure(path.filename().string() + ": empty file (no header)");
  return Status::success();
}

// Decodable frames of one segment (the last one may be cut short).
std::int64_t count_decodable_frames(const std::string& path) {
  cv::VideoCapture cap;
  try {
    if (!cap.open(path, cv::CAP_FFMPEG)) return 0;
    std::int64_t n = 0;
    while (cap.grab()) ++n;
    return n;
  } catch (const cv::Exception&) {
    return 0;
  }
}

}  // namespace

Result<std::shared_ptr<const SessionReader>> SessionReader::open(const std::string& dir) {
  using R = Result<std::shared_ptr<const SessionReader>>;
  const fs::path root(dir);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return R::failure(dir + ": not a session folder (no such folder)");
  std::ifstream jin(root / kSessionJson, std::ios::binary);
  if (!jin) return R::failure(dir + ": not a session folder (no session.json)");
  std::stringstream jbuf;
  jbuf << jin.rdbuf();
  auto doc = json::parse(jbuf.str());
  if (!doc) return R::failure("session.json: " + doc.error());
  auto meta = metadata_from_json(*doc);
  if (!meta) return R::failure(meta.error());

  auto reader = std::shared_ptr<SessionReader>(new SessionReader());
  SessionReader& r = *reader;
  r.dir_ = dir;
  r.meta_ = std::move(*meta);
  r.truncated_ = !r.meta_.complete;
  if (r.truncated_) r.warnings_.push_back("session.json: recording did not end cleanly (complete is not true)");

  int dropped_frames_tail = 0, dropped_force_tail = 0;
  std::vector<FrameRecord> rows;
  if (Status s = read_csv(root / kFramesCsv, kFramesCsvHeader, parse_frames_csv_row, rows, dropped_frames_tail); !s)
    return R::failure(s.error());
  if (Status s = read_csv(root / kForceCsv, kForceCsvHeader, parse_force_csv_row, r.force_, dropped_force_tail); !s)
    return R::failure(s.error());
  if (dropped_frames_tail || dropped_force_tail) {
    r.truncated_ = true;
    r.warnings_.push_back("dropped a partial last line (frames.csv: " + std::to_string(dropped_frames_tail) +
                          ", force.csv: " + std::to_string(dropped_force_tail) + ")");
  }

  // Segments 0..S-2 were closed before S-1 was opened, so they hold N frames each; only
  // the last one needs decoding to count.
  const std::int64_t n = r.meta_.video.frames_per_segment;
  for (SourceId eye : {SourceId::Left, SourceId::Right}) {
    int segments = 0;
    while (fs::exists(root / segment_file_name(eye, segments), ec)) ++segments;
    std::int64_t frames = 0;
    const std::int64_t full = static_cast<std::int64_t>(std::max(segments - 1, 0)) * n;
    if (segments > 0 && r.meta_.complete && r.meta_.frames > full && r.meta_.frames <= full + n)
      frames = r.meta_.frames;  // cleanly closed and consistent: no need to decode the last segment
    else if (segments > 0)
      frames = full + count_decodable_frames(reader->segment_path(eye, segments - 1));
    (eye == SourceId::Left ? r.video_left_ : r.video_right_) = frames;
  }
  const std::int64_t replayable =
      std::min<std::int64_t>(static_cast<std::int64_t>(rows.size()), std::min(r.video_left_, r.video_right_));
  if (replayable < static_cast<std::int64_t>(rows.size())) {
    r.truncated_ = true;
    r.warnings_.push_back("frames.csv: " + std::to_string(rows.size() - static_cast<std::size_t>(replayable)) +
                          " rows without video in both eyes (not replayable)");
    rows.resize(static_cast<std::size_t>(replayable));
  }
  if (r.video_left_ > replayable || r.video_right_ > replayable)
    r.warnings_.push_back("video holds frames beyond frames.csv (left " + std::to_string(r.video_left_) + ", right " +
                          std::to_string(r.video_right_) + ", rows " + std::to_string(replayable) + ")");
  if (r.meta_.complete && (r.meta_.frames != replayable ||
                           r.meta_.force_samples != static_cast<std::int64_t>(r.force_.size()))) {
    r.truncated_ = true;
    r.warnings_.push_back("session.json counts (" + std::to_string(r.meta_.frames) + " frames, " +
                          std::to_string(r.meta_.force_samples) + " force samples) disagree with the files");
  }
  r.frames_ = std::move(rows);
  return R(std::shared_ptr<const SessionReader>(reader));
}

SessionSummary SessionReader::summary() const {
  SessionSummary s;
  s.frames = static_cast<std::int64_t>(frames_.size());
  s.force_samples = static_cast<std::int64_t>(force_.size());
  s.fps = meta_.fps;
  s.force_rate_hz = meta_.force_rate_hz;
  s.dropped_left = meta_.dropped_left;
  s.dropped_right = meta_.dropped_right;
  s.truncated = truncated_;
  if (!frames_.empty()) s.duration_s = frames_.back().time_s() - frames_.front().time_s() + 1.0 / meta_.fps;
  else if (force_.size() > 1) s.duration_s = force_.back().time_s - force_.front().time_s;
  s.measured_force_rate_hz = std::numeric_limits<double>::quiet_NaN();
  if (force_.size() > 1) {
    const double span = force_.back().time_s - force_.front().time_s;
    if (span > 0) s.measured_force_rate_hz = static_cast<double>(force_.size() - 1) / span;
  }
  return s;
}

std::string SessionReader::calibration_path() const {
  if (meta_.calibration_file.empty()) return "";
  return (fs::path(dir_) / meta_.calibration_file).string();
}

std::string SessionReader::segment_path(SourceId eye, int segment) const {
  return (fs::path(dir_) / segment_file_name(eye, segment)).string();
}

SessionVideoReader::SessionVideoReader(std::shared_ptr<const SessionReader> session, SourceId eye)
    : session_(std::move(session)), eye_(eye) {}

Status SessionVideoReader::open_segment(int segment) {
  cap_.release();
  segment_ = -1;
  const std::string path = session_->segment_path(eye_, segment);
  try {
    if (!cap_.open(path, cv::CAP_FFMPEG)) return Status::failure(path + ": cannot open video segment");
  } catch (const cv::Exception& e) {
    return Status::failure(path + ": " + e.what());
  }
  segment_ = segment;
  next_in_segment_ = 0;
  return Status::success();
}

Result<cv::Mat> SessionVideoReader::read(std::int64_t position) {
  using R = Result<cv::Mat>;
  const auto count = static_cast<std::int64_t>(session_->frames().size());
  if (position < 0 || position >= count)
    return R::failure("video position " + std::to_string(position) + " outside 0.." + std::to_string(count - 1));
  const std::int64_t n = session_->metadata().video.frames_per_segment;
  const int segment = static_cast<int>(position / n);
  const std::int64_t inside = position % n;
  if (segment != segment_ || inside < next_in_segment_) {
    if (Status s = open_segment(segment); !s) return R::failure(s.error());
  }
  try {
    while (next_in_segment_ < inside) {  // skip forward
      if (!cap_.grab()) return R::failure(session_->segment_path(eye_, segment) + ": ends before frame " +
                                          std::to_string(inside));
      ++next_in_segment_;
    }
    if (!cap_.read(decoded_)) {
      segment_ = -1;
      return R::failure(session_->segment_path(eye_, segment) + ": cannot decode frame " + std::to_string(inside));
    }
  } catch (const cv::Exception& e) {
    segment_ = -1;
    return R::failure(std::string("video decode: ") + e.what());
  }
  ++next_in_segment_;
  cv::Mat out;
  if (!session_->metadata().video.color && decoded_.channels() == 3) cv::cvtColor(decoded_, out, cv::COLOR_BGR2GRAY);
  else out = decoded_.clone();
  return out;
}

}  // namespace palpation::hal::session
