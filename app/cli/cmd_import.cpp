// palpation import: makes a session folder (docs/session-format.md) from plain stereo
// videos or image sequences recorded elsewhere, optionally with a force.csv and a stereo
// calibration, through the same SessionWriter a recording uses. Everything that can be
// checked before writing is checked first (bad input: one line, exit 2, nothing written);
// the session is built in DIR.partial-XXXXXX and renamed to DIR only when complete.

#include <pipeline/command_line.h>
#include "cli/commands.h"
#include "cli/import_export_common.h"

#include <core/csv.h>

#include <pipeline/track_csv.h>

#include <hal/session/session_writer.h>

#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <glob.h>
#include <iterator>
#include <optional>
#include <ostream>
#include <string>
#include <tuple>
#include <vector>

namespace palpation::cli {

namespace fs = std::filesystem;

namespace {

const std::vector<OptionSpec> kSpecs = {
    {"left", "VIDEO_OR_GLOB",
     "left eye: a video file (anything OpenCV's VideoCapture reads: .avi, .mkv, .mp4, ...) or a quoted glob "
     "of images ('dir/left_*.png'), taken in natural name order (digit runs compare as numbers: "
     "left_2.png before left_10.png; ties in plain byte order)", true},
    {"right", "VIDEO_OR_GLOB", "right eye, as --left; must have the same image size", true},
    {"calib", "FILE", "stereo calibration (OpenCV FileStorage YAML with P1 and P2), copied in as calibration.yaml",
     false},
    {"force", "FILE.csv",
     "force samples in the force.csv format of docs/session-format.md (header time_s,serial,wl1_nm,...,f_n), "
     "times in seconds on the video clock (first frame = 0), serials increasing; each pair gets the serial "
     "of the nearest sample in time", false},
    {"fps", "F",
     "frame rate, 0 < F <= 1000: frame k is at k/F s (default: the video's own rate if it reports one "
     "in 1..1000, else 30; image sequences 30)", false},
    {"out", "DIR", "session folder to create (must not exist, or be empty)", true},
};

constexpr double kMaxFps = 1000.0;
constexpr double kDefaultFps = 30.0;
constexpr std::size_t kForceChunk = 4096;  // samples per write_force call

bool has_glob_chars(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

// Natural order: runs of digits compare by their value, everything else byte by byte;
// names that are equal that way ("a01" vs "a1") fall back to plain byte order.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  auto digit = [](char c) { return c >= '0' && c <= '9'; };
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      std::size_t i0 = i, j0 = j;
      while (i0 < a.size() && a[i0] == '0') ++i0;  // skip leading zeros
      while (j0 < b.size() && b[j0] == '0') ++j0;
      std::size_t i1 = i0, j1 = j0;
      while (i1 < a.size() && digit(a[i1])) ++i1;
      while (j1 < b.size() && digit(b[j1])) ++j1;
      if (i1 - i0 != j1 - j0) return i1 - i0 < j1 - j0;
      const int c = a.compare(i0, i1 - i0, b, j0, j1 - j0);
      if (c != 0) return c < 0;
      i = i1;  // same value: continue after both runs
      j = j1;
      continue;
    }
    if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
    ++i;
    ++j;
  }
  if ((a.size() - i) != (b.size() - j)) return a.size() - i < b.size() - j;
  return a < b;
}

