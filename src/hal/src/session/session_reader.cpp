#include <hal/session/session_reader.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <system_error>

namespace palpation::hal::session {

namespace fs = std::filesystem;

namespace {

enum class FileRead { Ok, Missing, Unreadable };

FileRead read_whole_file(const fs::path& path, std::string& text) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return FileRead::Missing;
  std::ifstream in(path, std::ios::binary);
  if (!in || fs::is_directory(path, ec)) return FileRead::Unreadable;
  std::stringstream buf;
  buf << in.rdbuf();
  if (in.bad()) return FileRead::Unreadable;
  text = buf.str();
  return FileRead::Ok;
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

// An EBML variable-length integer at `p` (n bytes available): its length, or 0 if invalid.
// `keep_marker` for element IDs (which keep their length bit), else the value bits only;
// `all_ones` tells a size of "unknown" (every value bit set).
int read_vint(const unsigned char* p, std::size_t n, bool keep_marker, std::uint64_t& value, bool& all_ones) {
  if (n == 0 || p[0] == 0) return 0;
  int len = 1;
  while (!(p[0] & (0x80 >> (len - 1)))) ++len;
  if (static_cast<std::size_t>(len) > n) return 0;
  const unsigned first_mask = 0xFFu >> len;
  value = keep_marker ? p[0] : (p[0] & first_mask);
  all_ones = (p[0] & first_mask) == first_mask;
  for (int i = 1; i < len; ++i) {
    value = (value << 8) | p[i];
    all_ones = all_ones && p[i] == 0xFF;
  }
  return len;
}

// Cheap structural check of a closed Matroska segment file (reads its first bytes only):
// the EBML header, then the Segment element whose size FFmpeg fills in when it closes the
// file, so a file shorter than that size was cut. "" when it looks whole.
std::string matroska_problem(const fs::path& path) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return "unreadable";
  if (size == 0) return "empty file";
  unsigned char buf[256] = {};
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(buf), sizeof buf);
  const std::size_t got = static_cast<std::size_t>(in.gcount());
  std::uint64_t id = 0, len = 0;
  bool unknown = false;
  int a = read_vint(buf, got, true, id, unknown);
  if (a == 0 || id != 0x1A45DFA3) return "not a Matroska file";
  int b = read_vint(buf + a, got - static_cast<std::size_t>(a), false, len, unknown);
  if (b == 0 || unknown || len > got) return "bad Matroska header";
  const std::size_t seg = static_cast<std::size_t>(a + b) + static_cast<std::size_t>(len);
  if (seg >= got) return size <= seg ? "truncated (" + std::to_string(size) + " bytes)" : "bad Matroska header";
  int c = read_vint(buf + seg, got - seg, true, id, unknown);
  if (c == 0 || id != 0x18538067) return "no Matroska segment after the header";
  int d = read_vint(buf + seg + c, got - seg - static_cast<std::size_t>(c), false, len, unknown);
  if (d == 0) return "bad Matroska segment size";
  if (unknown) return "not closed (segment size unknown)";
  const std::uint64_t expected = seg + static_cast<std::uint64_t>(c + d) + len;
  if (size < expected) return "truncated (" + std::to_string(size) + " of " + std::to_string(expected) + " bytes)";
  return "";
}

// The segment numbers of one eye present in the folder (file names as segment_file_name).
std::set<int> present_segments(const fs::path& root, SourceId eye) {
  std::set<int> out;
  const std::string prefix = eye == SourceId::Right ? "right_" : "left_";
  std::error_code ec;
  for (fs::directory_iterator it(root, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() < prefix.size() + 9 || name.compare(0, prefix.size(), prefix) != 0) continue;
    if (name.compare(name.size() - 4, 4, ".mkv") != 0) continue;
    int number = 0;
    const char* first = name.data() + prefix.size();
    const char* last = name.data() + name.size() - 4;
    auto r = std::from_chars(first, last, number);
    if (r.ec != std::errc() || r.ptr != last || number < 0) continue;
    if (segment_file_name(eye, number) == name) out.insert(number);
  }
  return out;
}

struct EyeVideo {
  std::int64_t frames = 0;  // usable from position 0 on
  std::string damage;       // "left_00001.mkv: missing", ... ("" = none)
};

