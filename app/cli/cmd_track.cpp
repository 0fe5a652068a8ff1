// palpation track: 3-D tool-tip tracking (thesis Algorithm 1) over a recorded session or a
// pair of videos / image sequences, one CSV row per input frame. See docs/tracking.md.
#include <core/numbers.h>
#include <pipeline/command_line.h>
#include "cli/commands.h"
#include "cli/frame_sources.h"

#include <hal/session/session_reader.h>
#include <pipeline/track_csv.h>
#include <tracking/calibration_images.h>
#include <tracking/calibration_io.h>
#include <tracking/rectifier.h>
#include <tracking/tool_tip_tracker.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <locale>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>

namespace palpation::cli {
namespace {

using namespace palpation::tracking;

const std::vector<OptionSpec> kSpecs = {
    {"session", "DIR", "recorded session folder (its calibration and frame times are used)", false},
    {"left", "VIDEO_OR_GLOB", "left video file, or image glob (quote it; natural order: 2 before 10)", false},
    {"right", "VIDEO_OR_GLOB", "right video file or image glob, paired with --left by order", false},
    {"calib", "FILE", "calibration YAML (data/calib/*.yaml); with --rectified only P1, P2 or Q are needed", false},
    {"click", "X,Y", "tool-tip position in rectified left pixels of frame --frame", true},
    {"frame", "N", "0-based input frame the click refers to (default 0)", false},
    {"rectified", "", "inputs are already rectified: use the calibration's P1/P2/Q as they are", false},
    {"fps", "F", "frame rate of image sequences (default 30; videos: their own rate)", false},
    {"template", "PX", "template side in pixels (default 64)", false},
    {"out", "FILE.csv", "track.csv to write", true},
};

constexpr const char* kHeader = pipeline::kTrackCsvHeader;

Result<cv::Point2d> parse_click(const std::string& text) {
  const auto comma = text.find(',');
  double x = 0, y = 0;
  if (comma == std::string::npos || !numbers::parse_double(std::string_view(text).substr(0, comma), x) ||
      !numbers::parse_double(std::string_view(text).substr(comma + 1), y))
    return Result<cv::Point2d>::failure("--click '" + text + "' is not X,Y");
  return cv::Point2d(x, y);
}

// Rectified geometry straight from a YAML file's P1/P2 or Q (for already rectified inputs,
// e.g. files that hold only the rectification).
Result<RectifiedGeometry> geometry_from_file(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) return Result<RectifiedGeometry>::failure(path + ": cannot open calibration");
  } catch (const cv::Exception&) {
    return Result<RectifiedGeometry>::failure(path + ": not an OpenCV FileStorage file");
  }
  cv::Mat p1, p2, q;
  fs["P1"] >> p1;
  fs["P2"] >> p2;
  fs["Q"] >> q;
  Result<RectifiedGeometry> g = !p1.empty() && !p2.empty() ? geometry_from_projections(p1, p2)
                                : !q.empty()                ? geometry_from_q(q)
                                : Result<RectifiedGeometry>::failure("has neither P1/P2 nor Q");
  if (!g.ok()) return Result<RectifiedGeometry>::failure(path + ": " + g.error());
  int w = 0, h = 0;
  fs["image_width"] >> w;
  fs["image_height"] >> h;
  g->width = w;
  g->height = h;
  return g;
}

// What the options ask for (after their checks).
struct TrackRequest {
  cv::Point2d click;
  long long click_frame = 0;
  double fps = 30.0;
  int template_px = 64;
  bool rectified = false;
  std::string out_path;
};

// A failure and the exit code it gives (2 bad input, 1 a run-time error).
struct TrackFailure {
  std::string message;
  int code = 2;
};

std::optional<TrackFailure> parse_request(const Args& args, TrackRequest& req) {
  const bool use_session = args.has("session");
  if (use_session && (args.has("left") || args.has("right")))
    return TrackFailure{"give either --session or --left/--right, not both"};
  if (!use_session && (!args.has("left") || !args.has("right") || !args.has("calib")))
    return TrackFailure{"needs --session DIR, or --left, --right and --calib"};
  const auto click = parse_click(*args.get("click"));
  if (!click.ok()) return TrackFailure{click.error()};
  const auto click_frame = args.get_int("frame", 0, 0, 1LL << 40);
  if (!click_frame.ok()) return TrackFailure{click_frame.error()};
  const auto fps = args.get_double("fps", 30.0, 1e-3, 1e5);
  if (!fps.ok()) return TrackFailure{fps.error()};
  const auto tsize = args.get_int("template", 64, 16, 256);
  if (!tsize.ok()) return TrackFailure{tsize.error()};
  if (*tsize % 2 != 0) return TrackFailure{"--template must be even"};
  req.click = *click;
  req.click_frame = *click_frame;
  req.fps = *fps;
  req.template_px = static_cast<int>(*tsize);
  req.rectified = args.flag("rectified");
  req.out_path = *args.get("out");
  return std::nullopt;
}