// One eye's input: a video or a sorted list of images. next() decodes the next frame.
class EyeSource {
 public:
  static Result<EyeSource> open(const std::string& option, const std::string& spec) {
    using R = Result<EyeSource>;
    EyeSource src;
    src.option_ = option;
    src.spec_ = spec;
    std::error_code ec;
    if (spec.empty()) return R::failure("--" + option + ": empty path");
    if (has_glob_chars(spec) && !fs::is_regular_file(spec, ec)) {
      src.sequence_ = true;
      glob_t g{};
      const int rc = ::glob(spec.c_str(), GLOB_NOSORT, nullptr, &g);
      if (rc == 0)
        for (std::size_t k = 0; k < g.gl_pathc; ++k)
          if (fs::is_regular_file(g.gl_pathv[k], ec)) src.files_.emplace_back(g.gl_pathv[k]);
      ::globfree(&g);
      if (rc != 0 && rc != GLOB_NOMATCH)
        return R::failure("--" + option + ": cannot read the folders of '" + spec + "'");
      if (src.files_.empty()) return R::failure("--" + option + ": no files match '" + spec + "'");
      std::sort(src.files_.begin(), src.files_.end(), natural_less);
      return src;
    }
    if (!fs::exists(spec, ec)) return R::failure("--" + option + ": " + spec + ": no such file");
    if (fs::is_directory(spec, ec))
      return R::failure("--" + option + ": " + spec + " is a folder (give a video file or a quoted glob such as '" +
                        (fs::path(spec) / "*.png").string() + "')");
    // OpenCV tries its backends in turn and logs each one's failure; the one line below
    // says it all (FFmpeg's own messages cannot be silenced from here).
    const auto log_level = cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    bool opened = false;
    std::string why;
    try {
      opened = src.cap_.open(spec);
      if (opened) src.fps_ = src.cap_.get(cv::CAP_PROP_FPS);
    } catch (const cv::Exception& e) {
      why = " (" + std::string(e.err) + ")";
    }
    cv::utils::logging::setLogLevel(log_level);
    if (!opened) return R::failure("--" + option + ": " + spec + ": cannot open as a video" + why);
    return src;
  }

  bool sequence() const { return sequence_; }
  // The rate the video reports (NaN/0 when it reports none); NaN for image sequences.
  double reported_fps() const { return sequence_ ? std::nan("") : fps_; }
  const std::string& spec() const { return spec_; }
  // What frame k came from, for messages: the image file, or "VIDEO frame k".
  std::string where(std::int64_t k) const {
    if (sequence_ && k >= 0 && static_cast<std::size_t>(k) < files_.size()) return files_[static_cast<std::size_t>(k)];
    return spec_ + " frame " + std::to_string(k);
  }

  // The next image (8-bit grey or BGR), nullopt at the end; an error for a file that is
  // not a usable image.
  Result<std::optional<cv::Mat>> next() {
    using R = Result<std::optional<cv::Mat>>;
    const std::int64_t k = position_;
    cv::Mat img;
    try {
      if (sequence_) {
        if (static_cast<std::size_t>(k) >= files_.size()) return std::optional<cv::Mat>();
        img = cv::imread(files_[static_cast<std::size_t>(k)], cv::IMREAD_UNCHANGED);
        if (img.empty()) return R::failure(where(k) + ": cannot read as an image");
      } else {
        if (!cap_.read(img) || img.empty()) return std::optional<cv::Mat>();
      }
    } catch (const cv::Exception& e) {
      return R::failure(where(k) + ": " + std::string(e.err));
    }
    if (img.depth() != CV_8U)
      return R::failure(where(k) + ": " + std::to_string(8 * img.elemSize1()) +
                        "-bit image; import takes 8-bit grey or colour");
    if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
    else if (img.channels() != 1 && img.channels() != 3)
      return R::failure(where(k) + ": " + std::to_string(img.channels()) + "-channel image; import takes grey or colour");
    ++position_;
    return std::optional<cv::Mat>(img);
  }

  // How many frames are left after the ones read (decodes the rest of a video).
  std::int64_t count_remaining() {
    if (sequence_) return static_cast<std::int64_t>(files_.size()) - position_;
    std::int64_t n = 0;
    try {
      while (cap_.grab()) ++n;
    } catch (const cv::Exception&) {
    }
    return n;
  }
  std::int64_t position() const { return position_; }

 private:
  std::string option_;
  std::string spec_;
  bool sequence_ = false;
  std::vector<std::string> files_;
  cv::VideoCapture cap_;
  double fps_ = 0.0;
  std::int64_t position_ = 0;
};