// Segments 0..S-2 were closed before S-1 was opened, so they hold N frames each: they get
// the cheap structural check, and only the last one is decoded to count (a killed
// recording), so `info` stays fast on long sessions. The first missing or damaged segment
// ends the usable video; a damaged (cut) one still gives its decodable frames.
EyeVideo scan_eye(const SessionReader& r, const fs::path& root, SourceId eye) {
  const SessionMetadata& meta = r.metadata();
  const std::int64_t n = meta.video.frames_per_segment;
  const bool matroska = meta.video.container == "matroska";
  const std::set<int> present = present_segments(root, eye);
  EyeVideo out;
  if (present.empty()) {
    if (meta.complete && meta.frames > 0) out.damage = segment_file_name(eye, 0) + ": missing";
    return out;
  }
  const int last = *present.rbegin();
  for (int s = 0; s <= last; ++s) {
    const std::string name = segment_file_name(eye, s);
    if (!present.count(s)) {
      out.damage = name + ": missing (" + std::to_string(present.size()) + " other " + to_string(eye) +
                   " segments, up to " + segment_file_name(eye, last) + ")";
      return out;
    }
    const std::string path = r.segment_path(eye, s);
    if (s == last && !meta.complete) {  // the segment being written when the recording stopped
      out.frames += count_decodable_frames(path);
      return out;
    }
    const std::string problem = matroska ? matroska_problem(root / name) : std::string();
    if (!problem.empty()) {
      const std::int64_t good =
          problem.rfind("truncated", 0) == 0 ? std::min(n, count_decodable_frames(path)) : std::int64_t{0};
      out.frames += good;
      out.damage = name + ": damaged, " + problem + ", " + std::to_string(good) + " of its frames decodable";
      return out;
    }
    if (s < last) {
      out.frames += n;
    } else if (meta.frames > out.frames && meta.frames <= out.frames + n) {
      out.frames = meta.frames;  // cleanly closed and consistent: no need to decode the last segment
    } else {
      out.frames += count_decodable_frames(path);
    }
  }
  // A cleanly closed session that lacks its last segment(s).
  if (meta.complete && out.frames < meta.frames && out.frames % n == 0 && out.frames / n == last + 1)
    out.damage = segment_file_name(eye, last + 1) + ": missing";
  return out;
}

}  // namespace

Status SessionReader::index_force_csv(const fs::path& force_path, int& dropped_tail) {
  std::error_code ec;
  const bool force_present = fs::exists(force_path, ec);
  const std::uintmax_t force_size = force_present ? fs::file_size(force_path, ec) : 0;
  if (force_present && (ec || fs::is_directory(force_path, ec)))
    return Status::failure(std::string(kForceCsv) + ": cannot read " + force_path.string());
  if (!force_present || force_size == 0) {
    truncated_ = true;
    warnings_.push_back(std::string(kForceCsv) + ": missing or empty; the session is read without force samples");
    return Status::success();
  }
  std::ifstream in(force_path, std::ios::binary);
  if (!in) return Status::failure(std::string(kForceCsv) + ": cannot read " + force_path.string());
  std::vector<ForceBlock>& blocks = force_blocks_;
  bool have_previous = false;
  std::uint64_t previous_serial = 0;
  auto scan = scan_force_csv(in, [&](const ForceSample& s, std::uint64_t offset, std::size_t line) {
    if (blocks.empty() || blocks.back().rows == kForceBlockRows) {
      ForceBlock b;
      b.offset = offset;
      b.first_row = force_count_;
      b.first_line = line;
      b.first_time_s = s.time_s;
      b.first_serial = s.serial;
      blocks.push_back(b);
    }
    ForceBlock& b = blocks.back();
    ++b.rows;
    b.last_time_s = s.time_s;
    b.last_serial = s.serial;
    if (have_previous && s.serial <= previous_serial) force_serials_increasing_ = false;
    have_previous = true;
    previous_serial = s.serial;
    ++force_count_;
  });
  if (!scan) return Status::failure(scan.error());
  for (std::size_t i = 0; i < blocks.size(); ++i)
    blocks[i].bytes = (i + 1 < blocks.size() ? blocks[i + 1].offset : scan->end_offset) - blocks[i].offset;
  if (!blocks.empty()) {
    force_first_time_s_ = blocks.front().first_time_s;
    force_last_time_s_ = blocks.back().last_time_s;
  }
  dropped_tail = scan->dropped_tail;
  return Status::success();
}