// The two eyes' frame sources and the calibration file they are read with.
struct TrackInputs {
  std::unique_ptr<FrameSource> left, right;
  std::string calib_path;
};

std::optional<TrackFailure> open_inputs(const Args& args, double fps, TrackInputs& in) {
  if (args.has("session")) {
    auto session = hal::session::SessionReader::open(*args.get("session"));
    if (!session.ok()) return TrackFailure{session.error()};
    in.calib_path = args.has("calib") ? *args.get("calib") : (*session)->calibration_path();
    if (in.calib_path.empty()) return TrackFailure{*args.get("session") + ": session has no calibration; give --calib"};
    in.left = session_eye_source(*session, hal::SourceId::Left);
    in.right = session_eye_source(*session, hal::SourceId::Right);
    return std::nullopt;
  }
  in.calib_path = *args.get("calib");
  auto l = open_frame_source("left", *args.get("left"), fps, args.has("fps"));
  if (!l.ok()) return TrackFailure{l.error()};
  auto r = open_frame_source("right", *args.get("right"), fps, args.has("fps"));
  if (!r.ok()) return TrackFailure{r.error()};
  in.left = std::move(l->source);
  in.right = std::move(r->source);
  return std::nullopt;
}

// The rectified geometry, and the calibration to rectify with unless the inputs are rectified.
struct TrackGeometry {
  RectifiedGeometry geometry;
  std::optional<StereoCalibration> calib;
};

Result<TrackGeometry> load_geometry(const std::string& calib_path, bool rectified) {
  TrackGeometry out;
  if (rectified) {
    auto g = geometry_from_file(calib_path);
    if (!g.ok()) return Result<TrackGeometry>::failure(g.error());
    out.geometry = *g;
    return out;
  }
  auto c = load_calibration(calib_path);
  if (!c.ok()) return Result<TrackGeometry>::failure(calib_path + ": " + c.error());
  auto g = geometry_from_projections(c->P1, c->P2);
  if (!g.ok()) return Result<TrackGeometry>::failure(calib_path + ": " + g.error());
  out.geometry = *g;
  out.calib = *c;
  return out;
}

// Rectifies a raw pair when there is a calibration (the rectifier is made at the first
// frame's size) and turns both into grey; `colour_left` is the left image the tracker may
// mask the instrument by (rectified, any type).
class GreyPairMaker {
 public:
  GreyPairMaker(const std::optional<StereoCalibration>& calib, std::string calib_path)
      : calib_(calib), calib_path_(std::move(calib_path)) {}
  std::optional<TrackFailure> make(const cv::Mat& raw_l, const cv::Mat& raw_r, long long frame) {
    if (!calib_) {
      colour_left = raw_l;
      to_grey(raw_l, grey_l);
      to_grey(raw_r, grey_r);
      return std::nullopt;
    }
    if (!rectifier_.ready()) {
      auto r = StereoRectifier::create(*calib_, raw_l.size());
      if (!r.ok()) return TrackFailure{calib_path_ + ": " + r.error()};
      rectifier_ = std::move(*r);
    }
    const Status s = rectifier_.rectify(raw_l, raw_r, rect_l_, rect_r_);
    if (!s.ok()) return TrackFailure{"frame " + std::to_string(frame) + ": " + s.error(), 1};
    colour_left = rect_l_;
    to_grey(rect_l_, grey_l);
    to_grey(rect_r_, grey_r);
    return std::nullopt;
  }
  cv::Mat grey_l, grey_r, colour_left;

 private:
  const std::optional<StereoCalibration>& calib_;
  std::string calib_path_;
  StereoRectifier rectifier_;
  cv::Mat rect_l_, rect_r_;
};

struct TrackCounts {
  long long frames = 0, ok = 0, lost = 0, reacquired = 0;
};