// Reads and checks a force.csv (header, 9 fields per row, numbers parsed with
// std::from_chars, serials increasing, times non-decreasing). Errors name FILE:LINE.
Result<std::vector<hal::ForceSample>> read_force_csv(const std::string& path) {
  using R = Result<std::vector<hal::ForceSample>>;
  std::error_code ec;
  if (!fs::exists(path, ec)) return R::failure("--force: " + path + ": no such file");
  if (fs::is_directory(path, ec)) return R::failure("--force: " + path + " is a folder, not a CSV file");
  std::ifstream in(path, std::ios::binary);
  if (!in) return R::failure("--force: " + path + ": cannot open");
  std::vector<hal::ForceSample> out;
  std::string line;
  std::int64_t line_no = 0;
  std::int64_t blank_line = 0;  // first blank line seen; only trailing blank lines are allowed
  const char* names[] = {"time_s", "serial", "wl1_nm", "wl2_nm", "wl3_nm", "wl4_nm", "fx_n", "fy_n", "f_n"};
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string where = path + ":" + std::to_string(line_no);
    if (line_no == 1) {
      line = std::string(csv::without_bom(line));  // spreadsheet exports start with a BOM
      if (line != hal::session::kForceCsvHeader)
        return R::failure(where + ": header is '" + line + "', expected '" + hal::session::kForceCsvHeader + "'");
      continue;
    }
    if (csv::trim(line).empty()) {
      if (blank_line == 0) blank_line = line_no;
      continue;
    }
    if (blank_line != 0) return R::failure(path + ":" + std::to_string(blank_line) + ": empty line before more rows");
    const std::vector<std::string_view> f = csv::split(line, /*trim_fields=*/true);
    if (f.size() != 9)
      return R::failure(where + ": expected 9 fields (" + hal::session::kForceCsvHeader + "), got " +
                        std::to_string(f.size()));
    hal::ForceSample s;
    auto bad = [&](int i, const char* what) {
      return R::failure(where + ": " + names[i] + " '" + std::string(f[static_cast<std::size_t>(i)]) + "' is not " + what);
    };
    if (!numbers::parse_double(f[0], s.time_s)) return bad(0, "a number");
    if (!numbers::parse_uint64(f[1], s.serial)) return bad(1, "a non-negative integer");
    for (int i = 0; i < 4; ++i) {
      const std::string_view field = f[static_cast<std::size_t>(2 + i)];
      double& wl = s.wavelength_nm[static_cast<std::size_t>(i)];
      if (field.empty()) wl = std::nan("");  // peak lost
      else if (!numbers::parse_double(field, wl)) return bad(2 + i, "a number or empty");
    }
    const bool none = f[6].empty() && f[7].empty() && f[8].empty();
    if (none) {
      s.fx_n = s.fy_n = s.f_n = std::nan("");
      s.force_valid = false;
    } else {
      for (int i = 6; i < 9; ++i)
        if (f[static_cast<std::size_t>(i)].empty())
          return R::failure(where + ": " + names[i] + " is empty but not all of fx_n,fy_n,f_n are (empty = no force)");
      if (!numbers::parse_double(f[6], s.fx_n)) return bad(6, "a number");
      if (!numbers::parse_double(f[7], s.fy_n)) return bad(7, "a number");
      if (!numbers::parse_double(f[8], s.f_n)) return bad(8, "a number");
      s.force_valid = true;
    }
    if (!out.empty()) {
      if (s.serial <= out.back().serial)
        return R::failure(where + ": serial " + std::to_string(s.serial) + " is not after the previous row's " +
                          std::to_string(out.back().serial) + " (rows must be in serial order)");
      if (s.time_s < out.back().time_s)
        return R::failure(where + ": time_s " + numbers::format_round_trip(s.time_s) + " is before the previous row's " +
                          numbers::format_round_trip(out.back().time_s));
    }
    out.push_back(s);
  }
  if (in.bad()) return R::failure("--force: " + path + ": read failed");
  if (line_no == 0) return R::failure(path + ":1: empty file (expected the header '" +
                                      std::string(hal::session::kForceCsvHeader) + "')");
  return out;
}

// The sample nearest to t (ties: the earlier) in time-sorted samples.
std::optional<std::uint64_t> nearest_serial(const std::vector<hal::ForceSample>& s, double t) {
  if (s.empty()) return std::nullopt;
  auto it = std::lower_bound(s.begin(), s.end(), t, [](const hal::ForceSample& a, double v) { return a.time_s < v; });
  if (it == s.end()) return s.back().serial;
  if (it == s.begin()) return it->serial;
  auto before = std::prev(it);
  // The earliest sample with the time of `before` (equal times: the earlier row wins).
  while (before != s.begin() && std::prev(before)->time_s == before->time_s) --before;
  return (t - before->time_s <= it->time_s - t) ? before->serial : it->serial;
}