Status SessionReader::keep_replayable_pairs(const fs::path& root, std::vector<FrameRecord>& rows) {
  const EyeVideo left = scan_eye(*this, root, SourceId::Left);
  const EyeVideo right = scan_eye(*this, root, SourceId::Right);
  video_left_ = left.frames;
  video_right_ = right.frames;
  const std::int64_t replayable =
      std::min<std::int64_t>(static_cast<std::int64_t>(rows.size()), std::min(video_left_, video_right_));
  for (const EyeVideo* e : {&left, &right}) {
    if (e->damage.empty()) continue;
    // Damage (not a recording cut short) that leaves nothing to replay is an error.
    if (replayable == 0 && !rows.empty()) return Status::failure(e->damage + "; no stereo pair is replayable");
    truncated_ = true;
    warnings_.push_back(e->damage + "; replaying the first " + std::to_string(replayable) + " of " +
                        std::to_string(rows.size()) + " pairs");
  }
  if (replayable < static_cast<std::int64_t>(rows.size())) {
    truncated_ = true;
    warnings_.push_back("frames.csv: " + std::to_string(rows.size() - static_cast<std::size_t>(replayable)) +
                        " rows without video in both eyes (not replayable)");
    rows.resize(static_cast<std::size_t>(replayable));
  }
  if (video_left_ > replayable || video_right_ > replayable)
    warnings_.push_back("video holds frames beyond frames.csv (left " + std::to_string(video_left_) + ", right " +
                        std::to_string(video_right_) + ", rows " + std::to_string(replayable) + ")");
  if (meta_.complete && (meta_.frames != replayable || meta_.force_samples != force_count_)) {
    truncated_ = true;
    warnings_.push_back("session.json counts (" + std::to_string(meta_.frames) + " frames, " +
                        std::to_string(meta_.force_samples) + " force samples) disagree with the files");
  }
  return Status::success();
}

Result<std::shared_ptr<const SessionReader>> SessionReader::open(const std::string& dir) {
  using R = Result<std::shared_ptr<const SessionReader>>;
  const fs::path root(dir);
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return R::failure(dir + ": not a session folder (no such folder)");
  std::string text;
  switch (read_whole_file(root / kSessionJson, text)) {
    case FileRead::Missing: return R::failure(dir + ": not a session folder (no session.json)");
    case FileRead::Unreadable: return R::failure(std::string(kSessionJson) + ": cannot read " + (root / kSessionJson).string());
    case FileRead::Ok: break;
  }
  auto meta = parse_session_json(text);
  if (!meta) return R::failure(meta.error());

  auto reader = std::shared_ptr<SessionReader>(new SessionReader());
  SessionReader& r = *reader;
  r.dir_ = dir;
  r.meta_ = std::move(*meta);
  r.truncated_ = !r.meta_.complete;
  if (r.truncated_) r.warnings_.push_back("session.json: recording did not end cleanly (complete is not true)");

  // frames.csv maps video positions to times: without it nothing can be replayed.
  switch (read_whole_file(root / kFramesCsv, text)) {
    case FileRead::Missing: return R::failure(std::string(kFramesCsv) + ": missing (" + (root / kFramesCsv).string() + ")");
    case FileRead::Unreadable: return R::failure(std::string(kFramesCsv) + ": cannot read " + (root / kFramesCsv).string());
    case FileRead::Ok: break;
  }
  auto frames = parse_frames_csv(text);
  if (!frames) return R::failure(frames.error());
  std::vector<FrameRecord> rows = std::move(frames->rows);

  // force.csv is independent of the video: a session without it still replays its video.
  // It is scanned once (validated, indexed by block), never held whole.
  int dropped_force_tail = 0;
  if (Status st = r.index_force_csv(root / kForceCsv, dropped_force_tail); !st) return R::failure(st.error());
  if (frames->dropped_tail || dropped_force_tail) {
    r.truncated_ = true;
    r.warnings_.push_back("dropped a partial last line (frames.csv: " + std::to_string(frames->dropped_tail) +
                          ", force.csv: " + std::to_string(dropped_force_tail) + ")");
  }

  if (Status st = r.keep_replayable_pairs(root, rows); !st) return R::failure(st.error());
  r.frames_ = std::move(rows);
  return R(std::shared_ptr<const SessionReader>(reader));
}