// Tracks every input pair (lost rows before the click frame) and writes its row.
std::optional<TrackFailure> track_frames(TrackInputs& in, const TrackGeometry& g, const TrackRequest& req,
                                         ToolTipTracker& tracker, std::ostream& csv, TrackCounts& counts) {
  GreyPairMaker grey(g.calib, in.calib_path);
  cv::Mat raw_l, raw_r;
  double last_t = 0.0;
  std::string error;
  for (long long& frame = counts.frames;; ++frame) {
    double tl = 0, tr = 0;
    const bool have_l = in.left->next(raw_l, tl, error);
    if (!error.empty()) return TrackFailure{error, 1};
    const bool have_r = have_l && in.right->next(raw_r, tr, error);
    if (!error.empty()) return TrackFailure{error, 1};
    if (!have_l || !have_r) break;
    if (raw_l.size() != raw_r.size()) return TrackFailure{"frame " + std::to_string(frame) + ": left and right sizes differ"};
    if (auto f = grey.make(raw_l, raw_r, frame)) return f;
    TrackSample s;  // lost, no numbers: frames before the click frame
    if (frame == req.click_frame) {
      // The colour left image lets the tracker mask the instrument by chroma (grey input: ignored).
      auto init = tracker.initialize(grey.grey_l, grey.grey_r, req.click, g.geometry, grey.colour_left);
      if (!init.ok()) return TrackFailure{"frame " + std::to_string(frame) + ": " + init.error()};
      s = *init;
    } else if (frame > req.click_frame) {
      s = tracker.track(grey.grey_l, grey.grey_r, tl - last_t);
    }
    last_t = tl;
    counts.ok += s.status == TrackStatus::ok;
    counts.lost += s.status == TrackStatus::lost;
    counts.reacquired += s.status == TrackStatus::reacquired;
    csv << pipeline::track_csv_row(frame, tl, s) << "\n";
  }
  if (counts.frames <= req.click_frame)
    return TrackFailure{"--frame " + std::to_string(req.click_frame) + " is beyond the " +
                        std::to_string(counts.frames) + " input frames"};
  return std::nullopt;
}

}  // namespace

int run_track(const CommandArgs& argv, std::ostream& out, std::ostream& err) {
  const std::string synopsis =
      "(--session DIR | --left VIDEO_OR_GLOB --right VIDEO_OR_GLOB --calib FILE) --click X,Y [--frame N] "
      "[--rectified] [--fps F] --out track.csv";
  auto args = Args::parse(argv, kSpecs);
  if (!args.ok()) {
    err << "palpation track: " << args.error() << "\n";
    return 2;
  }
  if (args->help_requested()) {
    out << usage("track", synopsis,
                 "Tracks the clicked tool tip in 3-D (thesis Algorithm 1) and writes one CSV row per input frame:\n" +
                     std::string(kHeader) +
                     "\nPositions in rectified pixels, X Y Z in the calibration's length unit (rectified left camera);"
                     "\nrows whose status is not ok leave their numbers empty.",
                 kSpecs);
    return 0;
  }
  const auto fail = [&](const TrackFailure& f) {
    err << "palpation track: " << f.message << "\n";
    return f.code;
  };
  TrackRequest req;
  if (auto f = parse_request(*args, req)) return fail(*f);
  TrackInputs in;
  if (auto f = open_inputs(*args, req.fps, in)) return fail(*f);
  const Result<TrackGeometry> geometry = load_geometry(in.calib_path, req.rectified);
  if (!geometry.ok()) return fail(TrackFailure{geometry.error()});

  std::ofstream csv(req.out_path);
  csv.imbue(std::locale::classic());
  if (!csv) return fail(TrackFailure{req.out_path + ": cannot write"});
  csv << kHeader << "\n";
  ToolTipTrackerOptions topt;
  topt.template_size = req.template_px;
  ToolTipTracker tracker(topt);
  TrackCounts counts;
  if (auto f = track_frames(in, *geometry, req, tracker, csv, counts)) return fail(*f);
  csv.flush();
  if (!csv) return fail(TrackFailure{req.out_path + ": write failed", 1});
  const tracking::InitialMatch& im = tracker.initial_match();
  out << "initial right match: " << tracking::to_string(im.method) << ", " << im.template_size << " px template\n";
  out << "tracked " << counts.frames << " frames: " << counts.ok << " ok, " << counts.lost << " lost, "
      << counts.reacquired << " reacquired -> " << req.out_path << "\n";
  return 0;
}

}  // namespace palpation::cli