// Checks the calibration opens with cv::FileStorage and has P1 and P2.
Result<std::string> read_calibration(const std::string& path) {
  using R = Result<std::string>;
  std::error_code ec;
  if (!fs::exists(path, ec)) return R::failure("--calib: " + path + ": no such file");
  if (fs::is_directory(path, ec)) return R::failure("--calib: " + path + " is a folder, not a calibration file");
  try {
    cv::FileStorage fsr(path, cv::FileStorage::READ);
    if (!fsr.isOpened()) return R::failure("--calib: " + path + ": not an OpenCV FileStorage file (YAML/XML/JSON)");
    for (const char* key : {"P1", "P2"}) {
      cv::Mat m;
      fsr[key] >> m;
      if (m.empty()) return R::failure("--calib: " + path + ": no " + key + " (expected a stereo calibration with P1 and P2)");
      if (m.rows != 3 || m.cols != 4)
        return R::failure("--calib: " + path + ": " + key + " is " + std::to_string(m.rows) + "x" +
                          std::to_string(m.cols) + ", expected 3x4");
    }
  } catch (const cv::Exception& e) {
    return R::failure("--calib: " + path + ": cannot parse (" + std::string(e.err) + ")");
  }
  auto text = io::read_text_file(path);
  if (!text) return R::failure("--calib: " + text.error());
  return *text;
}

// The calibration's image size, if it records one.
std::optional<cv::Size> calibration_image_size(const std::string& path) {
  try {
    cv::FileStorage fsr(path, cv::FileStorage::READ);
    int w = 0, h = 0;
    if (fsr["image_width"].isInt() && fsr["image_height"].isInt()) {
      fsr["image_width"] >> w;
      fsr["image_height"] >> h;
      if (w > 0 && h > 0) return cv::Size(w, h);
    }
  } catch (const cv::Exception&) {
  }
  return std::nullopt;
}

bool sane_fps(double f) { return std::isfinite(f) && f >= 1.0 && f <= kMaxFps; }

std::string size_text(const cv::Mat& m) { return std::to_string(m.cols) + "x" + std::to_string(m.rows); }

struct ImportError {
  int code = 0;  // 2 bad input, 1 failure while writing
  std::string message;
};

// What the options name, read and checked before anything is written.
struct ImportInputs {
  std::optional<double> fps_option;
  std::string calib_path, calib_text;  // empty: no --calib
  std::string force_path;              // empty: no --force
  std::vector<hal::ForceSample> force;
};

std::optional<ImportError> read_inputs(const Args& args, ImportInputs& in) {
  if (auto f = args.get("fps")) {
    double v = 0.0;
    if (!numbers::parse_double(*f, v)) return ImportError{2, "--fps: '" + *f + "' is not a number"};
    if (!(v > 0.0) || v > kMaxFps) return ImportError{2, "--fps: " + *f + " is out of range (0, 1000]"};
    in.fps_option = v;
  }
  return std::nullopt;
}

std::optional<ImportError> read_calibration_and_force(const Args& args, ImportInputs& in) {
  if (auto c = args.get("calib")) {
    auto text = read_calibration(*c);
    if (!text) return ImportError{2, text.error()};
    in.calib_path = *c;
    in.calib_text = *text;
  }
  if (auto f = args.get("force")) {
    auto samples = read_force_csv(*f);
    if (!samples) return ImportError{2, samples.error()};
    in.force = std::move(*samples);
    in.force_path = *f;
  }
  return std::nullopt;
}

// The first frame of one eye (it fixes the session's size and colour).
Result<cv::Mat> first_frame(EyeSource& eye, const char* option) {
  auto first = eye.next();
  if (!first) return Result<cv::Mat>::failure(first.error());
  if (!*first) return Result<cv::Mat>::failure(std::string("--") + option + ": " + eye.spec() + ": no frames could be decoded");
  return **first;  // shares the pixels (cv::Mat is reference-counted)
}

// --fps, else the videos' own rate (the left's; a disagreeing right one is a warning), else 30.
double import_fps(const ImportInputs& in, const EyeSource& left, const EyeSource& right,
                  std::vector<std::string>& warnings) {
  if (in.fps_option) return *in.fps_option;
  if (sane_fps(left.reported_fps())) {
    const double fps = left.reported_fps();
    if (sane_fps(right.reported_fps()) && std::abs(right.reported_fps() - fps) > 1e-3 * fps)
      warnings.push_back("left video reports " + numbers::format_round_trip(fps) + " fps, right " +
                         numbers::format_round_trip(right.reported_fps()) + "; using the left's (--fps overrides)");
    return fps;
  }
  if (sane_fps(right.reported_fps())) return right.reported_fps();
  return kDefaultFps;
}