SessionSummary SessionReader::summary() const {
  SessionSummary s;
  s.frames = static_cast<std::int64_t>(frames_.size());
  s.force_samples = force_count_;
  s.fps = meta_.fps;
  s.force_rate_hz = meta_.force_rate_hz;
  s.dropped_left = meta_.dropped_left;
  s.dropped_right = meta_.dropped_right;
  s.truncated = truncated_;
  if (!frames_.empty()) s.duration_s = frames_.back().time_s() - frames_.front().time_s() + 1.0 / meta_.fps;
  else if (force_count_ > 1) s.duration_s = force_last_time_s_ - force_first_time_s_;
  s.measured_force_rate_hz = std::numeric_limits<double>::quiet_NaN();
  if (force_count_ > 1) {
    const double span = force_last_time_s_ - force_first_time_s_;
    if (span > 0) s.measured_force_rate_hz = static_cast<double>(force_count_ - 1) / span;
  }
  return s;
}

Result<std::vector<ForceSample>> SessionReader::load_force() const {
  std::vector<ForceSample> all;
  all.reserve(static_cast<std::size_t>(force_count_));
  // A cursor needs a shared_ptr to keep the reader alive; this one outlives the call anyway.
  ForceCursor cursor(std::shared_ptr<const SessionReader>(std::shared_ptr<const SessionReader>(), this));
  if (Status st = cursor.read_until(std::numeric_limits<double>::infinity(), all); !st)
    return Result<std::vector<ForceSample>>::failure(st.error());
  return all;
}

ForceCursor::ForceCursor(std::shared_ptr<const SessionReader> session) : session_(std::move(session)) {}

bool ForceCursor::at_end() const { return block_ >= session_->force_blocks().size(); }

Status ForceCursor::load(std::size_t block, std::vector<ForceSample>& rows) {
  const ForceBlock& b = session_->force_blocks()[block];
  const std::string path = (fs::path(session_->dir()) / kForceCsv).string();
  if (!in_.is_open()) {
    in_.open(path, std::ios::binary);
    if (!in_) return Status::failure(std::string(kForceCsv) + ": cannot reopen " + path);
  }
  in_.clear();
  in_.seekg(static_cast<std::streamoff>(b.offset));
  buffer_.resize(static_cast<std::size_t>(b.bytes));
  in_.read(buffer_.data(), static_cast<std::streamsize>(b.bytes));
  if (static_cast<std::uint64_t>(in_.gcount()) != b.bytes)
    return Status::failure(std::string(kForceCsv) + ": shorter than when the session was opened (changed since?)");
  rows.clear();
  rows.reserve(static_cast<std::size_t>(b.rows));
  std::size_t pos = 0;
  std::size_t line_no = b.first_line;
  std::string line;
  while (pos < buffer_.size()) {
    std::size_t nl = buffer_.find('\n', pos);
    if (nl == std::string::npos) nl = buffer_.size();
    line.assign(buffer_, pos, nl - pos);
    pos = nl + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!line.empty()) {
      auto row = parse_force_csv_row(line);
      if (!row) {
        std::string what = row.error();  // "force.csv: bad fx_n '...'"
        const std::string prefix = std::string(kForceCsv) + ": ";
        if (what.rfind(prefix, 0) == 0) what.erase(0, prefix.size());
        return Status::failure(std::string(kForceCsv) + " line " + std::to_string(line_no) + ": " + what +
                               " (changed since the session was opened?)");
      }
      rows.push_back(*row);
    }
    ++line_no;
  }
  if (static_cast<std::int64_t>(rows.size()) != b.rows)
    return Status::failure(std::string(kForceCsv) + ": block at line " + std::to_string(b.first_line) + " has " +
                           std::to_string(rows.size()) + " rows, " + std::to_string(b.rows) +
                           " when the session was opened (changed since?)");
  return Status::success();
}

Status ForceCursor::seek_after(double t_s) {
  const auto& blocks = session_->force_blocks();
  // The first block holding a sample later than t_s (times do not decrease down the file).
  auto it = std::partition_point(blocks.begin(), blocks.end(), [&](const ForceBlock& b) { return b.last_time_s <= t_s; });
  block_ = static_cast<std::size_t>(it - blocks.begin());
  rows_.clear();
  next_ = 0;
  if (at_end()) return Status::success();
  if (Status st = load(block_, rows_); !st) {
    block_ = blocks.size();
    return st;
  }
  next_ = static_cast<std::size_t>(
      std::upper_bound(rows_.begin(), rows_.end(), t_s, [](double t, const ForceSample& s) { return t < s.time_s; }) -
      rows_.begin());
  return Status::success();
}

Status ForceCursor::seek_to_pair(std::int64_t position) {
  const auto& frames = session_->frames();
  if (position <= 0 || frames.empty()) return seek_after(-std::numeric_limits<double>::infinity());
  const auto before = static_cast<std::size_t>(std::min<std::int64_t>(position, static_cast<std::int64_t>(frames.size())) - 1);
  return seek_after(frames[before].time_s());
}

Status ForceCursor::read_until(double t_s, std::vector<ForceSample>& out, std::size_t max_samples) {
  const auto& blocks = session_->force_blocks();
  std::size_t taken = 0;
  while (!at_end() && taken < max_samples) {
    if (rows_.empty()) {  // not loaded yet (a new cursor, or the block after the last one read)
      if (Status st = load(block_, rows_); !st) {
        block_ = blocks.size();
        return st;
      }
      next_ = 0;
    }
    while (next_ < rows_.size() && taken < max_samples && rows_[next_].time_s <= t_s) {
      out.push_back(rows_[next_++]);
      ++taken;
    }
    if (next_ < rows_.size()) break;  // the next sample is later than t_s (or max reached)
    ++block_;
    rows_.clear();
    next_ = 0;
    if (!at_end() && blocks[block_].first_time_s > t_s) break;  // don't load a block not needed yet
  }
  return Status::success();
}

Result<std::optional<ForceSample>> ForceCursor::with_serial(std::uint64_t serial) {
  using R = Result<std::optional<ForceSample>>;
  auto find_in = [&](const std::vector<ForceSample>& rows) -> std::optional<ForceSample> {
    auto it = std::lower_bound(rows.begin(), rows.end(), serial,
                               [](const ForceSample& s, std::uint64_t v) { return s.serial < v; });
    if (it == rows.end() || it->serial != serial) return std::nullopt;
    return *it;
  };
  if (!session_->force_serials_increasing()) return R(std::nullopt);
  const auto& blocks = session_->force_blocks();
  auto it = std::partition_point(blocks.begin(), blocks.end(), [&](const ForceBlock& b) { return b.last_serial < serial; });
  if (it == blocks.end() || it->first_serial > serial) return R(std::nullopt);
  const auto b = static_cast<std::size_t>(it - blocks.begin());
  if (b == block_ && !rows_.empty()) return R(find_in(rows_));
  if (b != lookup_block_) {
    lookup_block_ = static_cast<std::size_t>(-1);
    if (Status st = load(b, lookup_rows_); !st) return R::failure(st.error());
    lookup_block_ = b;
  }
  return R(find_in(lookup_rows_));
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
  const VideoLayout& layout = session_->metadata().video;
  if (decoded_.cols != layout.width || decoded_.rows != layout.height) {
    segment_ = -1;
    return R::failure(session_->segment_path(eye_, segment) + ": frame " + std::to_string(inside) + " decodes as " +
                      std::to_string(decoded_.cols) + "x" + std::to_string(decoded_.rows) + ", session is " +
                      std::to_string(layout.width) + "x" + std::to_string(layout.height));
  }
  cv::Mat out;
  if (!session_->metadata().video.color && decoded_.channels() == 3) cv::cvtColor(decoded_, out, cv::COLOR_BGR2GRAY);
  else out = decoded_.clone();
  return out;
}

}  // namespace palpation::hal::session