hal::session::SessionWriterOptions writer_options(const ImportInputs& in, const EyeSource& left, const EyeSource& right,
                                                  const cv::Mat& l0, const cv::Mat& r0, double fps) {
  hal::session::SessionWriterOptions wo;
  auto& m = wo.metadata;
  m.fps = fps;
  m.left_camera = "import:" + left.spec();
  m.right_camera = "import:" + right.spec();
  m.force_sensor = in.force_path.empty() ? "" : "import:" + in.force_path;
  const auto& force = in.force;
  if (force.size() >= 2 && force.back().time_s > force.front().time_s)
    m.force_rate_hz = std::round(1000.0 * static_cast<double>(force.size() - 1) /
                                 (force.back().time_s - force.front().time_s)) / 1000.0;
  m.video.codec = "FFV1";
  m.video.width = l0.cols;
  m.video.height = l0.rows;
  m.video.color = l0.channels() == 3 || r0.channels() == 3;
  m.video.frames_per_segment = std::max(1, static_cast<int>(std::lround(fps)));  // ~1 s segments
  wo.calibration_yaml = in.calib_text;
  return wo;
}

// Writes the force and every pair (frame k at k / fps on both eyes) into `dir`; the shorter
// eye ends the import (a warning). Returns the error with its exit code.
std::optional<ImportError> write_session(const fs::path& dir, const hal::session::SessionWriterOptions& wo,
                                         const std::vector<hal::ForceSample>& force, EyeSource& left,
                                         EyeSource& right, const cv::Mat& l0, const cv::Mat& r0, double fps,
                                         std::vector<std::string>& warnings) {
  auto writer = hal::session::SessionWriter::create(dir.string(), wo);
  if (!writer) return ImportError{1, writer.error()};
  for (std::size_t i = 0; i < force.size(); i += kForceChunk) {
    std::vector<hal::ForceSample> chunk(force.begin() + static_cast<std::ptrdiff_t>(i),
                                        force.begin() + static_cast<std::ptrdiff_t>(std::min(force.size(), i + kForceChunk)));
    if (Status s = (*writer)->write_force(chunk); !s) return ImportError{1, s.error()};
  }
  std::optional<cv::Mat> l = l0, r = r0;
  for (std::int64_t k = 0;; ++k) {
    if (k > 0) {
      auto nl = left.next();
      if (!nl) return ImportError{2, nl.error()};
      auto nr = right.next();
      if (!nr) return ImportError{2, nr.error()};
      l = std::move(*nl);
      r = std::move(*nr);
      if (!l || !r) {
        if (l || r) {
          const std::int64_t nleft = k + (l ? 1 + left.count_remaining() : 0);
          const std::int64_t nright = k + (r ? 1 + right.count_remaining() : 0);
          warnings.push_back("left has " + std::to_string(nleft) + " frames, right " + std::to_string(nright) +
                             "; imported the first " + std::to_string(k) + " pairs");
        }
        break;
      }
      for (auto [img, src, name] : {std::tuple{&*l, &left, "left"}, std::tuple{&*r, &right, "right"}})
        if (img->size() != l0.size())
          return ImportError{2, std::string(name) + ": " + src->where(k) + " is " + size_text(*img) +
                                    ", the first frame is " + size_text(l0) + " (all frames must have one size)"};
    }
    const double t = static_cast<double>(k) / fps;
    hal::StereoPair pair;
    pair.index = k;
    pair.left = {*l, t, k, hal::SourceId::Left};
    pair.right = {*r, t, k, hal::SourceId::Right};
    if (auto serial = nearest_serial(force, t)) {
      hal::ForceSample paired;  // the writer records only its serial
      paired.serial = *serial;
      pair.force = paired;
    }
    if (Status s = (*writer)->write_pair(pair); !s) return ImportError{1, s.error()};
  }
  if (Status s = (*writer)->close(); !s) return ImportError{1, s.error()};
  return std::nullopt;
}

}  // namespace

int run_import(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  auto fail = [&](int code, const std::string& msg) {
    err << "palpation import: " << msg << "\n";
    return code;
  };
  auto args = Args::parse(argv, kSpecs);
  if (!args) return fail(2, args.error());
  if (args->help_requested()) {
    out << usage("import", "--left VIDEO_OR_GLOB --right VIDEO_OR_GLOB [--calib FILE] [--force FILE.csv] [--fps F] --out DIR",
                 "Makes a session folder from plain stereo videos or image sequences recorded elsewhere\n"
                 "(FFV1 video, frames.csv with frame k at k/fps s on both eyes, force.csv, calibration.yaml).\n"
                 "Quote globs so the shell does not expand them. When left and right have different\n"
                 "frame counts, the shorter length is imported with a warning. Devices are recorded as\n"
                 "import:PATH.",
                 kSpecs);
    return 0;
  }
  if (!args->positional().empty())
    return fail(2, "unexpected argument '" + args->positional().front() +
                       "' (an image glob must be quoted, e.g. --left 'dir/left_*.png', or the shell expands it)");
  const auto failed = [&](const ImportError& e) { return fail(e.code, e.message); };
  ImportInputs in;
  if (auto e = read_inputs(*args, in)) return failed(*e);
  auto out_dir = io::check_new_out_dir(*args->get("out"));
  if (!out_dir) return fail(2, out_dir.error());
  auto left = EyeSource::open("left", *args->get("left"));
  if (!left) return fail(2, left.error());
  auto right = EyeSource::open("right", *args->get("right"));
  if (!right) return fail(2, right.error());
  if (auto e = read_calibration_and_force(*args, in)) return failed(*e);

  const auto l0 = first_frame(*left, "left");
  if (!l0) return fail(2, l0.error());
  const auto r0 = first_frame(*right, "right");
  if (!r0) return fail(2, r0.error());
  if (l0->size() != r0->size())
    return fail(2, "left is " + size_text(*l0) + " (" + left->where(0) + "), right is " + size_text(*r0) + " (" +
                       right->where(0) + "): left and right must have the same size");
  std::vector<std::string> warnings;
  const double fps = import_fps(in, *left, *right, warnings);
  if (!in.calib_text.empty())
    if (auto cs = calibration_image_size(in.calib_path); cs && *cs != l0->size())
      warnings.push_back("--calib " + in.calib_path + " is for " + std::to_string(cs->width) + "x" +
                         std::to_string(cs->height) + " images, the videos are " + size_text(*l0));
  const hal::session::SessionWriterOptions wo = writer_options(in, *left, *right, *l0, *r0, fps);

  auto partial = io::make_partial_dir(*out_dir);
  if (!partial) return fail(2, partial.error());
  const auto t_start = std::chrono::steady_clock::now();
  std::optional<ImportError> failure = write_session(*partial, wo, in.force, *left, *right, *l0, *r0, fps, warnings);
  if (!failure)
    if (Status s = io::publish(*partial, *out_dir); !s) failure = ImportError{1, s.error()};
  if (failure) {
    std::error_code ec;
    fs::remove_all(*partial, ec);
    return failed(*failure);
  }
  const std::int64_t pairs = std::min(left->position(), right->position());
  const auto& force = in.force;
  if (!force.empty()) {
    const double t_last = static_cast<double>(pairs - 1) / fps;
    if (force.back().time_s < 0.0 || force.front().time_s > t_last)
      warnings.push_back("force samples (" + numbers::format_round_trip(force.front().time_s) + " .. " +
                         numbers::format_round_trip(force.back().time_s) + " s) do not overlap the frames (0 .. " +
                         numbers::format_round_trip(t_last) + " s); times must be on the video clock");
  }
  for (const auto& w : warnings) err << "palpation import: warning: " << w << "\n";
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const std::string secs = pipeline::format_fixed(wall_s, 2);  // not the process locale
  out << "wrote " << out_dir->string() << ": " << pairs << " pairs " << size_text(*l0)
      << (wo.metadata.video.color ? " BGR" : " grey") << " at " << numbers::format_round_trip(fps) << " fps, "
      << force.size() << " force samples" << (in.calib_text.empty() ? ", no calibration" : ", calibration.yaml")
      << " in " << secs << " s\n";
  return 0;
}

}  // namespace palpation::cli
